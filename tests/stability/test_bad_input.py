"""Case 9: bad input at every entry point is answered clearly.

Command line: one line ``warp-rt: error: ...`` naming the culprit, exit code 2, no
traceback, no output file (nor a temporary).  Python API: ``load_stage``, ``render``,
``RenderSettings.validate`` and ``Film.write_exr`` raise a ``WarpRtError`` subclass
whose message is one line naming the file, prim or option.  Unsupported content is
listed once per reason.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scene_builders import SPHERE, camera, make_scene, point_light, quad_prototype, translate

import warp_rt
from warp_rt import RenderSettings, SettingsError, StageError, WarpRtError
from warp_rt.cli import main
from warp_rt.output.exr import write_exr
from warp_rt.core.film import Film
from warp_rt.core.scene import Light, LightKind, Material

SPHERE_OK = 'def Sphere "ball" {\n    double radius = 1\n}\n'


def stage_text(body: str) -> str:
    return "#usda 1.0\n" + body


def cli(args, capsys, tmp_path):
    out = tmp_path / "out.exr"
    args = [str(a) for a in args]
    code = main(["render", args[0], "--width", "8", "--height", "6", *args[1:], "-o", str(out)])
    err = capsys.readouterr().err
    return code, err, out


def assert_cli_refuses(args, capsys, tmp_path, needle: str) -> None:
    code, err, out = cli(args, capsys, tmp_path)
    assert code == 2, err
    errors = [line for line in err.splitlines() if line.startswith("warp-rt: error:")]
    assert len(errors) == 1, err
    assert needle in errors[0], errors[0]
    assert "Traceback" not in err
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "temporary file left behind"


def assert_one_line(err: Exception, needle: str) -> None:
    text = str(err)
    assert "\n" not in text.strip(), text
    assert needle in text, text


# --- files: missing, corrupt, truncated, unresolvable --------------------------------------

FILE_CASES = {
    "empty": b"",
    "garbage_text": b"#usda 1.0\n(\n def Xform \"x\" {{{{\n",
    "not_usd": b"hello, I am a text file\n",
    "binary_noise": bytes(range(256)) * 3,
    "fake_crate": b"PXR-USDC garbage",
}


@pytest.mark.parametrize("name", sorted(FILE_CASES))
def test_corrupt_files(name, tmp_path, capsys):
    suffix = ".usdc" if name in ("binary_noise", "fake_crate") else ".usda"
    bad = tmp_path / f"{name}{suffix}"
    bad.write_bytes(FILE_CASES[name])
    with pytest.raises(StageError) as info:
        warp_rt.load_stage(str(bad))
    assert_one_line(info.value, bad.name)
    assert_cli_refuses([bad], capsys, tmp_path, bad.name)


def test_missing_file_and_directory(tmp_path, capsys):
    with pytest.raises(StageError) as info:
        warp_rt.load_stage(str(tmp_path / "nope.usda"))
    assert_one_line(info.value, "nope.usda")
    with pytest.raises(StageError) as info:
        warp_rt.load_stage(str(tmp_path))
    assert_one_line(info.value, "not a file")
    assert_cli_refuses([tmp_path / "nope.usda"], capsys, tmp_path, "nope.usda")


@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.9])
def test_truncated_crate(fraction, tmp_path, capsys):
    from pxr import Usd, UsdGeom

    good = tmp_path / "good.usdc"
    stage = Usd.Stage.CreateNew(str(good))
    UsdGeom.Sphere.Define(stage, "/ball").CreateRadiusAttr(2.0)
    mesh = UsdGeom.Mesh.Define(stage, "/m")
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    mesh.CreateFaceVertexCountsAttr([3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2])
    stage.Save()
    data = good.read_bytes()
    cut = tmp_path / "cut.usdc"
    cut.write_bytes(data[: int(len(data) * fraction)])
    good.unlink()
    with pytest.raises(StageError) as info:
        warp_rt.load_stage(str(cut))
    assert_one_line(info.value, "cut.usdc")
    assert_cli_refuses([cut], capsys, tmp_path, "cut.usdc")


UNRESOLVED = {
    "reference": ('def Xform "x" (\n    references = @./missing_ref.usda@\n) {}\n' + SPHERE_OK, "missing_ref.usda"),
    "payload": ('def Xform "x" (\n    payload = @./missing_payload.usda@\n) {}\n' + SPHERE_OK, "missing_payload.usda"),
    "sublayer": ("(\n    subLayers = [@./missing_layer.usda@]\n)\n" + SPHERE_OK, "missing_layer.usda"),
    "prim_path": ('def "x" (\n    references = </Nowhere>\n) {}\n' + SPHERE_OK, "/Nowhere"),
}


@pytest.mark.parametrize("kind", sorted(UNRESOLVED))
def test_unresolvable_composition(kind, tmp_path, capsys):
    """A reference, payload, sublayer or prim path that cannot be resolved: one warning, the rest
    loads (the sphere); fatal with strict=True / --strict."""
    body, needle = UNRESOLVED[kind]
    bad = tmp_path / f"{kind}.usda"
    bad.write_text(stage_text(body))
    scene = warp_rt.load_stage(str(bad))
    found = [r for r in scene.warnings.entries if r.startswith("composition error")]
    assert len(found) == 1 and needle in found[0], found
    assert len(scene.shapes) == 1
    with pytest.raises(StageError) as info:
        warp_rt.load_stage(str(bad), strict=True)
    assert_one_line(info.value, needle)
    assert_cli_refuses([bad, "--strict"], capsys, tmp_path, needle)


BAD_STAGE_OPTIONS = {
    "variant_spec": (["--variant", "ball=big"], "expected PRIM:SET=VALUE"),
    "unknown_variant_set": (["--variant", "/ball:size=big"], "no variant set 'size'"),
    "unknown_prim": (["--variant", "/nowhere:size=big"], "no prim /nowhere"),
    "purpose": (["--purpose", "render,cage"], "--purpose 'cage'"),
}


@pytest.mark.parametrize("kind", sorted(BAD_STAGE_OPTIONS))
def test_bad_stage_options(kind, tmp_path, capsys):
    good = tmp_path / "ok.usda"
    good.write_text(stage_text(SPHERE_OK))
    args, needle = BAD_STAGE_OPTIONS[kind]
    assert_cli_refuses([good, *args], capsys, tmp_path, needle)


POINTS_CURVES_BAD = {
    "nan_width": ('def Points "p" {\n    point3f[] points = [(0, 0, 0)]\n    float[] widths = [nan]\n}\n', "/p"),
    "negative_width": ('def Points "p" {\n    point3f[] points = [(0, 0, 0)]\n    float[] widths = [-1]\n}\n', "/p"),
    "nan_curve_point": ('def BasisCurves "c" {\n    int[] curveVertexCounts = [2]\n'
                        '    point3f[] points = [(0, 0, 0), (nan, 0, 0)]\n}\n', "/c"),
    "curve_counts": ('def BasisCurves "c" {\n    int[] curveVertexCounts = [5]\n'
                     '    point3f[] points = [(0, 0, 0), (1, 0, 0)]\n}\n', "/c"),
    "nan_ribbon_normal": ('def BasisCurves "c" {\n    uniform token type = "linear"\n    int[] curveVertexCounts = [2]\n'
                          '    point3f[] points = [(0, 0, 0), (1, 0, 0)]\n    normal3f[] normals = [(0, nan, 1)] (\n'
                          '        interpolation = "constant"\n    )\n}\n', "/c"),
}


@pytest.mark.parametrize("kind", sorted(POINTS_CURVES_BAD))
def test_bad_points_and_curves(kind, tmp_path, capsys):
    body, needle = POINTS_CURVES_BAD[kind]
    bad = tmp_path / f"{kind}.usda"
    bad.write_text(stage_text(body))
    with pytest.raises(StageError) as info:
        warp_rt.load_stage(str(bad))
    assert_one_line(info.value, needle)
    assert_cli_refuses([bad], capsys, tmp_path, needle)


# --- content: NaN / Inf, negative sizes, wrong types -------------------------------------

MESH = ('def Mesh "m" {{\n    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n'
        '    point3f[] points = [{points}]\n{extra}    uniform token subdivisionScheme = "none"\n}}\n')
MATERIAL = ('def Material "M" {{\n    token outputs:surface.connect = </M/S.outputs:surface>\n'
            '    def Shader "S" {{\n        uniform token info:id = "UsdPreviewSurface"\n        {input}\n'
            '        token outputs:surface\n    }}\n}}\n')
OMNIPBR = ('def Material "M" {{\n    token outputs:mdl:surface.connect = </M/S.outputs:out>\n'
           '    def Shader "S" {{\n        uniform token info:implementationSource = "sourceAsset"\n'
           '        uniform asset info:mdl:sourceAsset = @OmniPBR.mdl@\n'
           '        uniform token info:mdl:sourceAsset:subIdentifier = "OmniPBR"\n        {input}\n'
           '        token outputs:out\n    }}\n}}\n')
STANDARD_SURFACE = ('def Material "M" {{\n    token outputs:mtlx:surface.connect = </M/S.outputs:surface>\n'
                    '    def Shader "S" {{\n        uniform token info:id = "ND_standard_surface_surfaceshader"\n'
                    '        {input}\n        token outputs:surface\n    }}\n}}\n')
BOUND_SPHERE = 'def Sphere "ball" (\n    prepend apiSchemas = ["MaterialBindingAPI"]\n) {\n    rel material:binding = </M>\n}\n'

CONTENT = {
    "nan_point": (MESH.format(points="(0, 0, 0), (1, nan, 0), (0, 1, 0)", extra=""), "/m"),
    "inf_point": (MESH.format(points="(0, 0, 0), (inf, 0, 0), (0, 1, 0)", extra=""), "/m"),
    "nan_normal": (MESH.format(points="(0, 0, 0), (1, 0, 0), (0, 1, 0)",
                               extra='    normal3f[] normals = [(0, 0, nan), (0, 0, 1), (0, 0, 1)] (\n'
                                     '        interpolation = "vertex"\n    )\n'), "/m"),
    "index_out_of_range": (MESH.format(points="(0, 0, 0), (1, 0, 0)", extra=""), "/m"),
    "nan_translate": ('def Sphere "ball" {\n    double3 xformOp:translate = (0, nan, 0)\n'
                      '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n', "/ball"),
    "inf_matrix": ('def Sphere "ball" {\n    matrix4d xformOp:transform = ( (1, 0, 0, 0), (0, inf, 0, 0), '
                   '(0, 0, 1, 0), (0, 0, 0, 1) )\n    uniform token[] xformOpOrder = ["xformOp:transform"]\n}\n',
                   "/ball"),
    "nan_radius": ('def Sphere "ball" {\n    double radius = nan\n}\n', "/ball"),
    "negative_radius": ('def Sphere "ball" {\n    double radius = -1\n}\n', "/ball"),
    "negative_cube": ('def Cube "box" {\n    double size = -2\n}\n', "/box"),
    "negative_cylinder_height": ('def Cylinder "can" {\n    double height = -1\n}\n', "/can"),
    "string_radius": ('def Sphere "ball" {\n    string radius = "big"\n}\n', "/ball"),
    "nan_light": (SPHERE_OK + 'def SphereLight "lamp" {\n    float inputs:intensity = nan\n}\n', "/lamp"),
    "negative_rect_light": (SPHERE_OK + 'def RectLight "rect" {\n    float inputs:width = -2\n}\n', "/rect"),
    "negative_distant_angle": (SPHERE_OK + 'def DistantLight "sun" {\n    float inputs:angle = -1\n}\n', "/sun"),
    "negative_cone_angle": (SPHERE_OK + 'def SphereLight "spot" (\n    prepend apiSchemas = ["ShapingAPI"]\n)\n'
                            '{\n    float inputs:shaping:cone:angle = -10\n}\n', "/spot"),
    "nan_focus": (SPHERE_OK + 'def SphereLight "spot" (\n    prepend apiSchemas = ["ShapingAPI"]\n)\n'
                  '{\n    float inputs:shaping:focus = nan\n}\n', "/spot"),
    "string_light_intensity": (SPHERE_OK + 'def SphereLight "lamp" {\n    string inputs:intensity = "bright"\n}\n',
                               "/lamp"),
    "nan_roughness": (BOUND_SPHERE + MATERIAL.format(input="float inputs:roughness = nan"), "roughness"),
    "string_roughness": (BOUND_SPHERE + MATERIAL.format(input='string inputs:roughness = "rough"'), "roughness"),
    "vector_diffuse_as_float": (BOUND_SPHERE + MATERIAL.format(input="float inputs:diffuseColor = 0.5"),
                                "diffuseColor"),
    "nan_omnipbr_roughness": (BOUND_SPHERE + OMNIPBR.format(input="float inputs:reflection_roughness_constant = inf"),
                              "reflection_roughness_constant"),
    "string_standard_surface_base_color": (
        BOUND_SPHERE + STANDARD_SURFACE.format(input='string inputs:base_color = "red"'), "base_color"),
    "nan_focal_length": (SPHERE_OK + 'def Camera "cam" {\n    float focalLength = nan\n}\n', "/cam"),
    "negative_focal_length": (SPHERE_OK + 'def Camera "cam" {\n    float focalLength = -5\n}\n', "/cam"),
    "bad_clipping_range": (SPHERE_OK + 'def Camera "cam" {\n    float2 clippingRange = (10, 1)\n}\n', "/cam"),
    "zero_scale_camera": (SPHERE_OK + 'def Camera "cam" {\n    float3 xformOp:scale = (0, 0, 0)\n'
                          '    uniform token[] xformOpOrder = ["xformOp:scale"]\n}\n', "/cam"),
    "no_geometry": ('def Xform "World" {\n}\n', "no renderable geometry"),
}


@pytest.mark.parametrize("case", sorted(CONTENT))
def test_bad_content(case, tmp_path, capsys):
    body, needle = CONTENT[case]
    bad = tmp_path / f"{case}.usda"
    bad.write_text(stage_text(body))
    with pytest.raises(StageError) as info:
        warp_rt.load_stage(str(bad))
    assert_one_line(info.value, needle)
    assert bad.name in str(info.value), "the message names the file"
    assert_cli_refuses([bad], capsys, tmp_path, needle)


@pytest.mark.parametrize("content", [None, "IESNA:LM-63-2002\nTILT=NONE\n1 1 1 9 9"])
def test_missing_or_garbled_ies_warns_and_renders(content, tmp_path, capsys):
    """An IES profile that cannot be read: one warning-summary line, the light renders without it."""
    if content is not None:
        (tmp_path / "p.ies").write_text(content)
    body = SPHERE_OK + ('def SphereLight "spot" (\n    prepend apiSchemas = ["ShapingAPI"]\n)\n'
                        '{\n    asset inputs:shaping:ies:file = @./p.ies@\n}\n')
    path = tmp_path / "ies.usda"
    path.write_text(stage_text(body))
    code, err, out = cli([path], capsys, tmp_path)
    assert code == 0, err
    lines = [line for line in err.splitlines() if "IES profile unreadable" in line]
    assert len(lines) == 1 and "/spot" in lines[0], err
    assert out.exists()


def test_unsupported_content_listed_once(tmp_path, capsys):
    body = SPHERE_OK + "".join(f'def BasisCurves "c{i}" {{\n}}\n' for i in range(4)) + 'def Points "p" {\n}\n'
    path = tmp_path / "unsupported.usda"
    path.write_text(stage_text(body))
    code, err, out = cli([path], capsys, tmp_path)
    assert code == 0, err
    curves = [line for line in err.splitlines() if "BasisCurves" in line]
    assert len(curves) == 1 and "4 prim(s)" in curves[0], err
    assert sum("Points" in line for line in err.splitlines()) == 1
    assert out.exists()


def test_malformed_mtlx_and_unknown_mdl_are_listed_once(tmp_path, capsys):
    """A .mtlx reference that cannot be parsed and an MDL warp_rt does not know: warnings, defaults, an image."""
    (tmp_path / "bad.mtlx").write_text('<?xml version="1.0"?>\n<materialx version="1.38">\n  <standard_surface\n')
    body = ('def Scope "MaterialX" (\n    references = @./bad.mtlx@</MaterialX>\n) {\n}\n'
            + BOUND_SPHERE + OMNIPBR.format(input="").replace("OmniPBR", "Fancy_Car_Paint"))
    path = tmp_path / "materials.usda"
    path.write_text(stage_text(body))
    code, err, out = cli([path], capsys, tmp_path)
    assert code == 0, err
    assert sum("MaterialX file cannot be read" in line and "bad.mtlx" in line for line in err.splitlines()) == 1
    assert sum("unsupported surface shader mdl:Fancy_Car_Paint.mdl" in line for line in err.splitlines()) == 1
    assert out.exists()


# --- options: command line and RenderSettings -------------------------------------------

BAD_OPTIONS = [
    (["--spp", "0"], "--spp"), (["--spp", "-3"], "--spp"), (["--spp", "many"], "--spp"),
    (["--width", "-1"], "--width"), (["--height", "0"], "--height"), (["--width", "1.5"], "--width"),
    (["--max-depth", "0"], "--max-depth"), (["--aov", "depth,normals"], "depth"),
    (["--aov", "varience"], "varience"),
    (["--threads", "0"], "--threads"), (["--seed", "-1"], "--seed"), (["--integrator", "bdpt"], "--integrator"),
    (["--camera", "/NoSuchCamera"], "/NoSuchCamera"), (["--device", "tpu"], "--device"),
    (["--min-weight", "2"], "--min-weight"), (["--min-weight", "nan"], "--min-weight"),
    (["--fresnel", "fast"], "--fresnel"), (["--sampler", "halton"], "--sampler"),
    (["--time-budget", "-1"], "--time-budget"), (["--target-error", "0"], "--target-error"),
    (["--time", "nan"], "time"), (["--shadow-samples", "0"], "--shadow-samples"), (["--bogus"], "--bogus"),
]


@pytest.mark.parametrize("args, needle", BAD_OPTIONS, ids=[" ".join(a) for a, _ in BAD_OPTIONS])
def test_bad_options(args, needle, tmp_path, capsys):
    good = tmp_path / "ok.usda"
    good.write_text(stage_text(SPHERE_OK))
    assert_cli_refuses([good, *args], capsys, tmp_path, needle)


def test_output_must_be_exr_and_writable(tmp_path, capsys):
    good = tmp_path / "ok.usda"
    good.write_text(stage_text(SPHERE_OK))
    code = main(["render", str(good), "-o", str(tmp_path / "out.png"), "--width", "8", "--height", "6"])
    err = capsys.readouterr().err
    assert code == 2 and "out.png" in err and not (tmp_path / "out.png").exists()
    code = main(["render", str(good), "-o", str(tmp_path / "missing_dir" / "o.exr"), "--width", "8", "--height", "6"])
    err = capsys.readouterr().err
    assert code == 2 and "missing_dir" in err and "Traceback" not in err


BAD_SETTINGS = [
    (dict(spp=0), "--spp"), (dict(spp=2.5), "--spp"), (dict(spp="4"), "--spp"), (dict(width=-4), "--width"),
    (dict(width=True), "--width"), (dict(height=0), "--height"), (dict(max_depth=0), "--max-depth"),
    (dict(aovs=("normals", "depth")), "depth"), (dict(aovs="normals"), "--aov"), (dict(threads=0), "--threads"),
    (dict(seed=-2), "--seed"), (dict(integrator="magic"), "--integrator"), (dict(min_weight=math.nan), "--min-weight"),
    (dict(min_weight=1.0), "--min-weight"), (dict(shadow_samples=0), "--shadow-samples"),
    (dict(glossy_samples=-1), "--glossy-samples"), (dict(fresnel="x"), "--fresnel"), (dict(sampler="x"), "--sampler"),
    (dict(time_budget=math.inf), "--time-budget"), (dict(target_error=-0.1), "--target-error"),
    (dict(aovs=("varience",)), "varience"), (dict(camera=5), "--camera"), (dict(device=0), "--device"),
    (dict(denoise="yes"), "--denoise"),
]


@pytest.mark.parametrize("kw, needle", BAD_SETTINGS, ids=[str(k) for k, _ in BAD_SETTINGS])
def test_render_settings_validate(kw, needle):
    with pytest.raises(SettingsError) as info:
        RenderSettings(**kw).validate()
    assert_one_line(info.value, needle)


def test_render_settings_refuse_unknown_options():
    """A misspelt keyword is a SettingsError naming it (with the close option), not Python's TypeError."""
    with pytest.raises(SettingsError) as info:
        RenderSettings(sppp=4)
    assert_one_line(info.value, "'sppp'")
    assert "'spp'" in str(info.value)
    with pytest.raises(SettingsError) as info:
        RenderSettings().replace(bogus=1)
    assert_one_line(info.value, "'bogus'")
    with pytest.raises(SettingsError):
        RenderSettings(*range(40))
    assert RenderSettings(spp=3).replace(seed=2) == RenderSettings(spp=3, seed=2)  # known options still work


