"""USD content real assets hold: tolerant composition, stage options, default light, primvar readers,
points, curves and skinning -- against closed forms."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import require_asset

import warp_rt
from warp_rt.camera_model import camera_model, generate_rays
from warp_rt.default_light import DEFAULT_LIGHT_WARNING, NO_LIGHT_WARNING, with_default_light
from warp_rt.errors import SettingsError, StageError
from warp_rt.scene import LightKind, ShapeKind
from warp_rt.stage_options import parse_purposes, parse_variant

ASSETS = Path(__file__).resolve().parents[1].parent / "shared" / "usd_assets"
W, H = 48, 32

CAMERA = """
def Camera "Cam"
{
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
"""


def write(path: Path, body: str, header: str = "") -> str:
    path.write_text(f"#usda 1.0\n(\n    upAxis = \"Y\"\n{header}\n)\n{body}\n")
    return str(path)


def rays(scene, w=W, h=H):
    model = camera_model(scene.cameras[0], w, h)
    ys, xs = np.mgrid[0:h, 0:w]
    o, d = generate_rays(model, xs.ravel() + 0.5, ys.ravel() + 0.5)
    return o.reshape(h, w, 3), d.reshape(h, w, 3)


def ray_sphere(o, d, c, r):
    oc = o - np.asarray(c, np.float64)
    b = np.einsum("hwi,hwi->hw", oc, d)
    disc = b * b - (np.einsum("hwi,hwi->hw", oc, oc) - r * r)
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc >= 0) & (t > 0), t, np.inf)


def raycast(scene, aovs=("distance_to_camera", "albedo", "instance_id")):
    return warp_rt.render(scene, warp_rt.RenderSettings(width=W, height=H, aovs=aovs))


# ---------------------------------------------------------------------------
# 1. Composition that tolerates what a user cannot fix
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def broken_refs(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("refs")
    (d / "corrupt.usda").write_bytes(b"garbage\x00\x01 not a layer")
    (d / "look.mtlx").write_text('<?xml version="1.0"?><materialx version="1.38"></materialx>\n')
    write(d / "missing_ref.usda", 'def Xform "World"\n{\n    def Xform "A" ( prepend references = @missing.usda@ )\n'
          '    {\n    }\n    def Sphere "S"\n    {\n        double radius = 1\n    }\n}\n' + CAMERA)
    write(d / "many.usda", 'def Xform "World"\n{\n    def Xform "A" ( prepend references = @corrupt.usda@ )\n'
          '    {\n    }\n    def Xform "B" ( prepend payload = @look.mtlx@ )\n    {\n    }\n'
          '    def Sphere "S"\n    {\n        double radius = 1\n    }\n}\n', header="    subLayers = [@gone.usda@]")
    return d


def composition_warnings(scene):
    return {r: p for r, p in scene.warnings.entries.items() if r.startswith("composition error")}


def test_missing_reference_renders_with_one_warning_and_strict_fails(broken_refs):
    path = str(broken_refs / "missing_ref.usda")
    scene = warp_rt.load_stage(path)
    found = composition_warnings(scene)
    assert len(found) == 1
    (reason, prims), = found.items()
    assert "@missing.usda@" in reason and "</World/A>" in reason and prims == ["/World/A"]
    film = raycast(scene, aovs=("distance_to_camera",))
    o, d = rays(scene)
    np.testing.assert_allclose(film.aovs["distance_to_camera"], ray_sphere(o, d, (0, 0, 0), 1.0), rtol=2e-5)
    with pytest.raises(StageError, match=r"missing\.usda.*--strict"):
        warp_rt.load_stage(path, strict=True)


def test_mtlx_corrupt_reference_and_missing_sublayer_are_warnings(broken_refs):
    scene = warp_rt.load_stage(str(broken_refs / "many.usda"))
    found = composition_warnings(scene)
    text = " ".join(found)
    assert len(found) == 3, found
    assert "look.mtlx" in text and "corrupt.usda" in text and "gone.usda" in text
    assert "SDF_FORMAT_ARGS" not in text
    assert len(scene.shapes) == 1


def test_cli_strict_is_one_line_exit_2(broken_refs, tmp_path):
    env_path = str(Path(__file__).resolve().parents[1])
    cmd = [sys.executable, "-m", "warp_rt.cli", "info", "--strict", str(broken_refs / "missing_ref.usda")]
    run = subprocess.run(cmd, capture_output=True, text=True, env={"PYTHONPATH": env_path}, timeout=120)
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and run.stderr.startswith("warp-rt: error: ") and "missing.usda" in run.stderr
    run = subprocess.run(cmd[:4] + cmd[5:], capture_output=True, text=True, env={"PYTHONPATH": env_path}, timeout=120)
    assert run.returncode == 0 and "composition error (skipped" in run.stdout


def test_corrupt_root_layer_stays_an_error(broken_refs):
    with pytest.raises(StageError, match="cannot open USD stage"):
        warp_rt.load_stage(str(broken_refs / "corrupt.usda"))


# ---------------------------------------------------------------------------
# 8. Stage selection
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def selection_stage(tmp_path_factory) -> str:
    d = tmp_path_factory.mktemp("sel")
    write(d / "payload.usda", 'def Xform "P"\n{\n    def Sphere "Far"\n    {\n        double radius = 0.5\n'
          '        double3 xformOp:translate = (3, 0, 0)\n        uniform token[] xformOpOrder = ["xformOp:translate"]\n'
          '    }\n}\n', header='    defaultPrim = "P"')
    body = """
def Xform "World" (
    variants = { string shape = "small" }
    prepend variantSets = "shape"
)
{
    variantSet "shape" = {
        "small" {
            def Sphere "Ball"
            {
                double radius = 0.5
            }
        }
        "big" {
            def Sphere "Ball"
            {
                double radius = 2
            }
        }
    }
    def Sphere "Proxy" (
    )
    {
        uniform token purpose = "proxy"
        double radius = 0.25
        double3 xformOp:translate = (-3, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def Xform "Loaded" ( prepend payload = @payload.usda@ )
    {
    }
}
"""
    return write(d / "sel.usda", body + CAMERA)


def test_variant_load_and_purpose_select_what_is_drawn(selection_stage):
    def radii(scene):
        return sorted(float(r) for r in scene.shapes.params[:, 0])

    assert radii(warp_rt.load_stage(selection_stage)) == [0.5, 0.5]
    assert radii(warp_rt.load_stage(selection_stage, variants=["/World:shape=big"])) == [0.5, 2.0]
    assert radii(warp_rt.load_stage(selection_stage, load="none")) == [0.5]
    assert radii(warp_rt.load_stage(selection_stage, purposes="render,proxy")) == [0.25, 0.5, 0.5]


@pytest.mark.parametrize("kwargs, match", [
    ({"variants": ["/World:shape"]}, "expected PRIM:SET=VALUE"),
    ({"variants": ["/World:colour=red"]}, "no variant set 'colour'.*variant sets: shape"),
    ({"variants": ["/World:shape=huge"]}, "no variant 'huge'.*variants: big, small"),
    ({"variants": ["/Nope:shape=big"]}, "no prim /Nope"),
    ({"purposes": "render,cage"}, "--purpose 'cage'"),
    ({"load": "some"}, "--load 'some'"),
])
def test_bad_stage_options_are_one_line_errors(selection_stage, kwargs, match):
    with pytest.raises(SettingsError, match=match) as err:
        warp_rt.load_stage(selection_stage, **kwargs)
    assert "\n" not in str(err.value)


def test_option_parsers():
    sel = parse_variant("/A/B:modelVariant=Fancy")
    assert (sel.prim, sel.variant_set, sel.value) == ("/A/B", "modelVariant", "Fancy")
    assert parse_purposes("proxy, guide,proxy") == ("proxy", "guide")
    for bad in ("A:set=v", "/A:=v", "/A:set=", "/A"):
        with pytest.raises(SettingsError):
            parse_variant(bad)


# ---------------------------------------------------------------------------
# 2. Default lighting
# ---------------------------------------------------------------------------


def test_default_light_rig_follows_the_camera(broken_refs):
    path = str(broken_refs / "missing_ref.usda")
    scene = warp_rt.load_stage(path)
    assert scene.default_light and DEFAULT_LIGHT_WARNING in scene.warnings.entries and not scene.lights
    lit = with_default_light(scene, scene.cameras[0])
    assert lit is with_default_light(scene, scene.cameras[0])  # built once: one device scene
    kinds = sorted(LightKind(light.kind).name for light in lit.lights)
    assert kinds == ["DISTANT", "DOME"]
    head = next(light for light in lit.lights if light.kind == LightKind.DISTANT)
    emits = -head.object_to_world[:3, 2]
    np.testing.assert_allclose(emits, [0.0, 0.0, -1.0], atol=1e-12)  # along the camera's view (-Z)
    off = warp_rt.load_stage(path, default_light=False)
    assert not off.default_light and NO_LIGHT_WARNING in off.warnings.entries


def test_default_light_lights_the_stage(broken_refs):
    """Whitted render of a grey sphere: lit by the rig (diffuse 0.18 * 0.9 from the headlight at least, plus a
    specular highlight: the headlight's mirror direction is the camera), black without it; the headlight's
    cosine makes the rim darker than the centre."""
    path = str(broken_refs / "missing_ref.usda")
    settings = warp_rt.RenderSettings(width=W, height=H, integrator="whitted", aovs=())
    lit = warp_rt.render(warp_rt.load_stage(path), settings).beauty
    dark = warp_rt.render(warp_rt.load_stage(path, default_light=False), settings).beauty
    centre = lit[H // 2, W // 2, :3]
    assert np.all(centre >= 0.18 * 0.9 * 0.96 - 1e-3), centre  # diffuse under the headlight, 4% Fresnel off
    scene = warp_rt.load_stage(path)
    o, d = rays(scene)
    t = ray_sphere(o, d, (0, 0, 0), 1.0)
    cos = np.abs(np.einsum("hwi,hwi->hw", (o + t[..., None] * d), d))  # |n . view| on the unit sphere
    rim = np.isfinite(t) & (cos < 0.3)
    assert rim.any() and float(lit[rim, :3].max()) < float(centre.min())
    assert float(np.abs(dark[H // 2, W // 2, :3]).max()) == 0.0


# ---------------------------------------------------------------------------
# 4. Primvar readers and displayColor
# ---------------------------------------------------------------------------

PRIMVAR_STAGE = """
def Mesh "Vertex"
{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-3, 0.2, 0), (-0.2, 0.2, 0), (-0.2, 2, 0), (-3, 2, 0)]
    color3f[] primvars:displayColor = [(0, 1, 0.25), (1, 0, 0.25), (1, 0, 0.25), (0, 1, 0.25)] (
        interpolation = "vertex"
    )
}
def Mesh "FaceVarying" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [4, 4]
    int[] faceVertexIndices = [0, 1, 4, 5, 1, 2, 3, 4]
    point3f[] points = [(0.2, 0.2, 0), (1.6, 0.2, 0), (3, 0.2, 0), (3, 2, 0), (1.6, 2, 0), (0.2, 2, 0)]
    color3f[] primvars:tint = [(0.9, 0.1, 0.1), (0.1, 0.9, 0.1)] (
        interpolation = "uniform"
    )
    rel material:binding = </Looks/Tinted>
}
def Mesh "NoTint" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(0.2, -2, 0), (3, -2, 0), (3, -0.2, 0), (0.2, -0.2, 0)]
    rel material:binding = </Looks/Tinted>
}
def Sphere "Ball"
{
    double radius = 0.8
    color3f[] primvars:displayColor = [(0.2, 0.4, 0.6)]
    double3 xformOp:translate = (-1.6, -1.1, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Scope "Looks"
{
    def Material "Tinted"
    {
        token outputs:surface.connect = </Looks/Tinted/Surface.outputs:surface>
        def Shader "Surface"
        {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Looks/Tinted/Tint.outputs:result>
            float inputs:roughness.connect = </Looks/Tinted/Rough.outputs:result>
            token outputs:surface
        }
        def Shader "Tint"
        {
            uniform token info:id = "UsdPrimvarReader_float3"
            string inputs:varname = "tint"
            float3 inputs:fallback = (0.3, 0.6, 0.9)
            float3 outputs:result
        }
        def Shader "Rough"
        {
            uniform token info:id = "UsdPrimvarReader_float"
            string inputs:varname = "rough"
            float inputs:fallback = 0.7
            float outputs:result
        }
    }
}
"""


@pytest.fixture(scope="module")
def primvar_scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("pv")
    return warp_rt.load_stage(write(d / "pv.usda", PRIMVAR_STAGE + CAMERA))


def test_primvar_readers_need_no_warning(primvar_scene):
    reasons = " ".join(primvar_scene.warnings.entries)
    assert "PrimvarReader" not in reasons and "fallback used" not in reasons
    from warp_rt.features import compute_features

    display = [m for m in primvar_scene.materials if m.path == "<displayColor>" and m.texture_inputs]
    assert [b.input for m in display for b in m.texture_inputs] == ["diffuseColor"]  # no displayOpacity authored
    feats = compute_features(primvar_scene, warp_rt.RenderSettings(integrator="whitted", aovs=()).validate())
    assert not feats.refraction


def test_primvar_float_reader_fallback_lands_in_its_channel(primvar_scene):
    proto = next(p for p in primvar_scene.prototypes if p.path == "/NoTint")
    # diffuse at channels 0..2 (float3 fallback), roughness at 3 (float fallback): no primvar authored
    np.testing.assert_allclose(proto.corner_primvars.reshape(-1, 4), np.tile([0.3, 0.6, 0.9, 0.7], (6, 1)), atol=1e-7)


def test_primvar_display_color_lands_in_the_albedo_aov(primvar_scene):
    scene = primvar_scene
    film = raycast(scene)
    o, d = rays(scene)
    t = -o[..., 2] / d[..., 2]
    p = o + t[..., None] * d
    albedo = film.aovs["albedo"]
    x, y = p[..., 0], p[..., 1]
    inside = lambda x0, x1, y0, y1: (x > x0 + 0.05) & (x < x1 - 0.05) & (y > y0 + 0.05) & (y < y1 - 0.05)  # noqa: E731
    # vertex displayColor (no material: USD's fallback material), linear in x
    m = inside(-3, -0.2, 0.2, 2)
    s = (x[m] + 3) / 2.8
    np.testing.assert_allclose(albedo[m], np.stack([s, 1 - s, np.full_like(s, 0.25)], -1), atol=2e-5)
    # uniform custom primvar through UsdPrimvarReader_float3, one value per face
    m = inside(0.2, 1.6, 0.2, 2)
    np.testing.assert_allclose(albedo[m], np.broadcast_to([0.9, 0.1, 0.1], albedo[m].shape), atol=1e-6)
    m = inside(1.6, 3, 0.2, 2)
    np.testing.assert_allclose(albedo[m], np.broadcast_to([0.1, 0.9, 0.1], albedo[m].shape), atol=1e-6)
    # the same material on a mesh without the primvar: the reader's fallback
    m = inside(0.2, 3, -2, -0.2)
    np.testing.assert_allclose(albedo[m], np.broadcast_to([0.3, 0.6, 0.9], albedo[m].shape), atol=1e-6)
    # constant displayColor on an implicit sphere (baked into its material)
    on_ball = np.isfinite(ray_sphere(o, d, (-1.6, -1.1, 0), 0.79))
    assert on_ball.sum() > 10
    np.testing.assert_allclose(albedo[on_ball], np.broadcast_to([0.2, 0.4, 0.6], albedo[on_ball].shape), atol=1e-6)


def _cube_mesh(name: str, centre: float, half: float, primvar: str) -> str:
    """A Catmull-Clark cube (the schema's fallback scheme: no subdivisionScheme authored) at x = centre."""
    corners = [(centre + half * x, half * y, half * z) for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)]
    faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    pts = ", ".join(f"({a:g}, {b:g}, {c:g})" for a, b, c in corners)
    return f"""
def Mesh "{name}"
{{
    int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
    int[] faceVertexIndices = [{", ".join(str(i) for f in faces for i in f)}]
    point3f[] points = [{pts}]
    {primvar}
}}
"""


#: distinct colours of the uniform cube's faces, in faceVertexCounts order (-z, +z, -y, +y, -x, +x)
FACE_COLOURS = np.array([[0.9, 0.1, 0.1], [0.1, 0.9, 0.1], [0.1, 0.1, 0.9],
                         [0.9, 0.9, 0.1], [0.1, 0.9, 0.9], [0.9, 0.1, 0.9]])
SUBDIV_CENTRE, SUBDIV_HALF = 0.85, 0.6


@pytest.fixture(scope="module")
def subdiv_primvar_scene(tmp_path_factory):
    c, h = SUBDIV_CENTRE, SUBDIV_HALF
    # vertex displayColor affine in the cage points: 0.5 + 0.25 (P - centre) / half
    vertex_colours = [(0.5 + 0.25 * x, 0.5 + 0.25 * y, 0.5 + 0.25 * z)
                      for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)]
    vertex = "color3f[] primvars:displayColor = [" + ", ".join(f"({a:g}, {b:g}, {c_:g})" for a, b, c_ in vertex_colours)
    vertex += '] (\n        interpolation = "vertex"\n    )'
    uniform = "color3f[] primvars:displayColor = [" + ", ".join(f"({a:g}, {b:g}, {c_:g})" for a, b, c_ in FACE_COLOURS)
    uniform += '] (\n        interpolation = "uniform"\n    )'
    body = _cube_mesh("VertexCube", -c, h, vertex) + _cube_mesh("UniformCube", c, h, uniform) + CAMERA
    return warp_rt.load_stage(write(tmp_path_factory.mktemp("spv") / "subdiv_pv.usda", body), subdiv_level=2)


def test_primvars_of_subdivision_surfaces_are_refined_with_them(subdiv_primvar_scene):
    scene = subdiv_primvar_scene
    protos = {p.path: p for p in scene.prototypes}
    vert, unif = protos["/VertexCube"], protos["/UniformCube"]
    assert vert.subdivision.startswith("catmullClark level 2") and unif.subdivision.startswith("catmullClark level 2")
    assert vert.num_triangles == unif.num_triangles == 6 * 16 * 2
    # limit masks sum to one, so an affine function of the cage points refines to the same
    # affine function of the limit points: corner colours = 0.5 + 0.25 (limit P - centre) / half
    corner_points = vert.points[vert.triangles].astype(np.float64)
    centre = np.array([-SUBDIV_CENTRE, 0.0, 0.0])
    np.testing.assert_allclose(vert.corner_primvars[..., :3], 0.5 + 0.25 * (corner_points - centre) / SUBDIV_HALF,
                               atol=1e-6)
    # uniform: each refined triangle carries its parent face's colour, 32 triangles per cage face
    per_tri = unif.corner_primvars[..., :3]
    assert np.all(per_tri == per_tri[:, :1])
    match = np.all(np.abs(per_tri[:, 0, None, :] - FACE_COLOURS[None].astype(np.float32)) < 1e-7, axis=2)
    assert np.all(match.sum(axis=1) == 1)
    np.testing.assert_array_equal(match.sum(axis=0), np.full(6, 32))

    # the albedo AOV: barycentric colours on flat triangles are that affine function of the hit point
    film = raycast(scene)
    o, d = rays(scene)
    t = film.aovs["distance_to_camera"].astype(np.float64)
    hit = np.isfinite(t)
    p = o + np.where(hit, t, 0.0)[..., None] * d
    albedo = film.aovs["albedo"]
    on_vert = hit & (p[..., 0] < 0)
    on_unif = hit & (p[..., 0] > 0)
    assert on_vert.sum() > 60 and on_unif.sum() > 60
    np.testing.assert_allclose(albedo[on_vert], 0.5 + 0.25 * (p[on_vert] - centre) / SUBDIV_HALF, atol=2e-4)
    # uniform: every pixel exactly one face colour; the +z face (facing the camera) at the cube's centre
    diff = np.abs(albedo[on_unif][:, None, :] - FACE_COLOURS[None].astype(np.float32)).max(axis=2)
    assert np.all(diff.min(axis=1) < 1e-6)
    cy, cx = H // 2, int(np.argmin(np.abs(np.where(on_unif, p[..., 0], np.inf)[H // 2] - SUBDIV_CENTRE)))
    np.testing.assert_allclose(albedo[cy, cx], FACE_COLOURS[1], atol=1e-6)


# ---------------------------------------------------------------------------
# 7. Points, curves, skinning
# ---------------------------------------------------------------------------

POINTS_CURVES = """
def Points "Pts"
{
    point3f[] points = [(-2, -1, 0), (0, -1, 0), (2, -1, 0)]
    float[] widths = [0.5, 1.0, 1.5] (
        interpolation = "vertex"
    )
    color3f[] primvars:displayColor = [(1, 0, 0), (0, 1, 0), (0, 0, 1)] (
        interpolation = "vertex"
    )
}
def BasisCurves "Tube"
{
    uniform token type = "linear"
    int[] curveVertexCounts = [3]
    point3f[] points = [(-2.5, 1.2, 0), (0, 1.2, 0), (2.5, 1.2, 0)]
    float[] widths = [0.6] (
        interpolation = "constant"
    )
}
"""


@pytest.fixture(scope="module")
def points_curves_scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("pc")
    return warp_rt.load_stage(write(d / "pc.usda", POINTS_CURVES + CAMERA))


def test_points_and_curves_have_exact_depths(points_curves_scene):
    scene = points_curves_scene
    film = raycast(scene)
    o, d = rays(scene)
    t = np.full(o.shape[:2], np.inf)
    for cx, r in ((-2, 0.25), (0, 0.5), (2, 0.75)):
        t = np.minimum(t, ray_sphere(o, d, (cx, -1, 0), r))
    # the tube: a cylinder of radius 0.3 along x at y = 1.2, z = 0, x in [-2.5, 2.5], round ends
    r = 0.3
    oy, oz = o[..., 1] - 1.2, o[..., 2]
    a = d[..., 1] ** 2 + d[..., 2] ** 2
    b = oy * d[..., 1] + oz * d[..., 2]
    c = oy * oy + oz * oz - r * r
    disc = b * b - a * c
    tc = (-b - np.sqrt(np.maximum(disc, 0))) / a
    xc = o[..., 0] + tc * d[..., 0]
    t = np.minimum(t, np.where((disc >= 0) & (np.abs(xc) <= 2.5), tc, np.inf))
    for cx in (-2.5, 2.5):
        t = np.minimum(t, ray_sphere(o, d, (cx, 1.2, 0), r))
    got = film.aovs["distance_to_camera"]
    assert np.isfinite(t).sum() > 100
    np.testing.assert_allclose(got, t, rtol=2e-5)
    # per-point displayColor
    for cx, rad, colour in ((-2, 0.24, (1, 0, 0)), (0, 0.49, (0, 1, 0)), (2, 0.74, (0, 0, 1))):
        on = np.isfinite(ray_sphere(o, d, (cx, -1, 0), rad))
        np.testing.assert_allclose(film.aovs["albedo"][on], np.broadcast_to(colour, (int(on.sum()), 3)), atol=1e-6)


def test_cubic_curves_follow_their_basis():
    from warp_rt.usd.points_curves import CUBIC_SAMPLES, _cubic_polyline

    cv = np.array([[0, 0, 0], [1, 2, 0], [3, 2, 0], [4, 0, 1]], np.float64)
    w = np.ones(4)
    pts, _ = _cubic_polyline(cv, w, "bspline", "nonperiodic")
    np.testing.assert_allclose(pts[0], (cv[0] + 4 * cv[1] + cv[2]) / 6)
    np.testing.assert_allclose(pts[-1], (cv[1] + 4 * cv[2] + cv[3]) / 6)
    pts, _ = _cubic_polyline(cv, w, "bezier", "nonperiodic")
    np.testing.assert_allclose(pts[[0, -1]], cv[[0, 3]])
    np.testing.assert_allclose(pts[CUBIC_SAMPLES // 2], (cv[0] + 3 * cv[1] + 3 * cv[2] + cv[3]) / 8)
    pts, _ = _cubic_polyline(cv, w, "catmullRom", "nonperiodic")
    np.testing.assert_allclose(pts[[0, -1]], cv[[1, 2]])


SKEL = """
def SkelRoot "Root"
{
    def Skeleton "Skel" (
        prepend apiSchemas = ["SkelBindingAPI"]
    )
    {
        uniform token[] joints = ["A", "A/B"]
        uniform matrix4d[] bindTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)), ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,1,0,1))]
        uniform matrix4d[] restTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)), ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,1,0,1))]
        rel skel:animationSource = </Root/Skel/Anim>
        def SkelAnimation "Anim"
        {
            uniform token[] joints = ["A", "A/B"]
            float3[] translations.timeSamples = { 0: [(0,0,0), (0,1,0)], 10: [(0,0,0), (2,1,0)] }
            quatf[] rotations = [(1,0,0,0), (1,0,0,0)]
            half3[] scales = [(1,1,1), (1,1,1)]
        }
    }
    def Mesh "Quad" (
        prepend apiSchemas = ["SkelBindingAPI"]
    )
    {
        uniform token subdivisionScheme = "none"
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-1,0,0), (1,0,0), (1,2,0), (-1,2,0)]
        int[] primvars:skel:jointIndices = [0, 0, 1, 1] (
            elementSize = 1
            interpolation = "vertex"
        )
        float[] primvars:skel:jointWeights = [1, 1, 1, 1] (
            elementSize = 1
            interpolation = "vertex"
        )
        rel skel:skeleton = </Root/Skel>
        double3 xformOp:translate = (0, -1, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}
"""


def test_skinned_mesh_at_two_time_codes(tmp_path):
    path = write(tmp_path / "skel.usda", SKEL + CAMERA, header="    startTimeCode = 0\n    endTimeCode = 10")
    before = Path(path).read_bytes()
    rest = np.array([[-1, 0, 0], [1, 0, 0], [1, 2, 0], [-1, 2, 0]], np.float64)
    for time in (0.0, 6.0):
        scene = warp_rt.load_stage(path, time=time)
        # joint B moves 0.2 * time along x; the top vertices follow it; the mesh's own xform
        # (a translate) is not applied to skinned points (UsdSkel), so they land in the skeleton's space
        want = rest + np.array([[0, 0, 0], [0, 0, 0], [0.2 * time, 0, 0], [0.2 * time, 0, 0]])
        world = scene.prototypes[0].points @ scene.instances.object_to_world[0][:3, :3].T \
            + scene.instances.object_to_world[0][:3, 3]
        np.testing.assert_allclose(world, want, atol=1e-6)
        film = raycast(scene, aovs=("distance_to_camera",))
        o, d = rays(scene)
        t = -o[..., 2] / d[..., 2]
        p = o + t[..., None] * d
        # inside the posed quad (a parallelogram): 0 < y < 2, -1 + 0.1 t y < x < 1 + 0.1 t y
        shift = 0.1 * time * p[..., 1]
        inside = (p[..., 1] > 0.05) & (p[..., 1] < 1.95) & (p[..., 0] > -1 + shift + 0.05) & (p[..., 0] < 1 + shift - 0.05)
        outside = (p[..., 1] < -0.05) | (p[..., 1] > 2.05) | (p[..., 0] < -1 + shift - 0.05) | (p[..., 0] > 1 + shift + 0.05)
        got = film.aovs["distance_to_camera"]
        np.testing.assert_allclose(got[inside], t[inside], rtol=2e-5)
        assert np.all(np.isinf(got[outside]))
    assert Path(path).read_bytes() == before  # posed on the session layer only


# ---------------------------------------------------------------------------
# Shared assets: what `warp-rt info` still lists
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("asset", ["teapot/Teapot.usd", "subdiv_pyramids/Creases_SpinningPyramids.usda",
                                   "texcoord/TextureCoordinateTest.usda", "normals_usdz/NormalsTextureBiasAndScale.usdz"])
def test_shared_assets_skip_no_primvar_reader_nor_composition(asset):
    from warp_rt.info import describe_scene

    path = require_asset(ASSETS / asset)
    scene = warp_rt.load_stage(str(path))
    text = describe_scene(scene)
    skipped = text.split("skipped or approximated", 1)[1]
    assert "PrimvarReader" not in skipped and "composition error" not in skipped
    reasons = list(scene.warnings.entries)
    assert len(reasons) == len(set(reasons))
    if asset.startswith("teapot"):
        assert scene.default_light and DEFAULT_LIGHT_WARNING in scene.warnings.entries
        assert scene.materials[scene.prototypes[0].triangle_materials[0]].texture_inputs  # the primvar reader
        assert ShapeKind.SPHERE not in scene.shapes.kind


# ---------------------------------------------------------------------------
# 5. GeomSubsets with materialBind
# ---------------------------------------------------------------------------

SUBSETS = """
def Mesh "Grid" (
    prepend apiSchemas = ["MaterialBindingAPI", "CollectionAPI:blue"]
)
{
    rel collection:blue:includes = </Grid/ByCollection>
    rel material:binding:collection:blue = [</Grid.collection:blue>, </Looks/Blue>]
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [4, 4, 4]
    int[] faceVertexIndices = [0, 1, 5, 4, 1, 2, 6, 5, 2, 3, 7, 6]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0), (0, 1, 0), (1, 1, 0), (2, 1, 0), (3, 1, 0)]
    color3f[] primvars:displayColor = [(0.1, 0.2, 0.3), (0.4, 0.5, 0.6), (0.7, 0.8, 0.9)] (
        interpolation = "uniform"
    )
    rel material:binding = </Looks/Red>
    uniform token subsetFamily:materialBind:familyType = "nonOverlapping"
    def GeomSubset "ByCollection"
    {
        uniform token elementType = "face"
        uniform token familyName = "materialBind"
        int[] indices = [1, 7]
    }
    def GeomSubset "Display" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        uniform token elementType = "face"
        uniform token familyName = "materialBind"
        int[] indices = [2]
        rel material:binding = </Looks/Display>
    }
}
def Scope "Looks"
{
    def Material "Red"
    {
        token outputs:surface.connect = </Looks/Red/S.outputs:surface>
        def Shader "S"
        {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (1, 0, 0)
            token outputs:surface
        }
    }
    def Material "Blue"
    {
        token outputs:surface.connect = </Looks/Blue/S.outputs:surface>
        def Shader "S"
        {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (0, 0, 1)
            token outputs:surface
        }
    }
    def Material "Display"
    {
        token outputs:surface.connect = </Looks/Display/S.outputs:surface>
        def Shader "S"
        {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Looks/Display/Read.outputs:result>
            token outputs:surface
        }
        def Shader "Read"
        {
            uniform token info:id = "UsdPrimvarReader_float3"
            string inputs:varname = "displayColor"
            float3 outputs:result
        }
    }
}
"""


def test_geom_subsets_bind_by_collection_and_read_primvars(tmp_path):
    """Faces 0 / 1 / 2: the mesh's red, blue through a collection binding naming the subset, and a
    subset material reading the mesh's uniform displayColor (face 2's value); index 7 is warned."""
    path = write(tmp_path / "subsets.usda", SUBSETS)
    scene = warp_rt.load_stage(path)
    (proto,) = scene.prototypes
    centroid_x = proto.points[proto.triangles].mean(axis=1)[:, 0]
    face = np.floor(centroid_x).astype(int)
    paths = [scene.materials[m].path for m in proto.triangle_materials]
    assert [paths[i] for i in np.argsort(face, kind="stable")] == (
        ["/Looks/Red"] * 2 + ["/Looks/Blue"] * 2 + ["/Looks/Display"] * 2)
    on_face2 = face == 2
    np.testing.assert_allclose(proto.corner_primvars[on_face2][..., :3].reshape(-1, 3),
                               np.tile([0.7, 0.8, 0.9], (6, 1)), atol=1e-7)
    assert scene.warnings.entries["GeomSubset indices outside the mesh's faces ignored"] == ["/Grid/ByCollection"]


def test_time_sampled_points_are_read_at_the_time(tmp_path):
    body = """
def Points "P"
{
    point3f[] points.timeSamples = { 0: [(0, 0, 0)], 10: [(5, 0, 0)] }
    float[] widths = [0.5]
}
"""
    path = write(tmp_path / "tp.usda", body)
    for time, x in ((0.0, 0.0), (4.0, 2.0), (10.0, 5.0)):
        shapes = warp_rt.load_stage(path, time=time).shapes
        np.testing.assert_allclose(shapes.object_to_world[0][:3, 3], [x, 0, 0], atol=1e-12)
        assert float(shapes.params[0, 0]) == 0.25


def test_teapot_variant_selection():
    path = require_asset(ASSETS / "teapot" / "Teapot.usd")
    utah = warp_rt.load_stage(str(path))
    fancy = warp_rt.load_stage(str(path), variants=["/Teapot:modelVariant=Fancy"])
    assert [m.path for m in utah.materials[1:]] == ["/Teapot/Materials/Ceramic"]
    assert [m.path for m in fancy.materials[1:]] == ["/Teapot/Materials/PorcelainFlowers"]
    assert fancy.num_triangles != utah.num_triangles
    with pytest.raises(SettingsError, match="variants: Fancy, Utah"):
        warp_rt.load_stage(str(path), variants=["/Teapot:modelVariant=Tiny"])
