"""MDL (OmniPBR, OmniGlass, OmniSurface), MaterialX and RenderMan surfaces mapped by parameters.

Known answers: the documented defaults (checked against the installed MaterialX
library), OmniPBR's albedo and texture-transform formulas written here from their
MDL definitions, white furnaces of every model over a parameter grid, equivalent
materials rendering the same image, and .mtlx files referenced from USD.
"""

from __future__ import annotations

import math
import types
from pathlib import Path

import numpy as np
import pytest
import warp as wp
from PIL import Image
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade
from scene_builders import SPHERE, make_scene

import warp_rt
from warp_rt.rendering.materials.upload import material_rows
from warp_rt.cli.info import describe_scene
from warp_rt.core.scene import Camera, Material, Projection, WarningLog, WrapMode
from warp_rt.usd import load_stage
from warp_rt.usd import shading as mm
from warp_rt.usd.materials import MaterialLibrary
from warp_rt.usd.textures import TextureLibrary
from paths import DATA

F = Sdf.ValueTypeNames
DATA = DATA / "mtlx"
DEV = "cpu"


@pytest.fixture(scope="module", autouse=True)
def _warp(warp_cpu):
    return warp_cpu


# ---------------------------------------------------------------------------
# Authoring helpers
# ---------------------------------------------------------------------------


def _typed(value):
    if isinstance(value, bool):
        return F.Bool, value
    if isinstance(value, int):
        return F.Int, value
    if isinstance(value, float):
        return F.Float, value
    if isinstance(value, str):
        return F.Token, value
    if isinstance(value, Sdf.AssetPath):
        return F.Asset, value
    if len(value) == 2:
        return F.Float2, Gf.Vec2f(*value)
    return F.Color3f, Gf.Vec3f(*value)


def mdl_material(stage, path: str, sub: str, module: str | None = None, **inputs) -> UsdShade.Material:
    """An Omniverse-style material: outputs:mdl:surface -> a source-asset shader with ``inputs``."""
    material = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/Shader")
    shader.SetSourceAsset(Sdf.AssetPath(module or f"{sub}.mdl"), "mdl")
    shader.SetSourceAssetSubIdentifier(sub, "mdl")
    for name, value in inputs.items():
        vtype, v = _typed(value)
        shader.CreateInput(name, vtype).Set(v)
    material.CreateSurfaceOutput("mdl").ConnectToSource(shader.CreateOutput("out", F.Token))
    return material


def id_material(stage, path: str, shader_id: str, context: str = "mtlx", **inputs) -> UsdShade.Material:
    material = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/Surface")
    shader.CreateIdAttr(shader_id)
    for name, value in inputs.items():
        vtype, v = _typed(value)
        shader.CreateInput(name, vtype).Set(v)
    material.CreateSurfaceOutput(context).ConnectToSource(shader.CreateOutput("surface", F.Token))
    return material


def convert(material: UsdShade.Material, textures: bool = True) -> tuple[Material, WarningLog]:
    warnings = WarningLog()
    lib = MaterialLibrary(material.GetPrim().GetStage(), warnings,
                          textures=TextureLibrary(warnings) if textures else None)
    return lib.convert(material), warnings


def preview(**kw) -> Material:
    return Material(path="/preview", **kw)


# ---------------------------------------------------------------------------
# Tables
# ---------------------------------------------------------------------------


def test_materialx_defaults_match_the_installed_library():
    """The default tables equal the nodedefs of the MaterialX standard library (pip materialx)."""
    mx = pytest.importorskip("MaterialX")
    lib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
    checked = 0
    for nodedef, table in (("ND_standard_surface_surfaceshader", mm.STANDARD_SURFACE_DEFAULTS),
                           ("ND_open_pbr_surface_surfaceshader", mm.OPEN_PBR_DEFAULTS),
                           ("ND_gltf_pbr_surfaceshader", mm.GLTF_PBR_DEFAULTS),
                           ("ND_UsdPreviewSurface_surfaceshader", mm.MTLX_PREVIEW_DEFAULTS)):
        nd = lib.getNodeDef(nodedef)
        assert nd is not None, nodedef
        for name, ours in table.items():
            inp = nd.getActiveInput(name)
            assert inp is not None, (nodedef, name)
            theirs = inp.getValue()
            if theirs is None:  # no default in the library (gltf attenuation_distance: "infinite")
                continue
            theirs = theirs.asTuple() if hasattr(theirs, "asTuple") else (theirs,)
            ours = ours if isinstance(ours, tuple) else (ours,)
            np.testing.assert_allclose(np.array(ours, float), np.array(theirs, float), atol=1e-6,
                                       err_msg=f"{nodedef} {name}")
            checked += 1
    assert checked >= 89
    # the OpenPBR and OmniSurface name maps land on standard_surface names that exist
    assert set(mm.OPEN_PBR_NAMES) - {"geometry_normal"} <= set(mm.OPEN_PBR_DEFAULTS)
    assert set(mm.OPEN_PBR_NAMES.values()) - {"normal"} <= set(mm.STANDARD_SURFACE_DEFAULTS)
    assert set(mm.OMNISURFACE_NAMES.values()) <= set(mm.STANDARD_SURFACE_DEFAULTS)


def test_not_rendered_fields_default_to_the_preview_look():
    assert set(mm.NOT_RENDERED) <= {f for f in Material.__dataclass_fields__}
    m = Material()
    assert (m.sheen, m.thin_walled, m.transmission_color, m.transmission_depth, m.coat_color, m.coat_ior,
            m.diffuse_roughness) == (0.0, False, (1.0, 1.0, 1.0), 0.0, (1.0, 1.0, 1.0), 1.5, 0.0)