# --- the Python API: render and write_exr ------------------------------------------------

WHITE = Material(path="/white", diffuse_color=(1.0, 1.0, 1.0))


def good_scene(**changes):
    scene = make_scene(prototypes=[quad_prototype(2.0)], placements=[(0, np.eye(4))],
                       shapes=[(SPHERE, translate(0, 0, 1), (0.5,), 0)], materials=(WHITE,),
                       lights=[point_light((0, 0, 3))], cameras=[camera()])
    return scene.replace(**changes)


def _singular_instances(scene):
    inst = scene.instances
    m = inst.object_to_world.copy()
    m[0] = np.diag([1.0, 0.0, 1.0, 1.0])
    return scene.replace(instances=type(inst)(inst.prototype, m, inst.instance_id, inst.semantic_id))


def _nan_light(scene):
    return scene.replace(lights=(point_light((0, 0, 3), (math.nan, 1.0, 1.0), path="/NanLight"),))


def _negative_rect(scene):
    return scene.replace(lights=(Light("/Rect", LightKind.RECT, np.eye(4), (1.0,) * 3, width=-1.0, height=1.0),))


def _nan_material(scene):
    return scene.replace(materials=(Material(path="/NanMat", roughness=math.nan),))


def _bad_camera(scene):
    return scene.replace(cameras=(camera(clip=(5.0, 1.0), path="/BadCam"),))


