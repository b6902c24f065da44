"""Textures: decoding and colour spaces, wrap modes, mip-mapping, UV orientation, normal maps, fallbacks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from conftest import require_asset
import warp as wp
from PIL import Image
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade

from warp_rt.rendering.device import init_warp
from warp_rt.rendering.device_scene import build_device_scene
from warp_rt.rendering.raycast_api import mesh_scene
from warp_rt.rendering.materials.device.textures import sample_texture
from warp_rt.rendering.accel.device.query import STATIC_QUERY
from warp_rt.rendering.device.types import SceneData
from warp_rt.rendering.renderer import render
from warp_rt.core.scene import Camera, Projection, Texture, WrapMode
from warp_rt.core.settings import RenderSettings
from warp_rt.usd import load_stage
from warp_rt.usd.textures import decode_image, to_linear
from paths import ASSETS

scene_occluded = STATIC_QUERY.occluded

ASSETS = ASSETS
F = Sdf.ValueTypeNames


@pytest.fixture(scope="module", autouse=True)
def _warp():
    """Device scenes here are built on the CPU: launch and allocate there too (also on GPU machines)."""
    init_warp()
    with wp.ScopedDevice("cpu"):
        yield


def srgb_formula(c8: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 decoding written out independently of warp_rt."""
    c = c8 / 255.0
    out = np.empty_like(c)
    for i, x in np.ndenumerate(c):
        out[i] = x / 12.92 if x <= 0.04045 else ((x + 0.055) / 1.055) ** 2.4
    return out


# ---------------------------------------------------------------------------
# Decoding and colour spaces
# ---------------------------------------------------------------------------