# ---------------------------------------------------------------------------
# OmniPBR
# ---------------------------------------------------------------------------


def test_omnipbr_defaults_are_the_documented_ones():
    stage = Usd.Stage.CreateInMemory()
    m, warnings = convert(mdl_material(stage, "/Looks/P", "OmniPBR"))
    assert m.model == "OmniPBR" and not warnings and m.unmapped == ()
    assert m.diffuse_color == pytest.approx((0.2, 0.2, 0.2))  # diffuse_color_constant
    assert m.roughness == pytest.approx(0.5)  # reflection_roughness_constant
    assert m.specular_color == pytest.approx((0.04,) * 3)  # 0.08 * specular_level 0.5
    assert m.emissive_color == (0.0, 0.0, 0.0)  # enable_emission is off
    assert m.opacity == 1.0 and m.texture_inputs == ()


@pytest.mark.parametrize("desat, add, bright, tint", [(0.0, 0.0, 1.0, (1.0, 0.5, 0.25)), (0.5, 0.1, 0.8, (1, 1, 1)),
                                                      (1.0, 0.0, 2.0, (0.5, 1.0, 1.0))])
def test_omnipbr_albedo_adjustment(desat, add, bright, tint):
    """albedo = clamp(brightness (lerp(c, lum(c), desaturation) + add)) * tint, MDL luminance weights."""
    c = np.array([0.6, 0.3, 0.1])
    stage = Usd.Stage.CreateInMemory()
    mat = mdl_material(stage, "/Looks/P", "OmniPBR", diffuse_color_constant=tuple(c), albedo_desaturation=desat,
                       albedo_add=add, albedo_brightness=bright, diffuse_tint=tint)
    m, _ = convert(mat)
    lum = 0.212671 * c[0] + 0.715160 * c[1] + 0.072169 * c[2]
    expected = np.clip(bright * ((1 - desat) * c + desat * lum + add), 0, 1) * np.array(tint)
    np.testing.assert_allclose(m.diffuse_color, expected, atol=1e-6)


def quad_stage(tmp_path: Path, shader_inputs: dict, png: np.ndarray | None = None, sub="OmniPBR") -> Path:
    """A unit quad ([0, 1]^2 in z = 0, st = xy) bound to an MDL material; ``png`` saved as tex.png."""
    if png is not None:
        Image.fromarray(png).save(tmp_path / "tex.png")
    stage = Usd.Stage.CreateNew(str(tmp_path / "quad.usda"))
    mesh = UsdGeom.Mesh.Define(stage, "/Quad")
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    mesh.CreateSubdivisionSchemeAttr("none")
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", F.TexCoord2fArray, "vertex").Set([(0, 0), (1, 0), (1, 1), (0, 1)])
    material = mdl_material(stage, "/Looks/M", sub, **shader_inputs)
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)
    stage.GetRootLayer().Save()
    return tmp_path / "quad.usda"


def ortho(center, half: float) -> Camera:
    m = np.eye(4)
    m[:3, 3] = np.asarray(center, float) + [0, 0, 10.0]
    return Camera("/TestCam", m, Projection.ORTHOGRAPHIC, horizontal_aperture=20 * half,
                  vertical_aperture=20 * half, clipping_range=(0.1, 1000.0))


def quad_albedo(path: Path, n: int = 32) -> np.ndarray:
    scene = load_stage(str(path)).replace(cameras=(ortho((0.5, 0.5, 0), 0.5),))
    return warp_rt.render(scene, warp_rt.RenderSettings(width=n, height=n, aovs=("albedo",))).aovs["albedo"]


def test_albedo_aov_of_an_omnipbr_quad_is_its_colour(tmp_path):
    """diffuse_color_constant, then with diffuse_tint and albedo_brightness: the albedo AOV everywhere on the quad."""
    c = (0.7, 0.4, 0.2)
    img = quad_albedo(quad_stage(tmp_path, {"diffuse_color_constant": c}), n=8)
    np.testing.assert_allclose(img.reshape(-1, 3), np.broadcast_to(c, (64, 3)), atol=1e-6)
    img = quad_albedo(quad_stage(tmp_path, {"diffuse_color_constant": c, "diffuse_tint": (0.5, 1.0, 1.0),
                                            "albedo_brightness": 1.25}), n=8)
    np.testing.assert_allclose(img.reshape(-1, 3), np.broadcast_to((0.4375, 0.5, 0.25), (64, 3)), atol=1e-6)


def four_quadrants(n: int = 16) -> np.ndarray:
    """n x n image: top-left red, top-right green, bottom-left blue, bottom-right white (8-bit)."""
    img = np.zeros((n, n, 3), np.uint8)
    h = n // 2
    img[:h, :h] = (255, 0, 0)
    img[:h, h:] = (0, 255, 0)
    img[h:, :h] = (0, 0, 255)
    img[h:, h:] = (255, 255, 255)
    return img