def _huge_points(scene):
    proto = scene.prototypes[0]
    pts = proto.points.astype(np.float64) * 1e39
    return scene.replace(prototypes=(type(proto)(proto.path, pts, proto.triangles, None, proto.triangle_materials),))


def _material_index(scene):
    proto = scene.prototypes[0]
    return scene.replace(prototypes=(type(proto)(proto.path, proto.points, proto.triangles, None,
                                                 np.full(proto.num_triangles, 7, np.int32)),))


API_SCENES = {
    "singular_transform": (_singular_instances, "/Mesh0"),
    "nan_light": (_nan_light, "/NanLight"),
    "negative_rect": (_negative_rect, "/Rect"),
    "nan_material": (_nan_material, "/NanMat"),
    "bad_camera": (_bad_camera, "/BadCam"),
    "points_beyond_float32": (_huge_points, "/Quad"),
    "material_index": (_material_index, "/Quad"),
}


@pytest.mark.parametrize("case", sorted(API_SCENES))
def test_render_refuses_bad_hand_built_scenes(case):
    make, needle = API_SCENES[case]
    with pytest.raises(StageError) as info:
        warp_rt.render(make(good_scene()), RenderSettings(width=8, height=6, integrator="whitted", aovs=()))
    assert_one_line(info.value, needle)


