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
from warp_rt.core.camera_model import camera_model, generate_rays
from warp_rt.core.default_light import DEFAULT_LIGHT_WARNING, NO_LIGHT_WARNING, with_default_light
from warp_rt.core.errors import SettingsError, StageError
from warp_rt.core.scene import LightKind, ShapeKind
from warp_rt.core.stage_options import parse_purposes, parse_variant
from paths import ASSETS, REPO

ASSETS = ASSETS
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


@pytest.mark.subprocess
def test_cli_strict_is_one_line_exit_2(broken_refs, tmp_path):
    env_path = str(REPO)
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
    ({"view_resolution": (0, 10)}, "view_resolution must be"),
    ({"view_resolution": "640x480"}, "view_resolution must be"),
    ({"view_camera": 3}, "view_camera must be"),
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
    from warp_rt.rendering.features import compute_features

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


RIBBONS = """
def BasisCurves "Facing"
{
    uniform token type = "linear"
    int[] curveVertexCounts = [2]
    point3f[] points = [(-2, 1, 0), (2, 1, 0)]
    float[] widths = [0.8] (
        interpolation = "constant"
    )
    normal3f[] normals = [(0, 0, 1)] (
        interpolation = "constant"
    )
}
def BasisCurves "Tilted"
{
    uniform token type = "cubic"
    uniform token basis = "bezier"
    int[] curveVertexCounts = [4]
    point3f[] points = [(-2, -1, 0), (-0.5, -1, 0), (0.5, -1, 0), (2, -1, 0)]
    float[] widths = [0.8, 0.8, 0.8, 0.8] (
        interpolation = "vertex"
    )
    normal3f[] primvars:normals = [(0, 0.70710678, 0.70710678), (0, 0.70710678, 0.70710678)] (
        interpolation = "varying"
    )
}
def BasisCurves "BadNormals"
{
    uniform token type = "linear"
    int[] curveVertexCounts = [2]
    point3f[] points = [(-1, 0, 0), (1, 0, 0)]
    float[] widths = [0.2]
    normal3f[] normals = [(0, 0, 1), (0, 0, 1), (0, 0, 1)] (
        interpolation = "vertex"
    )
}
"""