def mdl_transform(st: np.ndarray, translate, rotate_deg: float, scale) -> np.ndarray:
    """OmniPBR's uv transform, transcribed from MDL SDK base.mdl (float4x4 constructors fill COLUMNS).

    rotation_translation_scale(rotation (0, 0, theta), translation (tx, ty, 0), scaling (sx, sy, 1)):
      scale  = float4x4(sx,0,0,0, 0,sy,0,0, 0,0,1,0, tx-0.5,ty-0.5,-0.5,1)
      rotate = float4x4(cy cz, -cx sz + sx sy cz, sx sz + cx sy cz, 0,
                        cy sz,  cx cz + sx sy sz, -sx cz + cx sy sz, 0,
                        -sy, sx cy, cx cy, 0,   0.5, 0.5, 0.5, 1)
      return rotate * scale
    transform_coordinate: position = col0 * u + col1 * v + col2 * w + col3.
    """
    th = math.radians(rotate_deg)
    sx, sy, sz = 0.0, 0.0, math.sin(th)
    cx, cy, cz = 1.0, 1.0, math.cos(th)
    rot_cols = [(cy * cz, -cx * sz + sx * sy * cz, sx * sz + cx * sy * cz, 0.0),
                (cy * sz, cx * cz + sx * sy * sz, -sx * cz + cx * sy * sz, 0.0),
                (-sy, sx * cy, cx * cy, 0.0), (0.5, 0.5, 0.5, 1.0)]
    scale_cols = [(scale[0], 0, 0, 0), (0, scale[1], 0, 0), (0, 0, 1, 0),
                  (translate[0] - 0.5, translate[1] - 0.5, -0.5, 1)]
    m = np.array(rot_cols, float).T @ np.array(scale_cols, float).T  # columns -> matrices; rotate * scale
    p = np.concatenate([st, np.zeros((len(st), 1)), np.ones((len(st), 1))], axis=1)
    return (m @ p.T).T[:, :2]


@pytest.mark.parametrize("translate, rotate, scale", [((0.0, 0.0), 0.0, (2.0, 2.0)), ((0.25, 0.0), 0.0, (1.0, 1.0)),
                                                      ((0.0, 0.0), 90.0, (1.0, 1.0)), ((0.1, 0.3), 30.0, (2.0, 0.5))])
def test_texture_transform_lands_where_omniverse_puts_it(tmp_path, translate, rotate, scale):
    """Albedo AOV of a textured OmniPBR quad: each pixel shows the texel at base.mdl's transformed uv (repeat)."""
    path = quad_stage(tmp_path, {"diffuse_texture": Sdf.AssetPath("tex.png"), "texture_translate": translate,
                                 "texture_rotate": rotate, "texture_scale": scale}, four_quadrants())
    n = 32
    got = quad_albedo(path, n)
    xs = (np.arange(n) + 0.5) / n
    s, t = np.meshgrid(xs, xs[::-1])  # row 0 on top: t = 1 at the top
    uv = mdl_transform(np.stack([s.ravel(), t.ravel()], 1), translate, rotate, scale) % 1.0
    # quadrant of the texture (t up: the image's top half is t > 0.5)
    colours = np.array([[0, 0, 1], [1, 1, 1], [1, 0, 0], [0, 1, 0]], float)  # (left,bottom) (right,bottom) ...
    quad = (uv[:, 0] >= 0.5).astype(int) + 2 * (uv[:, 1] >= 0.5).astype(int)
    expected = colours[quad]
    # away from the quadrant edges (bilinear filtering and pixel footprints blend there)
    margin = (1.0 + max(scale)) / n  # half a texel of bilinear blend + a pixel footprint, in uv
    d = np.minimum(np.abs(uv - 0.5), np.minimum(uv, 1 - uv)).min(axis=1)
    keep = d > margin
    assert keep.sum() > 0.2 * n * n
    np.testing.assert_allclose(got.reshape(-1, 3)[keep], expected[keep], atol=0.02)


def test_omnipbr_textures_orm_normal_emission_opacity(tmp_path):
    Image.fromarray(four_quadrants(4)).save(tmp_path / "t.png")
    stage = Usd.Stage.CreateNew(str(tmp_path / "m.usda"))
    mat = mdl_material(
        stage, "/Looks/P", "OmniPBR", enable_ORM_texture=True, ORM_texture=Sdf.AssetPath("t.png"),
        reflection_roughness_constant=0.2, reflection_roughness_texture_influence=0.75,
        metallic_constant=0.1, metallic_texture_influence=1.0,
        normalmap_texture=Sdf.AssetPath("t.png"), bump_factor=0.5,
        enable_emission=True, emissive_color=(1.0, 0.5, 0.0), emissive_intensity=4.0,
        enable_opacity=True, opacity_constant=0.3, opacity_threshold=0.5, detail_bump_factor=0.2)
    m, warnings = convert(mat)
    b = {x.input: x for x in m.texture_inputs}
    assert set(b) == {"roughness", "metallic", "occlusion", "normal"}
    # ORM: occlusion R, roughness G = lerp(0.2, G, 0.75), metallic B = lerp(0.1, B, 1)
    assert b["occlusion"].channels == (0,) and b["roughness"].channels == (1,) and b["metallic"].channels == (2,)
    assert b["roughness"].scale[1] == pytest.approx(0.75) and b["roughness"].bias[1] == pytest.approx(0.05)
    assert b["metallic"].scale[2] == pytest.approx(1.0) and b["metallic"].bias[2] == pytest.approx(0.0)
    # normal: (2 tex - 1) with x, y scaled by bump_factor, y negated (flip_tangent_v defaults to true)
    assert b["normal"].scale[:3] == pytest.approx((1.0, -1.0, 2.0)) and b["normal"].bias[:3] == pytest.approx(
        (-0.5, 0.5, -1.0))
    assert all(x.wrap_s == WrapMode.REPEAT and x.primvar == "st" for x in b.values())
    assert m.emissive_color == pytest.approx((4.0, 2.0, 0.0))
    assert m.opacity == pytest.approx(0.3) and m.opacity_threshold == pytest.approx(0.5)  # a cut-out
    assert not warnings  # detail_bump_factor without a detail map is harmless


def test_unmapped_and_unknown_inputs_are_listed_once(tmp_path):
    stage = Usd.Stage.CreateInMemory()
    mat = mdl_material(stage, "/Looks/P", "OmniPBR", project_uvw=True, my_custom_knob=3.0,
                       albedo_desaturation=0.5)
    m, warnings = convert(mat)
    assert "my_custom_knob (not mapped)" in m.unmapped
    assert any(u.startswith("project_uvw") for u in m.unmapped)
    assert warnings.entries["OmniPBR input not mapped: my_custom_knob (not mapped)"] == ["/Looks/P"]
    text = describe_scene_of(stage, mat)
    assert "[OmniPBR]" in text and "my_custom_knob" in text