def test_render_refuses_wrong_argument_types():
    with pytest.raises(WarpRtError) as info:
        warp_rt.render("stage.usda", RenderSettings(width=8, height=6))
    assert_one_line(info.value, "Scene")
    with pytest.raises(SettingsError) as info:
        warp_rt.render(good_scene(), {"width": 8})
    assert_one_line(info.value, "RenderSettings")
    with pytest.raises(SettingsError) as info:
        warp_rt.render(good_scene(), RenderSettings(width=8, height=6, camera="/Nope"))
    assert_one_line(info.value, "/Nope")


def test_write_exr_errors_are_warp_rt_errors(tmp_path):
    film = warp_rt.render(good_scene(), RenderSettings(width=8, height=6, aovs=("normals",)))
    with pytest.raises(SettingsError) as info:
        write_exr(film, str(tmp_path / "missing" / "x.exr"))
    assert_one_line(info.value, "missing")
    with pytest.raises(SettingsError):
        write_exr(film, str(tmp_path))  # a directory
    with pytest.raises(SettingsError):
        write_exr(film, 12)
    broken = Film(beauty=np.zeros((6, 8), np.float32))
    with pytest.raises(WarpRtError) as info:
        write_exr(broken, str(tmp_path / "b.exr"))
    assert_one_line(info.value, "beauty")
    film.aovs["normals"] = film.aovs["normals"][..., :2]
    with pytest.raises(WarpRtError) as info:
        write_exr(film, str(tmp_path / "c.exr"))
    assert_one_line(info.value, "normals")
    assert not list(tmp_path.iterdir())  # nothing written, no temporaries