def test_ribbons_have_exact_depths():
    """Curves with normals are oriented ribbons (UsdGeomBasisCurves): one facing the camera (plane z = 0,
    |x| <= 2, |y - 1| <= 0.4) and one tilted 45 degrees about its axis (plane y + z = -1 through the
    straight cubic bezier at y = -1, half-width 0.4 along (0, 1, -1)/sqrt(2)); normals that do not fit the
    curves fall back to tubes with one warning."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        scene = warp_rt.load_stage(write(Path(d) / "ribbons.usda", RIBBONS + CAMERA))
    assert "BasisCurves normals (vertex, 3 values) do not fit the curves: drawn as round tubes" in scene.warnings.entries
    ribbons = {p.path: p for p in scene.prototypes}
    assert set(ribbons) == {"/Facing", "/Tilted"} and all(p.double_sided for p in ribbons.values())
    np.testing.assert_allclose(ribbons["/Tilted"].corner_normals.reshape(-1, 3),
                               np.tile([0, 2 ** -0.5, 2 ** -0.5], (ribbons["/Tilted"].num_triangles * 3, 1)), atol=1e-6)
    film = raycast(scene)
    o, d = rays(scene)
    got = film.aovs["distance_to_camera"]
    t_face = -o[..., 2] / d[..., 2]
    p = o + t_face[..., None] * d
    face_in = (np.abs(p[..., 0]) < 1.95) & (np.abs(p[..., 1] - 1) < 0.37)
    face_out = (np.abs(p[..., 0]) > 2.05) | (np.abs(p[..., 1] - 1) > 0.43)
    t_tilt = (-1 - o[..., 1] - o[..., 2]) / (d[..., 1] + d[..., 2])
    q = o + t_tilt[..., None] * d
    half = 0.4 / np.sqrt(2)  # extent of the tilted ribbon along y (and z)
    tilt_in = (np.abs(q[..., 0]) < 1.95) & (np.abs(q[..., 1] + 1) < half - 0.03)
    tilt_out = (np.abs(q[..., 0]) > 2.05) | (np.abs(q[..., 1] + 1) > half + 0.03)
    assert face_in.sum() > 50 and tilt_in.sum() > 20
    np.testing.assert_allclose(got[face_in], t_face[face_in], rtol=2e-5)
    np.testing.assert_allclose(got[tilt_in], t_tilt[tilt_in], rtol=2e-5)
    tube = (np.abs(p[..., 0]) < 1.2) & (np.abs(p[..., 1]) < 0.15)  # the tube along x at y = z = 0
    assert np.all(np.isinf(got[face_out & tilt_out & ~tube]))
    assert np.isfinite(got[tube]).any()  # the tube fallback is drawn


def test_curve_widths_follow_their_interpolation(tmp_path):
    """Tube radii at the polyline samples (the joint spheres): varying widths run linearly between segment
    ends, vertex widths go through the basis like the points, uniform ones are per curve; a count that
    fits no interpolation uses the first width, warned once."""
    from warp_rt.usd.points_curves import CUBIC_SAMPLES

    def curves(name, widths, interp, basis="bezier", counts="[4]", pts="(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)"):
        return (f'def BasisCurves "{name}"\n{{\n    uniform token type = "cubic"\n    uniform token basis = "{basis}"\n'
                f'    int[] curveVertexCounts = {counts}\n    point3f[] points = [{pts}]\n'
                f'    float[] widths = {widths} (\n        interpolation = "{interp}"\n    )\n}}\n')

    body = (curves("Varying", "[0.4, 0.8]", "varying")
            + curves("Vertex", "[0.2, 0.4, 0.8, 1.0]", "vertex", basis="bspline")
            + curves("Uniform", "[0.2, 0.6]", "uniform", counts="[4, 4]",
                     pts="(0, 2, 0), (1, 2, 0), (2, 2, 0), (3, 2, 0), (0, 3, 0), (1, 3, 0), (2, 3, 0), (3, 3, 0)")
            + curves("Bad", "[0.2, 0.4, 0.6]", "vertex"))
    scene = warp_rt.load_stage(write(tmp_path / "widths.usda", body))
    sh = scene.shapes
    radii = {}
    for path in ("/Varying", "/Vertex", "/Uniform", "/Bad"):
        on = (np.array(sh.path) == path) & (sh.kind == ShapeKind.SPHERE)
        radii[path] = sh.params[on, 0].astype(np.float64)
    np.testing.assert_allclose(radii["/Varying"], np.linspace(0.2, 0.4, CUBIC_SAMPLES + 1), rtol=1e-6)
    w = np.array([0.2, 0.4, 0.8, 1.0])
    np.testing.assert_allclose(radii["/Vertex"][[0, -1]], [(w[0] + 4 * w[1] + w[2]) / 12, (w[1] + 4 * w[2] + w[3]) / 12],
                               rtol=1e-6)
    np.testing.assert_allclose(np.sort(radii["/Uniform"]), [0.1] * (CUBIC_SAMPLES + 1) + [0.3] * (CUBIC_SAMPLES + 1),
                               rtol=1e-6)
    np.testing.assert_allclose(radii["/Bad"], 0.1, rtol=1e-6)
    assert scene.warnings.entries["BasisCurves widths (vertex, 3 values) do not fit the curves: first width used"] == ["/Bad"]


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


#: The shared assets issue 15's "Must hold" names (../shared/usd_assets/README.md).
SHARED_ASSETS = ["teapot/Teapot.usd", "mcusd/McUsd.usda", "subdiv_pyramids/Creases_SpinningPyramids.usda",
                 "primitives/all_primitives.usda", "texcoord/TextureCoordinateTest.usda",
                 "native_metallic/nativeMetallic.usda", "normals_usdz/NormalsTextureBiasAndScale.usdz",
                 "embree_primitives/primitives.usda"]
#: Words that would mean subdivision, primvar readers, shaping or composition were skipped.
SKIP_WORDS = ("subdivision", "subdivisionScheme", "control cage", "PrimvarReader", "primvar reader", "shaping",
              "ShapingAPI", "IES", "composition", "reference", "payload", "sublayer")
#: The one subdivision line allowed: the schema's own rule ("if the subdivision scheme is set and there
#: are also surface normals, the surface normals will be ignored"), which is what the renderer does.
SCHEMA_NORMALS_RULE = "authored normals ignored on a subdivision surface (limit normals used)"


@pytest.mark.parametrize("asset", SHARED_ASSETS)
def test_shared_assets_info_lists_no_skipped_subdivision_primvar_shaping_or_composition(asset, capsys):
    """`warp-rt info` on each shared asset: nothing about subdivision, primvar readers, shaping or
    composition in the skipped list, and every skipped reason listed once (missing assets: skipped,
    a failure when CI is set)."""
    from warp_rt.cli import main

    path = require_asset(ASSETS / asset)
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    head, skipped = text.split("\nskipped or approximated (", 1)
    count, body = skipped.split("):\n", 1)
    lines = [line.strip() for line in body.splitlines() if line.strip()]
    assert lines == ["nothing"] or len(lines) == int(count)
    reasons = [line.split(": ")[0] if ": " not in line[:1] else line for line in lines]
    assert len(reasons) == len(set(reasons)), lines  # each reason once
    for line in lines:
        if line.startswith(SCHEMA_NORMALS_RULE):
            continue
        hits = [w for w in SKIP_WORDS if w.lower() in line.lower()]
        assert not hits, f"{asset}: {line}"
    scene = warp_rt.load_stage(str(path))
    assert sorted(scene.warnings.entries) == sorted(set(scene.warnings.entries))
    assert len(scene.warnings.summary()) == len(scene.warnings.entries)  # nothing dropped from the summary
    if any(p.subdivision for p in scene.prototypes):
        assert "subdivision surfaces (" in head and "(limit surface)" in head
    if asset.startswith("teapot"):
        assert scene.default_light and DEFAULT_LIGHT_WARNING in scene.warnings.entries and not scene.lights
        assert scene.materials[scene.prototypes[0].triangle_materials[0]].texture_inputs  # the primvar reader
        assert ShapeKind.SPHERE not in scene.shapes.kind
        assert "on  lights: 1 light(s), first <default headlight>" in head  # the rig counts in the Features


def test_teapot_renders_smooth_and_lit_without_an_authored_light():
    """The teapot (no light, no camera, Catmull-Clark without an authored scheme): lit by the default rig
    (beauty well above black where the teapot is, the only light) and smooth: drawn as its limit surface
    with limit normals, whose normals AOV turns between neighbouring pixels by a median angle well
    below that of its control cage (measured: 6 vs 11 degrees at 64x48)."""
    path = str(require_asset(ASSETS / "teapot" / "Teapot.usd"))
    settings = warp_rt.RenderSettings(width=64, height=48, integrator="whitted", aovs=("normals", "instance_id"))
    smooth_scene = warp_rt.load_stage(path)
    (proto,) = smooth_scene.prototypes
    assert proto.subdivision.startswith("catmullClark level 2 (limit surface)") and proto.corner_normals is not None
    assert not smooth_scene.lights and smooth_scene.default_light
    smooth = warp_rt.render(smooth_scene, settings)
    cage = warp_rt.render(warp_rt.load_stage(path, subdiv_level=0), settings)  # same Features: same kernel
    on = smooth.aovs["instance_id"] > 0
    assert on.sum() > 300
    assert float(smooth.beauty[on][:, :3].mean()) > 0.1  # lit (measured 0.28)

    def median_turn(film) -> float:
        n = film.aovs["normals"]
        hit = film.aovs["instance_id"] > 0
        both = hit[:, 1:] & hit[:, :-1]
        cos = np.clip(np.einsum("hwi,hwi->hw", n[:, 1:], n[:, :-1]), -1, 1)
        return float(np.median(np.degrees(np.arccos(cos[both]))))

    assert median_turn(smooth) < 0.75 * median_turn(cage)


def test_time_sampled_mesh_and_curve_points_at_two_time_codes(tmp_path, capsys):
    """Mesh and BasisCurves points are read at --time: positions move linearly between the samples."""
    body = """