def describe_scene_of(stage, material) -> str:
    warnings = WarningLog()
    lib = MaterialLibrary(stage, warnings)
    lib.convert(material)
    mats = (Material(), lib.convert(material))
    scene = make_scene(shapes=[(SPHERE, np.eye(4), (1.0,), 1)], materials=mats)
    return describe_scene(scene)


def test_unknown_mdl_falls_back_with_a_warning():
    stage = Usd.Stage.CreateInMemory()
    mat = mdl_material(stage, "/Looks/C", "Carpet_Pattern_Loop", diffuse_color_constant=(1.0, 0.0, 0.0))
    m, warnings = convert(mat)
    assert m.diffuse_color == Material().diffuse_color and m.model.startswith("unsupported")
    assert warnings.entries["unsupported surface shader mdl:Carpet_Pattern_Loop.mdl (defaults used)"] == ["/Looks/C"]


# ---------------------------------------------------------------------------
# OmniGlass, standard_surface family, glTF, RenderMan
# ---------------------------------------------------------------------------


def test_omniglass_maps_to_a_refracting_layer():
    stage = Usd.Stage.CreateInMemory()
    m, warnings = convert(mdl_material(stage, "/Looks/G", "OmniGlass", glass_ior=1.33, glass_color=(0.9, 1.0, 0.8),
                                       thin_walled=True, depth=0.01))
    assert (m.opacity, m.ior) == (0.0, pytest.approx(1.33))
    assert m.transmission_color == pytest.approx((0.9, 1.0, 0.8)) and m.thin_walled and m.transmission_depth == \
        pytest.approx(0.01)
    d, _ = convert(mdl_material(stage, "/Looks/D", "OmniGlass"))
    assert d.ior == pytest.approx(1.491) and d.transmission_depth == pytest.approx(0.001)  # documented defaults


def test_standard_surface_family_constants():
    stage = Usd.Stage.CreateInMemory()
    common = dict(base_color=(0.5, 0.4, 0.3), specular_roughness=0.35, coat=0.5, coat_roughness=0.2,
                  sheen=0.4, sheen_color=(1.0, 0.9, 0.8), transmission_color=(0.5, 0.6, 0.7), emission=2.0,
                  emission_color=(1.0, 0.5, 0.25), thin_walled=True, coat_color=(0.9, 0.9, 0.5),
                  diffuse_roughness=0.3, specular_anisotropy=0.4)
    s, w = convert(id_material(stage, "/S", "ND_standard_surface_surfaceshader", metalness=0.25, base=0.8, **common))
    assert s.model == "MaterialX standard_surface"
    assert s.diffuse_color == pytest.approx(tuple(0.8 * c * 0.75 for c in (0.5, 0.4, 0.3)))
    assert s.specular_color == pytest.approx(tuple(0.04 * 0.75 + 0.8 * c * 0.25 for c in (0.5, 0.4, 0.3)))
    assert (s.roughness, s.clearcoat, s.clearcoat_roughness) == pytest.approx((0.35, 0.5, 0.2))
    assert s.emissive_color == pytest.approx((2.0, 1.0, 0.5))
    assert (s.sheen, s.sheen_color, s.thin_walled, s.coat_color, s.diffuse_roughness) == (
        pytest.approx(0.4), pytest.approx((1.0, 0.9, 0.8)), True, pytest.approx((0.9, 0.9, 0.5)), pytest.approx(0.3))
    assert any(u.startswith("specular_anisotropy") for u in s.unmapped)
    # OpenPBR: the same material under its own names
    names = {v: k for k, v in mm.OPEN_PBR_NAMES.items()}
    o, _ = convert(id_material(stage, "/O", "ND_open_pbr_surface_surfaceshader", base_metalness=0.25,
                               base_weight=0.8, **{names[k]: v for k, v in common.items()}))
    for field in ("diffuse_color", "specular_color", "roughness", "clearcoat", "emissive_color", "sheen",
                  "sheen_color", "thin_walled", "coat_color", "diffuse_roughness", "clearcoat_roughness"):
        assert getattr(o, field) == pytest.approx(getattr(s, field)), field
    # OmniSurface (MDL) likewise
    onames = {v: k for k, v in mm.OMNISURFACE_NAMES.items()}
    os_, _ = convert(mdl_material(stage, "/OS", "OmniSurface", metalness=0.25, diffuse_reflection_weight=0.8,
                                  emission_intensity=1.0, **{onames[k]: v for k, v in common.items()
                                                             if k in onames}))
    for field in ("diffuse_color", "specular_color", "roughness", "clearcoat", "emissive_color", "sheen"):
        assert getattr(os_, field) == pytest.approx(getattr(s, field)), field
    # transmission and presence
    t, _ = convert(id_material(stage, "/T", "ND_standard_surface_surfaceshader", transmission=0.75,
                               specular_IOR=1.4))
    assert t.opacity == pytest.approx(0.25) and t.ior == pytest.approx(1.4)
    p, _ = convert(id_material(stage, "/P", "ND_standard_surface_surfaceshader", opacity=(0.5, 0.5, 0.5)))
    assert p.opacity == pytest.approx(0.5) and p.ior == 1.0  # presence: passes straight (index matched)