def test_camera_beyond_float32_range(tmp_path, capsys):
    bad = tmp_path / "far_camera.usda"
    bad.write_text(stage_text(SPHERE_OK + 'def Camera "cam" {\n    double3 xformOp:translate = (1e39, 0, 0)\n'
                              '    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n'))
    with pytest.raises(StageError) as info:
        warp_rt.load_stage(str(bad))
    assert_one_line(info.value, "/cam")
    assert_cli_refuses([bad], capsys, tmp_path, "/cam")


def test_bad_inline_threshold_environment_is_one_line(tmp_path):
    """``$WARP_RT_INLINE_THRESHOLD`` (rendering.compile_flags) that is neither a whole number nor ``warp``: one
    line, exit 2, no file, refused before anything compiles.  A fresh process: within one, a kernel cached by
    an earlier test would not read the variable again."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    stage = Path(__file__).resolve().parents[2] / "stages" / "cornell_box.usda"
    out = tmp_path / "out.exr"
    env = dict(os.environ, WARP_RT_INLINE_THRESHOLD="fast")
    r = subprocess.run([sys.executable, "-m", "warp_rt.cli", "render", str(stage), "--integrator", "path", "--width",
                        "8", "--height", "6", "--spp", "1", "-o", str(out)], env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 2, r.stderr
    errors = [line for line in r.stderr.splitlines() if line.startswith("warp-rt: error:")]
    assert errors == ["warp-rt: error: WARP_RT_INLINE_THRESHOLD='fast': expected a positive whole number or 'warp'"]
    assert "Traceback" not in r.stderr and "compiling" not in r.stderr
    assert list(tmp_path.iterdir()) == []