def test_srgb_decode_exact_and_alpha_linear(tmp_path):
    values = np.arange(256, dtype=np.uint8)
    rgba = np.stack([values, values[::-1], values, values[::-1]], -1).reshape(1, 256, 4)
    Image.fromarray(rgba, "RGBA").save(tmp_path / "ramp.png")
    decoded = decode_image(str(tmp_path / "ramp.png"))
    assert decoded.bits == 8 and decoded.pixels.shape == (1, 256, 4)
    lin, space = to_linear(decoded, "sRGB")
    assert space == "sRGB"
    np.testing.assert_allclose(lin[0, :, 0], srgb_formula(values.astype(np.float64)), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(lin[0, :, 1], srgb_formula(values[::-1].astype(np.float64)), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(lin[0, :, 3], values[::-1] / 255.0, rtol=1e-6)  # alpha stays linear
    raw, space = to_linear(decoded, "raw")
    assert space == "raw"
    np.testing.assert_allclose(raw[0, :, 0], values / 255.0, rtol=1e-6)


def test_auto_colour_space_by_file_type(tmp_path):
    Image.fromarray(np.full((2, 2, 3), 128, np.uint8), "RGB").save(tmp_path / "rgb.png")
    Image.fromarray(np.full((2, 2), 128, np.uint8), "L").save(tmp_path / "grey.png")
    rgb, space_rgb = to_linear(decode_image(str(tmp_path / "rgb.png")), "auto")
    grey, space_grey = to_linear(decode_image(str(tmp_path / "grey.png")), "auto")
    assert space_rgb == "sRGB" and rgb[0, 0, 0] == pytest.approx(srgb_formula(np.array([128.0]))[0], rel=1e-6)
    assert space_grey == "raw" and grey[0, 0, 0] == pytest.approx(128 / 255, rel=1e-6)


def test_auto_colour_space_of_a_real_hdr():
    decoded = decode_image(str(require_asset(ASSETS / "native_metallic" / "StinsonBeach.hdr")))
    assert decoded.bits == 32 and decoded.pixels.shape == (512, 1024, 3)
    assert to_linear(decoded, "auto")[1] == "raw" and decoded.pixels.max() > 100.0  # real HDR values


# ---------------------------------------------------------------------------
# Device lookups: wrap modes, bilinear, mip levels
# ---------------------------------------------------------------------------


@wp.kernel(enable_backward=False)
def _lookup_kernel(scene: SceneData, tex: int, st: wp.array(dtype=wp.vec3), wrap_s: int, wrap_t: int,
                   out: wp.array(dtype=wp.vec4)):
    i = wp.tid()
    q = st[i]
    out[i] = sample_texture(scene, tex, q[0], q[1], q[2], wrap_s, wrap_t)


def texture_scene(*textures: np.ndarray):
    """A device scene holding ``textures`` ([H, W, C] linear) and one triangle."""
    scene = mesh_scene(np.eye(3), np.array([[0, 1, 2]]))
    scene = scene.replace(textures=tuple(Texture(f"<t{i}>", t.astype(np.float32)) for i, t in enumerate(textures)))
    return build_device_scene(scene)


def lookup(dev, tex: int, st_lod: np.ndarray, wrap_s: int, wrap_t: int) -> np.ndarray:
    out = wp.zeros(len(st_lod), dtype=wp.vec4)
    wp.launch(_lookup_kernel, dim=len(st_lod),
              inputs=[dev.data, tex, wp.array(st_lod.astype(np.float32), dtype=wp.vec3), wrap_s, wrap_t, out])
    return out.numpy()


def wrapped(i: int, n: int, mode: WrapMode) -> int | None:
    """The spec's wrap modes written out: repeat, flip-and-repeat, clamp, black (None)."""
    if mode == WrapMode.REPEAT:
        return i % n
    if mode == WrapMode.MIRROR:
        period, r = 2 * n, i % (2 * n)
        return r if r < n else period - 1 - r
    if mode == WrapMode.CLAMP:
        return min(max(i, 0), n - 1)
    return i if 0 <= i < n else None


@pytest.mark.parametrize("mode", list(WrapMode))
def test_every_wrap_mode_at_texel_centres(mode):
    w, h = 4, 3
    values = (np.arange(h * w, dtype=np.float32) + 1.0).reshape(h, w, 1)  # row 0 is the top
    dev = texture_scene(values)
    xs = np.arange(-9, 13)
    ys = np.arange(-4, 7)
    st = np.array([[(x + 0.5) / w, 1.0 - (y + 0.5) / h, 0.0] for y in ys for x in xs])
    got = lookup(dev, 0, st, int(mode), int(mode))
    k = 0
    for y in ys:
        for x in xs:
            wx, wy = wrapped(int(x), w, mode), wrapped(int(y), h, mode)
            want = 0.0 if wx is None or wy is None else values[wy, wx, 0]
            assert got[k, 0] == pytest.approx(want, abs=1e-5), (mode.name, x, y)
            # one channel expands to rgb = c0, a = 1 (UsdUVTexture); black outside is all zero
            assert got[k, 2] == pytest.approx(want, abs=1e-5)
            assert got[k, 3] == pytest.approx(0.0 if want == 0.0 else 1.0, abs=1e-5)
            k += 1


def test_mixed_wrap_and_bilinear_midpoints():
    values = np.array([[[0.0], [1.0]], [[2.0], [4.0]]], np.float32)  # 2 x 2, top row (0, 1)
    dev = texture_scene(values)
    got = lookup(dev, 0, np.array([[0.5, 0.5, 0.0], [0.5, 0.75, 0.0], [0.25, 0.5, 0.0]]), 2, 2)
    np.testing.assert_allclose(got[:, 0], [(0 + 1 + 2 + 4) / 4, 0.5, 1.0], atol=1e-6)
    # repeat in s and clamp in t: a point beyond the right edge blends column 1 with column 0
    got = lookup(dev, 0, np.array([[1.0, 0.75, 0.0], [1.0, 1.5, 0.0]]), int(WrapMode.REPEAT), int(WrapMode.CLAMP))
    np.testing.assert_allclose(got[:, 0], [0.5, 0.5], atol=1e-6)


def test_mip_levels_average_and_trilinear_blend():
    checker = ((np.indices((16, 16)).sum(0) % 2).astype(np.float32))[:, :, None]
    ramp = np.linspace(0, 1, 8 * 8, dtype=np.float32).reshape(8, 8, 1)
    dev = texture_scene(checker, ramp)
    t_row7 = 1.0 - 7.5 / 16  # the centre of texel row 7 (level 0) and of row 3 (level 1)
    st = np.array([[(x + 0.5) / 16, t_row7, lod] for x in range(16) for lod in (0.0, 1.0, 4.0)])
    got = lookup(dev, 0, st, 2, 2)[:, 0].reshape(16, 3)
    assert set(np.round(got[:, 0], 5)) == {0.0, 1.0}  # base level: the checker itself
    np.testing.assert_allclose(got[:, 1:], 0.5, atol=1e-5)  # coarser levels: its mean
    # trilinear: lod 0.5 is the mean of levels 0 and 1
    half = lookup(dev, 0, np.array([[(3 + 0.5) / 16, t_row7, 0.5]]), 2, 2)[0, 0]
    assert half == pytest.approx(0.5 * (checker[7, 3, 0] + 0.5), abs=1e-5)
    # the top level of any pyramid is the image mean
    top = lookup(dev, 1, np.array([[0.3, 0.6, 10.0]]), 2, 2)[0, 0]
    assert top == pytest.approx(float(ramp.mean()), abs=1e-5)


# ---------------------------------------------------------------------------
# Rendering: orientation on the texcoord asset, mip selection, fallbacks
# ---------------------------------------------------------------------------


def ortho_camera(center, half: float, look_axis: str = "-Z", distance: float = 10.0) -> Camera:
    """Orthographic camera centred on ``center`` showing a 2*half square, looking along -Z or -Y."""
    m = np.eye(4)
    if look_axis == "-Y":  # image right = +X, image up = -Z
        m[:3, :3] = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float).T
        m[:3, 3] = np.asarray(center, float) + [0, distance, 0]
    else:
        m[:3, 3] = np.asarray(center, float) + [0, 0, distance]
    aperture = 2.0 * half * 10.0  # tenths of a scene unit
    return Camera("/TestCam", m, Projection.ORTHOGRAPHIC, horizontal_aperture=aperture, vertical_aperture=aperture,
                  clipping_range=(0.1, 1000.0))


def box_filtered(img: np.ndarray, s: np.ndarray, t: np.ndarray, radius_texels: float) -> np.ndarray:
    """Mean of an image ([H, W, C], row 0 on top) over a square of +-radius texels around each st."""
    h, w = img.shape[:2]
    out = np.zeros(s.shape + (img.shape[2],))
    r = max(int(round(radius_texels)), 0)
    for idx in np.ndindex(s.shape):
        x = int(np.clip(s[idx] * w, 0, w - 1))
        y = int(np.clip((1.0 - t[idx]) * h, 0, h - 1))
        out[idx] = img[max(y - r, 0):y + r + 1, max(x - r, 0):x + r + 1].reshape(-1, img.shape[2]).mean(0)
    return out


TEXCOORD = ASSETS / "texcoord" / "TextureCoordinateTest.usda"
#: (material name, quad x range, quad y range, st at the quad's (x0, y0) corner, UsdUVTexture scale rgb)
QUADS = {
    "TopLeft": ((-1.2, -0.2), (0.2, 1.2), (0.0, 0.6), (0.8, 0.8, 0.0)),
    "TopRight": ((0.2, 1.2), (0.2, 1.2), (0.6, 0.6), (0.8, 0.08, 0.0)),
    "BottomLeft": ((-1.2, -0.2), (-1.2, -0.2), (0.0, 0.0), (0.0, 0.16, 0.8)),
    "BottomRight": ((0.2, 1.2), (-1.2, -0.2), (0.6, 0.0), (0.0, 0.8, 0.0)),
}


def test_texcoord_quadrants_land_where_the_labelled_png_says():
    require_asset(TEXCOORD)
    scene = load_stage(str(TEXCOORD))
    assert len(scene.textures) == 1 and scene.textures[0].color_space == "sRGB"
    n, half = 130, 1.3
    scene = scene.replace(cameras=(ortho_camera((0, 0, 0), half),))
    film = render(scene, RenderSettings(width=n, height=n, aovs=("albedo",)))
    albedo = film.aovs["albedo"]
    png = np.asarray(Image.open(TEXCOORD.parent / "TextureCoordinateTemplate.png").convert("RGB"), np.float64)
    linear = srgb_formula(png)
    pix = 2 * half / n
    xs = -half + (np.arange(n) + 0.5) * pix
    ys = half - (np.arange(n) + 0.5) * pix
    texels_per_pixel = pix * 0.4 * 512  # each quad (1 unit) shows 0.4 of the 512-texel image
    for name, ((x0, x1), (y0, y1), (s0, t0), scale) in QUADS.items():
        cols = np.nonzero((xs > x0 + 0.05) & (xs < x1 - 0.05))[0]
        rows = np.nonzero((ys > y0 + 0.05) & (ys < y1 - 0.05))[0]
        xx, yy = np.meshgrid(xs[cols], ys[rows])
        s = s0 + (xx - x0) * 0.4
        t = t0 + (yy - y0) * 0.4
        got = albedo[np.ix_(rows, cols)]
        want = box_filtered(linear, s, t, texels_per_pixel / 2) * scale
        flipped = box_filtered(linear, s, 1.0 - t, texels_per_pixel / 2) * scale  # image rows read upside down
        err = np.abs(got - want).mean()
        assert err < 0.02, (name, err)
        # the image is nearly symmetric; where it is not (the labels), the render follows it
        differs = np.abs(want - flipped).sum(-1) > 0.3
        assert differs.sum() > 20, name
        err_at = np.abs(got - want)[differs].mean()
        err_flipped_at = np.abs(got - flipped)[differs].mean()
        assert err_flipped_at > 4 * err_at, (name, err_at, err_flipped_at)
        # the quad's outer corner holds the checker border (dark texels), its inner area is white
        dark = got.sum(-1) < 0.5 * sum(scale)
        assert dark.mean() > 0.02, name
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        assert np.sign(xx[dark].mean() - cx) == np.sign(cx) and np.sign(yy[dark].mean() - cy) == np.sign(cy), name


def quad_stage(tmp_path: Path, png: np.ndarray, *, wrap="repeat", st=None, interpolation="vertex",
               indices=None, rotation=None, file="tex.png", varname="uv", color_space="raw") -> Path:
    """A unit quad in z = 0 ([0, 1]^2) with a diffuseColor texture read through a chosen primvar."""
    Image.fromarray(png).save(tmp_path / "tex.png")
    stage = Usd.Stage.CreateNew(str(tmp_path / "quad.usda"))
    mesh = UsdGeom.Mesh.Define(stage, "/Quad")
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    mesh.CreateSubdivisionSchemeAttr("none")
    pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(varname, F.TexCoord2fArray, interpolation)
    pv.Set(st if st is not None else [(0, 0), (1, 0), (1, 1), (0, 1)])
    if indices is not None:
        pv.SetIndices(indices)
    material = UsdShade.Material.Define(stage, "/Looks/M")
    surf = UsdShade.Shader.Define(stage, "/Looks/M/Surf")
    surf.CreateIdAttr("UsdPreviewSurface")
    material.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
    tex = UsdShade.Shader.Define(stage, "/Looks/M/Tex")
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", F.Asset).Set(Sdf.AssetPath(file))
    tex.CreateInput("wrapS", F.Token).Set(wrap)
    tex.CreateInput("wrapT", F.Token).Set(wrap)
    tex.CreateInput("sourceColorSpace", F.Token).Set(color_space)
    tex.CreateInput("fallback", F.Float4).Set(Gf.Vec4f(0.1, 0.2, 0.3, 1.0))
    reader = UsdShade.Shader.Define(stage, "/Looks/M/Reader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", F.String).Set(varname)
    st_source = reader.CreateOutput("result", F.Float2)
    if rotation is not None:
        xf = UsdShade.Shader.Define(stage, "/Looks/M/Xf")
        xf.CreateIdAttr("UsdTransform2d")
        xf.CreateInput("in", F.Float2).ConnectToSource(st_source)
        xf.CreateInput("rotation", F.Float).Set(rotation)
        xf.CreateInput("scale", F.Float2).Set(Gf.Vec2f(2.0, 1.0))
        xf.CreateInput("translation", F.Float2).Set(Gf.Vec2f(0.25, 0.5))
        st_source = xf.CreateOutput("result", F.Float2)
    tex.CreateInput("st", F.Float2).ConnectToSource(st_source)
    surf.CreateInput("diffuseColor", F.Color3f).ConnectToSource(tex.CreateOutput("rgb", F.Float3))
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)
    stage.GetRootLayer().Save()
    return tmp_path / "quad.usda"