def test_gltf_and_renderman():
    stage = Usd.Stage.CreateInMemory()
    g, _ = convert(id_material(stage, "/G", "ND_gltf_pbr_surfaceshader", base_color=(0.2, 0.4, 0.6), metallic=0.0,
                               roughness=0.3, alpha_mode=1, alpha=0.2, alpha_cutoff=0.4))
    assert g.diffuse_color == pytest.approx((0.2, 0.4, 0.6)) and g.roughness == pytest.approx(0.3)
    assert (g.opacity, g.opacity_threshold) == pytest.approx((0.2, 0.4))  # MASK: a cut-out
    d, _ = convert(id_material(stage, "/G2", "ND_gltf_pbr_surfaceshader"))
    assert d.specular_color == pytest.approx((1.0, 1.0, 1.0))  # gltf default: metallic 1, white base
    p, _ = convert(id_material(stage, "/R", "PxrSurface", "ri", diffuseColor=(0.5, 0.25, 0.1), diffuseGain=0.8,
                               specularFaceColor=(0.04, 0.04, 0.04), specularRoughness=0.3, refractionGain=0.5,
                               glassIor=1.33, glowGain=2.0, glowColor=(1.0, 0.5, 0.5)))
    assert p.model == "RenderMan PxrSurface"
    assert p.diffuse_color == pytest.approx((0.4, 0.2, 0.08)) and p.specular_color == pytest.approx((0.04,) * 3)
    assert (p.opacity, p.ior, p.roughness) == pytest.approx((0.5, 1.33, 0.3))
    assert p.emissive_color == pytest.approx((2.0, 1.0, 1.0))
    dz, _ = convert(id_material(stage, "/D", "PxrDisney", "ri", baseColor=(0.8, 0.2, 0.1), metallic=1.0,
                                roughness=0.4, clearcoat=1.0, clearcoatGloss=0.5))
    assert dz.specular_color == pytest.approx((0.8, 0.2, 0.1)) and dz.diffuse_color == pytest.approx((0, 0, 0))
    assert dz.clearcoat == 1.0 and dz.clearcoat_roughness == pytest.approx(0.0505)
    bd, _ = convert(id_material(stage, "/B", "PxrDisneyBsdf", "ri"))
    assert bd.diffuse_color == pytest.approx((0.2, 0.5, 0.8)) and bd.roughness == pytest.approx(0.25)


def test_materialx_node_graph_in_usd(tmp_path):
    """image -> multiply -> mix -> base_color; tiledimage -> roughness; normalmap -> normal: affine texture bindings."""
    Image.fromarray(four_quadrants(4)).save(tmp_path / "t.png")
    stage = Usd.Stage.CreateNew(str(tmp_path / "g.usda"))
    mat = id_material(stage, "/M", "ND_standard_surface_surfaceshader", base=1.0)
    shader = UsdShade.Shader(stage.GetPrimAtPath("/M/Surface"))
    graph = UsdShade.NodeGraph.Define(stage, "/M/NG")

    def node(name, node_id, out_type=F.Color3f, **inputs):
        n = UsdShade.Shader.Define(stage, f"/M/NG/{name}")
        n.CreateIdAttr(node_id)
        for k, v in inputs.items():
            if isinstance(v, UsdShade.Output):
                n.CreateInput(k, v.GetTypeName()).ConnectToSource(v)
            else:
                vtype, val = _typed(v)
                n.CreateInput(k, vtype).Set(val)
        return n.CreateOutput("out", out_type)

    uv = node("uv", "ND_texcoord_vector2", F.Float2)
    img = node("img", "ND_image_color3", file=Sdf.AssetPath("t.png"), texcoord=uv, uaddressmode="clamp")
    mul = node("mul", "ND_multiply_color3", in1=img, in2=(0.5, 0.5, 0.5))
    mix = node("mix", "ND_mix_color3", fg=mul, bg=(0.2, 0.2, 0.2), mix=0.5)
    rough = node("rough", "ND_tiledimage_float", F.Float, file=Sdf.AssetPath("t.png"), uvtiling=(3.0, 3.0),
                 uvoffset=(0.5, 0.0))
    nimg = node("nimg", "ND_image_vector3", F.Float3, file=Sdf.AssetPath("t.png"))
    nmap = node("nmap", "ND_normalmap", F.Float3, **{"in": nimg}, scale=0.5)
    for name, src, vtype in (("base_color", mix, F.Color3f), ("specular_roughness", rough, F.Float),
                             ("normal", nmap, F.Float3)):
        go = graph.CreateOutput(name, vtype)
        go.ConnectToSource(src)
        shader.CreateInput(name, vtype).ConnectToSource(go)
    m, warnings = convert(mat)
    b = {x.input: x for x in m.texture_inputs}
    assert set(b) == {"diffuseColor", "roughness", "normal"}, (b, warnings.entries)
    # base = mix(0.2, 0.5 tex, 0.5) = 0.25 tex + 0.1 (metalness 0: spec workflow needs a constant base -> metallic)
    assert b["diffuseColor"].scale[:3] == pytest.approx((0.25,) * 3) and b["diffuseColor"].bias[:3] == \
        pytest.approx((0.1,) * 3)
    assert b["diffuseColor"].wrap_s == WrapMode.CLAMP and b["diffuseColor"].wrap_t == WrapMode.REPEAT
    np.testing.assert_allclose(b["roughness"].transform, ((3.0, 0.0, -0.5), (0.0, 3.0, 0.0)))
    assert b["normal"].scale[:3] == pytest.approx((1.0, 1.0, 2.0)) and b["normal"].bias[:3] == pytest.approx(
        (-0.5, -0.5, -1.0))
    assert m.use_specular_workflow is False and m.ior == pytest.approx(1.5)


# ---------------------------------------------------------------------------
# White furnace of every model (BSDF level), and the metallic / dielectric limits
# ---------------------------------------------------------------------------