def Mesh "M"
{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points.timeSamples = { 0: [(0, 0, 0), (1, 0, 0), (0, 1, 0)], 10: [(0, 0, 2), (1, 0, 2), (0, 1, 2)] }
}
def BasisCurves "C"
{
    uniform token type = "linear"
    int[] curveVertexCounts = [2]
    point3f[] points.timeSamples = { 0: [(0, 3, 0), (1, 3, 0)], 10: [(0, 3, -4), (1, 3, -4)] }
    float[] widths = [0.2]
}
"""
    path = write(tmp_path / "tsm.usda", body)
    for time, z_mesh, z_curve in ((0.0, 0.0, 0.0), (5.0, 1.0, -2.0)):
        scene = warp_rt.load_stage(path, time=time)
        (proto,) = scene.prototypes
        world = proto.points @ scene.instances.object_to_world[0][:3, :3].T + scene.instances.object_to_world[0][:3, 3]
        np.testing.assert_allclose(world[:, 2], z_mesh, atol=1e-6)
        spheres = scene.shapes.kind == ShapeKind.SPHERE
        np.testing.assert_allclose(scene.shapes.object_to_world[spheres][:, 2, 3], z_curve, atol=1e-12)
    from warp_rt.cli import main

    assert main(["info", path, "--time", "5"]) == 0
    assert "time code: 5\n" in capsys.readouterr().out


def test_teapot_variant_selection():
    path = require_asset(ASSETS / "teapot" / "Teapot.usd")
    utah = warp_rt.load_stage(str(path))
    fancy = warp_rt.load_stage(str(path), variants=["/Teapot:modelVariant=Fancy"])
    assert [m.path for m in utah.materials[1:]] == ["/Teapot/Materials/Ceramic"]
    assert [m.path for m in fancy.materials[1:]] == ["/Teapot/Materials/PorcelainFlowers"]
    assert fancy.num_triangles != utah.num_triangles
    with pytest.raises(SettingsError, match="variants: Fancy, Utah"):
        warp_rt.load_stage(str(path), variants=["/Teapot:modelVariant=Tiny"])