def quad_albedo(path: Path, n: int = 16) -> np.ndarray:
    scene = load_stage(str(path)).replace(cameras=(ortho_camera((0.5, 0.5, 0), 0.5),))
    return render(scene, RenderSettings(width=n, height=n, aovs=("albedo",))).aovs["albedo"]


def four_colour_png() -> np.ndarray:
    """2 x 2 image: top-left red, top-right green, bottom-left blue, bottom-right white."""
    return np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 255]]], np.uint8)


@pytest.mark.parametrize("interpolation", ["vertex", "faceVarying", "indexed"])
def test_primvar_interpolations_place_the_image_upright(tmp_path, interpolation):
    kwargs = {}
    if interpolation == "indexed":  # faceVarying, indexed: four values, indices per face-vertex
        kwargs = dict(st=[(1, 1), (0, 0), (1, 0), (0, 1)], indices=[1, 2, 0, 3], interpolation="faceVarying")
    else:
        kwargs = dict(interpolation=interpolation)
    albedo = quad_albedo(quad_stage(tmp_path, four_colour_png(), wrap="clamp", **kwargs))
    # st (0, 0) is the lower-left of the image: the rendered quad shows the image as viewed
    np.testing.assert_allclose(albedo[1, 1], [1, 0, 0], atol=1e-5)  # top-left pixel: red
    np.testing.assert_allclose(albedo[1, -2], [0, 1, 0], atol=1e-5)
    np.testing.assert_allclose(albedo[-2, 1], [0, 0, 1], atol=1e-5)
    np.testing.assert_allclose(albedo[-2, -2], [1, 1, 1], atol=1e-5)