def albedos(materials: list[Material], cos_o: list[float], count: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """Directional albedo (opaque layer x opacity + the lossless dielectric layer x (1 - opacity)), and its error.

    Uses test_bsdf's preview_sample kernel (one compiled module for both files).
    """
    from tests.rendering.bsdf.test_bsdf import k_preview_sample

    rows = material_rows(types.SimpleNamespace(materials=materials))
    u = wp.array(np.random.default_rng(5).random((count, 3)).astype(np.float32), dtype=wp.vec3, device=DEV)
    wi, pdf = wp.zeros(count, dtype=wp.vec3, device=DEV), wp.zeros(count, dtype=float, device=DEV)
    weight = wp.zeros(count, dtype=wp.vec3, device=DEV)
    mean, sigma = np.zeros((len(rows), 3)), np.zeros((len(rows), 3))
    for i, (row, c) in enumerate(zip(rows, cos_o)):
        wo = wp.vec3(math.sqrt(max(0.0, 1.0 - c * c)), 0.0, c)
        wp.launch(k_preview_sample, count, [row, wp.vec3(0.0, 0.0, 1.0), wo, u, wi, pdf, weight], device=DEV)
        w = weight.numpy().astype(np.float64)
        assert np.all(np.isfinite(w))
        mean[i] = w.mean(0) * row.opacity + (1.0 - row.opacity)
        sigma[i] = w.std(0) / math.sqrt(count) * row.opacity
    return mean, sigma


def model_grid():
    """(label, UsdShade material factory(stage, path, base, metal, rough), preview equivalent) per model."""
    return [
        ("OmniPBR", lambda st, p, c, m, r: mdl_material(st, p, "OmniPBR", diffuse_color_constant=c,
                                                        metallic_constant=m, reflection_roughness_constant=r)),
        ("OmniSurface", lambda st, p, c, m, r: mdl_material(st, p, "OmniSurfaceBase", diffuse_reflection_weight=1.0,
                                                            diffuse_reflection_color=c, metalness=m,
                                                            specular_reflection_roughness=r)),
        ("standard_surface", lambda st, p, c, m, r: id_material(st, p, "ND_standard_surface_surfaceshader", base=1.0,
                                                                base_color=c, metalness=m, specular_roughness=r)),
        ("open_pbr", lambda st, p, c, m, r: id_material(st, p, "ND_open_pbr_surface_surfaceshader", base_color=c,
                                                        base_metalness=m, specular_roughness=r)),
        ("gltf_pbr", lambda st, p, c, m, r: id_material(st, p, "ND_gltf_pbr_surfaceshader", base_color=c, metallic=m,
                                                        roughness=r)),
        ("PxrDisney", lambda st, p, c, m, r: id_material(st, p, "PxrDisney", "ri", baseColor=c, metallic=m,
                                                         roughness=r)),
        ("OmniGlass", lambda st, p, c, m, r: mdl_material(st, p, "OmniGlass", frosting_roughness=r,
                                                          glass_color=c)),
        ("PxrSurface", lambda st, p, c, m, r: id_material(st, p, "PxrSurface", "ri", diffuseColor=c,
                                                          specularFaceColor=(0.04 + 0.96 * m,) * 3,
                                                          specularRoughness=r)),
    ]


def test_white_furnace_every_model_and_preview_limits():
    """Nothing reflects more than it receives, over base colour x metalness x roughness x view angle; at
    metalness 0 and 1 every metallic-roughness model equals UsdPreviewSurface with the same parameters."""
    stage = Usd.Stage.CreateInMemory()
    mats, previews, labels, cos = [], [], [], []
    k = 0
    for label, factory in model_grid():
        for c in ((1.0, 1.0, 1.0), (0.8, 0.4, 0.1)):
            for metal in (0.0, 0.5, 1.0):
                for rough in (0.05, 0.4, 1.0):
                    for cos_o in (0.95, 0.4, 0.1):
                        k += 1
                        m, _ = convert(factory(stage, f"/M{k}", c, metal, rough))
                        mats.append(m)
                        previews.append(preview(diffuse_color=c, metallic=metal, roughness=rough, ior=1.5))
                        labels.append((label, c, metal, rough, cos_o))
                        cos.append(cos_o)
    mean, sigma = albedos(mats, cos)
    assert np.all(mean <= 1.0 + 4 * sigma + 1e-4), [labels[i] for i in np.nonzero((mean > 1 + 4 * sigma + 1e-4)
                                                                                    .any(1))[0]]
    ref, ref_sigma = albedos(previews, cos)
    checked = 0
    for i, (label, c, metal, rough, cos_o) in enumerate(labels):
        if label in ("OmniGlass", "PxrSurface") or metal == 0.5:
            continue
        # same parameters, same random numbers: equal up to float32 arithmetic
        np.testing.assert_allclose(mean[i], ref[i], atol=2e-3 + 2 * ref_sigma[i].max(), err_msg=str(labels[i]))
        checked += 1
    assert checked == 6 * 2 * 2 * 3 * 3
    # the glass returns everything (a lossless smooth dielectric) and PxrSurface's dielectric is the preview's
    glass = [i for i, lab in enumerate(labels) if lab[0] == "OmniGlass"]
    np.testing.assert_allclose(mean[glass], 1.0, atol=1e-6)
    pxr = [i for i, lab in enumerate(labels) if lab[0] == "PxrSurface" and lab[2] == 0.0]
    np.testing.assert_allclose(mean[pxr], ref[pxr], atol=2e-3 + 2 * ref_sigma[pxr].max())


# ---------------------------------------------------------------------------
# Equivalent materials render the same image
# ---------------------------------------------------------------------------

def sphere_render(material: Material, **kw):
    """test_path's white-furnace render (a sphere in a uniform dome): the same compiled path kernels."""
    from tests.rendering.integrators.test_path import furnace

    return furnace(material, spp=16, max_depth=16, **kw)


def assert_same_image(a, b):
    on = a.aovs["instance_id"] > 0
    assert on.sum() > 40
    se = np.sqrt(a.aovs["variance"] + b.aovs["variance"]) + 1e-6
    lum = np.array([0.2126, 0.7152, 0.0722])
    diff = np.abs(a.beauty[..., :3] @ lum - b.beauty[..., :3] @ lum)
    assert np.mean(diff[on] / se[on]) < 1.0  # within the noise both report
    np.testing.assert_allclose(a.beauty[on][:, :3].mean(0), b.beauty[on][:, :3].mean(0), rtol=0.02)


def test_omnipbr_standard_surface_and_preview_render_the_same():
    stage = Usd.Stage.CreateInMemory()
    c, r, metal = (0.7, 0.35, 0.15), 0.35, 0.3
    omni, _ = convert(mdl_material(stage, "/O", "OmniPBR", diffuse_color_constant=c, reflection_roughness_constant=r,
                                   metallic_constant=metal))
    std, _ = convert(id_material(stage, "/S", "ND_standard_surface_surfaceshader", base=1.0, base_color=c,
                                 specular_roughness=r, metalness=metal))
    ref = sphere_render(preview(diffuse_color=c, roughness=r, metallic=metal, ior=1.5))
    assert_same_image(sphere_render(omni), ref)
    assert_same_image(sphere_render(std), ref)


def test_omniglass_sphere_equals_preview_glass():
    stage = Usd.Stage.CreateInMemory()
    glass, _ = convert(mdl_material(stage, "/G", "OmniGlass", glass_ior=1.45))
    ref = sphere_render(preview(opacity=0.0, ior=1.45, roughness=0.0, diffuse_color=(0.0, 0.0, 0.0)))
    assert_same_image(sphere_render(glass), ref)


# ---------------------------------------------------------------------------
# .mtlx files referenced from USD
# ---------------------------------------------------------------------------


def test_stage_referencing_mtlx_files_opens_renders_and_info_lists_them():
    """tests/data/mtlx/quads.usda: the usd-wg MaterialXTest layout (references to .mtlx, a material variant)."""
    pytest.importorskip("MaterialX")
    scene = load_stage(str(DATA / "quads.usda"))
    by_path = {m.path: m for m in scene.materials}
    metal, plastic = by_path["/MaterialX/Materials/Tiled_Metal"], by_path["/MaterialX/Materials/Plastic"]
    assert metal.model == "MaterialX standard_surface" and plastic.model == "MaterialX UsdPreviewSurface"
    assert plastic.diffuse_color == pytest.approx((0.1, 0.3, 0.7)) and plastic.roughness == pytest.approx(0.35)
    b = {x.input: x for x in metal.texture_inputs}
    assert set(b) == {"diffuseColor", "roughness"}
    assert b["diffuseColor"].scale[:3] == pytest.approx((1.0, 0.5, 0.25))  # multiply node
    np.testing.assert_allclose(b["diffuseColor"].transform, ((2.0, 0.0, 0.0), (0.0, 2.0, 0.0)))  # uvtiling 2
    assert scene.textures[b["diffuseColor"].texture].color_space == "sRGB"  # colorspace="srgb_texture"
    assert metal.sheen == pytest.approx(0.25) and metal.coat_color == pytest.approx((0.9, 0.8, 0.7))
    # the stage camera sees both quads: left tinted texture tiled twice, right plastic blue
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=32, height=16, aovs=("albedo",)))
    alb = film.aovs["albedo"]
    np.testing.assert_allclose(alb[:, 17:].reshape(-1, 3), np.broadcast_to((0.1, 0.3, 0.7), (16 * 15, 3)),
                               atol=1e-6)
    # left quad, st in [0, 1]^2 tiled 2x: pixel (row 2, col 2) is st ~ (0.08, 0.84) -> uv (0.16, 1.69) -> red quadrant
    np.testing.assert_allclose(alb[2, 2], (1.0, 0.0, 0.0), atol=0.02)
    np.testing.assert_allclose(alb[13, 13], (1.0, 0.5, 0.25), atol=0.02)  # st ~ (0.84, 0.16): white x tint
    text = describe_scene(scene)
    assert "/MaterialX/Materials/Tiled_Metal" in text and "[MaterialX standard_surface]" in text
    assert "not mapped: specular_anisotropy" in text
    assert "not rendered yet" not in text  # sheen and the coloured coat are rendered (warp_rt.rendering.bsdf)