def test_uniform_primvar_and_any_primvar_name(tmp_path):
    albedo = quad_albedo(quad_stage(tmp_path, four_colour_png(), wrap="clamp", st=[(0.9, 0.9)],
                                    interpolation="uniform", varname="myCoords"))
    np.testing.assert_allclose(albedo.reshape(-1, 3), np.tile([0, 1, 0], (albedo.size // 3, 1)), atol=1e-5)


def test_transform2d_rotation_scale_translation(tmp_path):
    rng = np.random.default_rng(7)
    png = rng.integers(0, 256, size=(8, 8, 3), dtype=np.uint8)
    n = 16
    albedo = quad_albedo(quad_stage(tmp_path, png, wrap="repeat", rotation=30.0), n)
    # expected: st' = R(30 deg) (st * (2, 1)) + (0.25, 0.5), nearest texel of the repeat-wrapped image
    c, s_ = math.cos(math.radians(30)), math.sin(math.radians(30))
    good = considered = 0
    for iy in range(n):
        for ix in range(n):
            s, t = (ix + 0.5) / n, 1.0 - (iy + 0.5) / n
            a, b = 2.0 * s, t
            sp, tp = c * a - s_ * b + 0.25, s_ * a + c * b + 0.5
            fx, fy = (sp % 1.0) * 8, ((1.0 - tp) % 1.0) * 8
            if min(abs(fx - round(fx)), abs(fy - round(fy))) < 0.2:
                continue  # near a texel edge: bilinear blend, skip
            want = png[int(fy) % 8, int(fx) % 8] / 255.0
            considered += 1
            # filtered lookups blend neighbours a little; the nearest texel must dominate
            if np.abs(albedo[iy, ix] - want).max() < 0.2:
                good += 1
    assert considered > n * n // 3 and good >= 0.9 * considered, (good, considered)


def test_missing_texture_uses_fallback_with_one_warning(tmp_path):
    path = quad_stage(tmp_path, four_colour_png(), file="does_not_exist.png")
    scene = load_stage(str(path))
    lines = [k for k in scene.warnings.entries if k.startswith("texture file cannot be read")]
    assert len(lines) == 1 and "does_not_exist.png" in lines[0]
    assert scene.warnings.entries[lines[0]] == ["/Looks/M/Tex"]
    albedo = quad_albedo(path, 8)
    np.testing.assert_allclose(albedo.reshape(-1, 3), np.tile([0.1, 0.2, 0.3], (64, 1)), atol=1e-6)


def test_ray_cone_mip_selection_removes_aliasing(tmp_path):
    """A 1-texel checker seen at 4 texels per pixel: the footprint picks level 2, a uniform 0.5."""
    checker = ((np.indices((64, 64)).sum(0) % 2) * 255).astype(np.uint8)
    path = quad_stage(tmp_path, np.repeat(checker[:, :, None], 3, axis=2))
    albedo = quad_albedo(path, 16)
    np.testing.assert_allclose(albedo, 0.5, atol=0.02)
    # the same quad seen at one pixel per texel shows the checker itself
    fine = quad_albedo(path, 64)
    assert fine.min() < 0.05 and fine.max() > 0.95


# ---------------------------------------------------------------------------
# Normal maps (normals_usdz): flipped X and Y encodings shade alike
# ---------------------------------------------------------------------------

NORMALS = ASSETS / "normals_usdz" / "NormalsTextureBiasAndScale.usdz"
CUBES = {  # mesh -> (world min corner: Geom scale 10 of the mesh translate, texture)
    "RNormals": (np.array([11.0, 0.0, -11.0]), "r_normal_map.png"),
    "RNormalsReversedX0BiasZ": (np.array([0.0, 0.0, 0.0]), "r_normal_map_reversed_x_0_bias_z.png"),
    "RNormalsReversedY": (np.array([-11.0, 0.0, 11.0]), "r_normal_map_reversed_y.png"),
}


@pytest.fixture(scope="module")
def normals_renders():
    require_asset(NORMALS)
    scene = load_stage(str(NORMALS))
    assert len(scene.textures) == 3 and all(t.path.endswith(".png]") for t in scene.textures)
    out = {}
    n = 80
    for name, (corner, _) in CUBES.items():
        cam = ortho_camera(corner + [5.0, 10.0, 5.0], 5.0, look_axis="-Y")
        film = render(scene.replace(cameras=(cam,)), RenderSettings(width=n, height=n, aovs=("normals",)))
        out[name] = film.aovs["normals"]
    return scene, out, n


def expected_top_normals(n: int) -> np.ndarray:
    """Top face (+Y) of a cube: s along +X, t along -Z; decode r_normal_map.png (scale 2, bias -1)."""
    with _usdz_member("r_normal_map.png") as im:
        img = np.asarray(im.convert("RGB"), np.float64) / 255.0
    px = (np.arange(n) + 0.5) / n
    s, t = np.meshgrid(px, 1.0 - px)  # image row 0 (top of the render) is -Z, i.e. t = 1
    tangent = box_filtered(img * 2.0 - 1.0, s, t, 0.5 * 256 / n)
    world = tangent[..., 0:1] * [1, 0, 0] + tangent[..., 1:2] * [0, 0, -1] + tangent[..., 2:3] * [0, 1, 0]
    return world / np.linalg.norm(world, axis=-1, keepdims=True)


def _usdz_member(name: str):
    import io
    import zipfile

    with zipfile.ZipFile(NORMALS) as z:
        return Image.open(io.BytesIO(z.read(name)))


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.sum(a * b, -1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def test_normal_maps_shade_as_the_asset_intends(normals_renders):
    _, renders, n = normals_renders
    want = expected_top_normals(n)
    bumpy = angle_deg(want, np.array([0.0, 1.0, 0.0])) > 10.0
    assert bumpy.mean() > 0.05  # the map really tilts normals
    for name, got in renders.items():
        err = angle_deg(got, want)
        assert np.median(err[bumpy]) < 4.0, (name, np.median(err[bumpy]))
        assert np.median(err[~bumpy]) < 1.0, name
        # ignoring the map, or reading it with the X or Y axis flipped, is far off
        flat = angle_deg(np.broadcast_to([0.0, 1.0, 0.0], want.shape), want)
        assert np.median(flat[bumpy]) > 3 * np.median(err[bumpy]), name
        flipped_x = want * [-1, 1, 1]
        assert np.median(angle_deg(got, flipped_x)[bumpy]) > 3 * np.median(err[bumpy]), name


def test_flipped_encodings_agree_with_each_other(normals_renders):
    _, renders, _ = normals_renders
    base = renders["RNormals"]
    for name in ("RNormalsReversedX0BiasZ", "RNormalsReversedY"):
        err = angle_deg(renders[name], base)
        assert np.percentile(err, 90) < 3.0, (name, np.percentile(err, 90))


def test_textured_material_records(normals_renders):
    scene, _, _ = normals_renders
    by_path = {m.path.rsplit("/", 1)[-1]: m for m in scene.materials}
    b = by_path["RNormalsReversedX0BiasZ"].texture_inputs[0]
    assert (b.input, b.channels, b.scale, b.bias, b.primvar) == ("normal", (0, 1, 2), (-2, 2, 1, 2), (1, -1, 0, -1), "st")
    assert b.wrap_s == WrapMode.REPEAT and scene.textures[b.texture].color_space == "raw"
    assert not any(k.startswith("normal map not supported") for k in scene.warnings.entries)


def test_info_lists_textures_memory_and_failures(tmp_path):
    from warp_rt.rendering.materials.texture_atlas import atlas_bytes, pack_atlas
    from warp_rt.cli.info import describe_scene

    scene = load_stage(str(quad_stage(tmp_path, four_colour_png(), file="missing.png")))
    text = describe_scene(scene)
    assert "textures (0, device texture array 0.00 MiB with mip levels):" in text
    assert "texture failures (1):\n  /Looks/M/Tex: missing.png (not found)" in text
    good = load_stage(str(quad_stage(tmp_path, np.zeros((4, 6, 3), np.uint8), color_space="sRGB")))
    lines = describe_scene(good).splitlines()
    row = next(line for line in lines if line.strip().startswith(str(tmp_path)))
    assert "6x4 3 ch 8-bit  sRGB  (diffuseColor)" in row
    # the reported memory is the packed atlas's: 6x4 + 3x2 + 2x1 + 1x1 texels, 3 floats each
    assert atlas_bytes(good.textures) == pack_atlas(good.textures).pixels.nbytes == 4 * 3 * (24 + 6 + 2 + 1)


def test_opacity_texture_cutouts_let_rays_through(tmp_path):
    """Alpha 0 on the left half, 1 on the right, opacityThreshold 0.5: the back quad shows through the left."""
    rgba = np.zeros((4, 8, 4), np.uint8)
    rgba[:, :, :3] = 200
    rgba[:, 4:, 3] = 255
    path = quad_stage(tmp_path, rgba, wrap="clamp")
    stage = Usd.Stage.Open(str(path))
    surf = UsdShade.Shader(stage.GetPrimAtPath("/Looks/M/Surf"))
    tex = UsdShade.Shader(stage.GetPrimAtPath("/Looks/M/Tex"))
    surf.CreateInput("opacity", F.Float).ConnectToSource(tex.CreateOutput("a", F.Float))
    surf.CreateInput("opacityThreshold", F.Float).Set(0.5)
    back = UsdGeom.Mesh.Define(stage, "/Back")
    back.CreatePointsAttr([(-1, -1, -1), (2, -1, -1), (2, 2, -1), (-1, 2, -1)])
    back.CreateFaceVertexCountsAttr([4])
    back.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    back.CreateSubdivisionSchemeAttr("none")
    stage.GetRootLayer().Save()
    scene = load_stage(str(path))
    from warp_rt.rendering.features import compute_features

    assert compute_features(scene, RenderSettings()).alpha_cutouts
    scene = scene.replace(cameras=(ortho_camera((0.5, 0.5, 0), 0.5),))
    film = render(scene, RenderSettings(width=16, height=16, aovs=("instance_id", "distance_to_camera")))
    ids = film.aovs["instance_id"]
    front_id = next(i for i, (p, _) in scene.instance_paths.items() if p == "/Quad")
    assert np.all(ids[:, 9:] == front_id)  # opaque half: the textured quad
    assert np.all((ids[:, :7] != front_id) & (ids[:, :7] > 0))  # cut half: the quad behind
    np.testing.assert_allclose(film.aovs["distance_to_camera"][:, :7], 11.0, rtol=1e-5)
    # shadow rays pass the cut half too
    dev = build_device_scene(scene)
    assert int(dev.data.geom.flat_mesh) == 0  # two static meshes, but a cut-out: no flattened BVH
    origins = np.array([[0.2, 0.5, 1.0], [0.8, 0.5, 1.0]], np.float32)
    out = wp.zeros(2, dtype=int)
    wp.launch(_shadow_kernel, dim=2, inputs=[dev.data, wp.array(origins, dtype=wp.vec3), out])
    assert list(out.numpy()) == [0, 1]


@wp.kernel(enable_backward=False)
def _shadow_kernel(scene: SceneData, o: wp.array(dtype=wp.vec3), out: wp.array(dtype=int)):
    i = wp.tid()
    # toward -Z, stopping before the back quad (z = -1): only the textured quad can block
    out[i] = wp.where(scene_occluded(scene, o[i], wp.vec3(0.0, 0.0, -1.0), 1.5, 0.0, -1), 1, 0)


def test_texture_colour_beyond_unit_range_is_clamped(tmp_path):
    """texel * scale + bias of a diffuseColor texture outside [0, 1] is clamped per channel, as every textured
    input is clamped to its range (a negative albedo would make negative radiance)."""
    path = quad_stage(tmp_path, np.full((2, 2, 3), 255, np.uint8))
    stage = Usd.Stage.Open(str(path))
    tex = UsdShade.Shader(stage.GetPrimAtPath("/Looks/M/Tex"))
    tex.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(2.0, -1.0, 0.5, 1.0))
    tex.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(0.5, 0.0, 0.1, 0.0))
    stage.GetRootLayer().Save()
    albedo = quad_albedo(path, n=8)
    np.testing.assert_allclose(albedo[2:6, 2:6], np.broadcast_to([1.0, 0.0, 0.6], (4, 4, 3)), atol=1e-5)