def test_malformed_mtlx_is_a_warning_not_a_crash():
    pytest.importorskip("MaterialX")
    scene = load_stage(str(DATA / "broken_ref.usda"))
    reasons = [r for r in scene.warnings.entries if r.startswith("MaterialX file cannot be read")]
    assert len(reasons) == 1 and "broken.mtlx" in reasons[0]
    assert {m.path for m in scene.materials} == {"<default>", "/MaterialX/Materials/Plastic"}
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=8, height=8, aovs=("albedo",)))
    assert np.all(np.isfinite(film.beauty))


def test_mtlx_files_on_disk_are_not_modified(tmp_path):
    """The retargeting is in memory: the referencing layer on disk still names the .mtlx file."""
    before = (DATA / "quads.usda").read_text()
    load_stage(str(DATA / "quads.usda"))
    assert (DATA / "quads.usda").read_text() == before


@pytest.mark.parametrize("name, value, needle", [("reflection_roughness_constant", float("nan"), "NaN or Inf"),
                                                 ("diffuse_color_constant", "red", "must be 3 floats")])
def test_bad_values_are_refused_naming_prim_and_input(name, value, needle):
    from warp_rt.core.errors import StageError

    stage = Usd.Stage.CreateInMemory()
    mat = mdl_material(stage, "/Looks/P", "OmniPBR")
    shader = UsdShade.Shader(stage.GetPrimAtPath("/Looks/P/Shader"))
    shader.CreateInput(name, F.String if isinstance(value, str) else F.Float).Set(value)
    with pytest.raises(StageError) as err:
        convert(mat)
    assert f"/Looks/P/Shader: inputs:{name}" in str(err.value) and needle in str(err.value)


def test_transmissive_cut_outs_keep_or_drop_the_whole_surface():
    """OmniGlass with enable_opacity: constant cutout_opacity below 0.5 removes it, above keeps the glass."""
    from warp_rt.rendering.accel.upload import cut_out_materials

    stage = Usd.Stage.CreateInMemory()
    kept, _ = convert(mdl_material(stage, "/K", "OmniGlass", enable_opacity=True, cutout_opacity=0.7))
    gone, _ = convert(mdl_material(stage, "/G", "OmniGlass", enable_opacity=True, cutout_opacity=0.2))
    cut = cut_out_materials(types.SimpleNamespace(materials=[kept, gone]))
    assert list(cut) == [False, True]
    assert kept.opacity == 0.0 and kept.ior == pytest.approx(1.491)


@pytest.mark.mitsuba
@pytest.mark.slow
def test_standard_surface_metals_and_lambert_match_mitsuba_principled():
    """Cross-check where the models coincide: MaterialX standard_surface metals (metalness 1, GGX, Schlick from
    the base colour) and Lambert surfaces (specular 0), mapped by warp_rt, against Mitsuba 3 rendering the
    same parameters (principled metallic 1 / diffuse, through tests/mitsuba_bridge.py) -- the glossy-metal
    scene of test_path_vs_mitsuba, its criteria (means within 1 %, 8 x 8 blocks within both renderers' noise)."""
    pytest.importorskip("mitsuba")
    import tests.rendering.integrators.test_path_vs_mitsuba as tpm

    ref = tpm.glossy_metal_scene()
    stage = Usd.Stage.CreateInMemory()
    specs = {"/floor": dict(base_color=(0.5, 0.5, 0.5), specular=0.0),
             "/silver": dict(base_color=tpm.SILVER, metalness=1.0, specular_roughness=0.2),
             "/gold": dict(base_color=tpm.GOLD, metalness=1.0, specular_roughness=0.5),
             "/blue": dict(base_color=(0.2, 0.4, 0.7), specular=0.0)}
    mapped = []
    for k, mat in enumerate(ref.materials):
        m, _ = convert(id_material(stage, f"/M{k}", "ND_standard_surface_surfaceshader", base=1.0,
                                   **{n: tuple(v) if isinstance(v, (tuple, list)) else v
                                      for n, v in specs[mat.path].items()}))
        mapped.append(m)
    scene = ref.replace(materials=tuple(mapped))
    width, height, spp = 64, 48, 1024
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=width, height=height, camera=scene.cameras[0].path,
                                                        spp=spp, integrator="path", max_depth=8,
                                                        aovs=("variance",)))
    image, mitsuba_var = tpm.mitsuba_moments(ref, width, height, spp, 8, 0)
    tpm.assert_agree(tpm.Comparison(film.beauty[..., :3].astype(np.float64), image,
                                    film.aovs["variance"].astype(np.float64), mitsuba_var,
                                    float(film.metadata["renderSeconds"])))


def test_mtlx_loose_nodes_open_pbr_and_a_sublayer(tmp_path):
    """A .mtlx with a top-level image node feeding open_pbr_surface, brought in as a sublayer."""
    pytest.importorskip("MaterialX")
    Image.fromarray(four_quadrants(8)).save(tmp_path / "albedo.png")
    (tmp_path / "look.mtlx").write_text(
        '<?xml version="1.0"?>\n<materialx version="1.39">\n'
        '  <image name="albedo" type="color3">\n'
        '    <input name="file" type="filename" value="albedo.png" colorspace="srgb_texture" />\n'
        '  </image>\n'
        '  <open_pbr_surface name="SR" type="surfaceshader">\n'
        '    <input name="base_color" type="color3" nodename="albedo" />\n'
        '    <input name="specular_roughness" type="float" value="0.25" />\n'
        '    <input name="fuzz_weight" type="float" value="0.5" />\n'
        '  </open_pbr_surface>\n'
        '  <surfacematerial name="Look" type="material">\n'
        '    <input name="surfaceshader" type="surfaceshader" nodename="SR" />\n'
        '  </surfacematerial>\n</materialx>\n')
    (tmp_path / "scene.usda").write_text(
        '#usda 1.0\n(\n    subLayers = [@./look.mtlx@]\n)\n'
        'def Sphere "Ball" (\n    prepend apiSchemas = ["MaterialBindingAPI"]\n)\n{\n'
        '    rel material:binding = </MaterialX/Materials/Look>\n}\n')
    scene = load_stage(str(tmp_path / "scene.usda"))
    look = scene.materials[1]
    assert look.path == "/MaterialX/Materials/Look" and look.model == "MaterialX open_pbr_surface"
    assert look.roughness == pytest.approx(0.25) and look.sheen == pytest.approx(0.5)
    (b,) = look.texture_inputs
    assert b.input == "diffuseColor" and scene.textures[b.texture].color_space == "sRGB"
    from warp_rt.core.default_light import DEFAULT_LIGHT_WARNING

    assert list(scene.warnings.entries) == [DEFAULT_LIGHT_WARNING]  # the .mtlx itself raised none (no light: the rig)
