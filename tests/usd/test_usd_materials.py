"""Material binding resolution and UsdPreviewSurface conversion."""

from __future__ import annotations

import dataclasses

import pytest

from conftest import require_asset
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade

from warp_rt.core.errors import StageError
from warp_rt.core.scene import DEFAULT_MATERIAL, Material, WarningLog
from warp_rt.usd.materials import MaterialLibrary
from paths import ASSETS

ASSETS = ASSETS
F = Sdf.ValueTypeNames


def preview_material(stage, path, **inputs):
    """A Material with a UsdPreviewSurface; inputs given as name=(type, value)."""
    material = UsdShade.Material.Define(stage, path)
    shader = UsdShade.Shader.Define(stage, f"{path}/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    for name, (vtype, value) in inputs.items():
        shader.CreateInput(name, vtype).Set(value)
    return material, shader


def material_of(lib, prim):
    """The converted material of ``prim`` (index first: ``materials`` is a snapshot tuple)."""
    index = lib.index_for(prim)
    return lib.materials[index]


def bind(prim, material, **kwargs):
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material, **kwargs)


def test_constants_are_read():
    stage = Usd.Stage.CreateInMemory()
    material, _ = preview_material(
        stage, "/Looks/Red",
        diffuseColor=(F.Color3f, Gf.Vec3f(0.8, 0.1, 0.05)), emissiveColor=(F.Color3f, Gf.Vec3f(2, 3, 4)),
        useSpecularWorkflow=(F.Int, 1), specularColor=(F.Color3f, Gf.Vec3f(0.2, 0.3, 0.4)),
        metallic=(F.Float, 0.25), roughness=(F.Float, 0.75), clearcoat=(F.Float, 0.5),
        clearcoatRoughness=(F.Float, 0.125), opacity=(F.Float, 0.5), opacityThreshold=(F.Float, 0.25),
        ior=(F.Float, 1.33),
    )
    sphere = UsdGeom.Sphere.Define(stage, "/Ball").GetPrim()
    bind(sphere, material)
    warnings = WarningLog()
    lib = MaterialLibrary(stage, warnings)
    index = lib.index_for(sphere)
    assert index == 1
    m = lib.materials[index]
    assert m.path == "/Looks/Red"
    assert m.diffuse_color == pytest.approx((0.8, 0.1, 0.05))
    assert m.emissive_color == pytest.approx((2, 3, 4)) and m.is_emissive
    assert m.use_specular_workflow is True
    assert m.specular_color == pytest.approx((0.2, 0.3, 0.4))
    assert (m.metallic, m.roughness, m.clearcoat) == pytest.approx((0.25, 0.75, 0.5))
    assert (m.clearcoat_roughness, m.opacity, m.opacity_threshold, m.ior) == pytest.approx((0.125, 0.5, 0.25, 1.33))
    assert not warnings


def test_unauthored_inputs_use_spec_defaults_and_unbound_is_default():
    stage = Usd.Stage.CreateInMemory()
    material, _ = preview_material(stage, "/Looks/Plain")
    bound = UsdGeom.Cube.Define(stage, "/Bound").GetPrim()
    unbound = UsdGeom.Cube.Define(stage, "/Unbound").GetPrim()
    bind(bound, material)
    lib = MaterialLibrary(stage, WarningLog())
    assert lib.index_for(unbound) == 0
    assert lib.materials[0] is DEFAULT_MATERIAL
    m = material_of(lib, bound)
    assert m == Material(path="/Looks/Plain")
    # the spec's defaults (UsdPreviewSurface v2.x)
    assert (m.diffuse_color, m.roughness, m.ior, m.clearcoat_roughness) == ((0.18,) * 3, 0.5, 1.5, 0.01)


def test_inherited_and_collection_bindings_and_cache():
    stage = Usd.Stage.CreateInMemory()
    wood, _ = preview_material(stage, "/Looks/Wood", roughness=(F.Float, 0.9))
    metal, _ = preview_material(stage, "/Looks/Metal", metallic=(F.Float, 1.0))
    root = UsdGeom.Xform.Define(stage, "/World").GetPrim()
    a = UsdGeom.Cube.Define(stage, "/World/A").GetPrim()
    b = UsdGeom.Cube.Define(stage, "/World/B").GetPrim()
    c = UsdGeom.Cube.Define(stage, "/World/Group/C").GetPrim()
    bind(root, wood)  # inherited by every descendant
    collection = Usd.CollectionAPI.Apply(root, "shiny")
    collection.GetIncludesRel().AddTarget("/World/B")
    collection.GetIncludesRel().AddTarget("/World/Group")
    UsdShade.MaterialBindingAPI(root).Bind(collection, metal, "shinyBinding")
    lib = MaterialLibrary(stage, WarningLog())
    ia, ib, ic = lib.index_for(a), lib.index_for(b), lib.index_for(c)
    assert lib.materials[ia].path == "/Looks/Wood"
    assert lib.materials[ib].path == "/Looks/Metal" and lib.materials[ib].metallic == 1.0
    assert ic == ib  # collection includes descendants of /World/Group; one conversion per material
    assert len(lib.materials) == 3


def test_binding_purpose_full_then_all_purpose():
    stage = Usd.Stage.CreateInMemory()
    preview_only, _ = preview_material(stage, "/Looks/Preview")
    full, _ = preview_material(stage, "/Looks/Full")
    everyday, _ = preview_material(stage, "/Looks/All")
    p1 = UsdGeom.Cube.Define(stage, "/P1").GetPrim()
    p2 = UsdGeom.Cube.Define(stage, "/P2").GetPrim()
    bind(p1, preview_only, materialPurpose=UsdShade.Tokens.preview)
    bind(p1, everyday)
    bind(p2, everyday)
    bind(p2, full, materialPurpose=UsdShade.Tokens.full)
    lib = MaterialLibrary(stage, WarningLog())
    assert material_of(lib, p1).path == "/Looks/All"
    assert material_of(lib, p2).path == "/Looks/Full"


def test_binding_without_api_is_honoured_with_warning():
    stage = Usd.Stage.CreateInMemory()
    material, _ = preview_material(stage, "/Looks/M")
    prim = UsdGeom.Cube.Define(stage, "/Cube").GetPrim()
    prim.CreateRelationship("material:binding").SetTargets([material.GetPath()])
    warnings = WarningLog()
    lib = MaterialLibrary(stage, warnings)
    assert material_of(lib, prim).path == "/Looks/M"
    assert warnings.entries["material:binding without MaterialBindingAPI applied (honoured)"] == ["/Cube"]


def add_texture(stage, path, fallback=None):
    tex = UsdShade.Shader.Define(stage, path)
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", F.Asset).Set(Sdf.AssetPath("albedo.png"))
    if fallback is not None:
        tex.CreateInput("fallback", F.Float4).Set(Gf.Vec4f(*fallback))
    return tex


def test_connected_texture_inputs_use_fallback_and_warn():
    stage = Usd.Stage.CreateInMemory()
    material, shader = preview_material(stage, "/Looks/Tex")
    tex = add_texture(stage, "/Looks/Tex/Albedo", fallback=(0.1, 0.2, 0.3, 0.4))
    bare = add_texture(stage, "/Looks/Tex/Rough")
    shader.CreateInput("diffuseColor", F.Color3f).ConnectToSource(tex.CreateOutput("rgb", F.Float3))
    shader.CreateInput("opacity", F.Float).ConnectToSource(tex.CreateOutput("a", F.Float))
    shader.CreateInput("roughness", F.Float).ConnectToSource(bare.CreateOutput("r", F.Float))
    prim = UsdGeom.Cube.Define(stage, "/Cube").GetPrim()
    bind(prim, material)
    warnings = WarningLog()
    lib = MaterialLibrary(stage, warnings)
    m = material_of(lib, prim)
    assert m.diffuse_color == pytest.approx((0.1, 0.2, 0.3))  # texture fallback, rgb channels
    assert m.opacity == pytest.approx(0.4)  # fallback alpha
    assert m.roughness == 0.5  # no fallback authored: spec default
    for name in ("diffuseColor", "opacity", "roughness"):
        assert warnings.entries[f"texture input not supported yet (fallback used): {name}"] == ["/Looks/Tex"]


def test_material_interface_inputs_are_followed():
    stage = Usd.Stage.CreateInMemory()
    material, shader = preview_material(stage, "/Looks/Iface")
    knob = material.CreateInput("shine", F.Float)
    knob.Set(0.3)
    shader.CreateInput("roughness", F.Float).ConnectToSource(knob)
    prim = UsdGeom.Cube.Define(stage, "/Cube").GetPrim()
    bind(prim, material)
    warnings = WarningLog()
    lib = MaterialLibrary(stage, warnings)
    assert material_of(lib, prim).roughness == pytest.approx(0.3)
    assert not warnings


def test_unknown_surfaces_warn_and_use_defaults():
    """Shaders warp_rt does not know (a custom MDL, an unknown id) get the defaults and one warning each.

    (OmniPBR, MaterialX standard_surface and the other known models: tests/usd/shading/test_material_models.py.)"""
    stage = Usd.Stage.CreateInMemory()
    # MDL (Omniverse style): only outputs:mdl:surface, source asset implementation
    mdl = UsdShade.Material.Define(stage, "/Looks/Omni")
    mdl_shader = UsdShade.Shader.Define(stage, "/Looks/Omni/Shader")
    mdl_shader.SetSourceAsset(Sdf.AssetPath("Custom_Paint.mdl"), "mdl")
    mdl_shader.SetSourceAssetSubIdentifier("Custom_Paint", "mdl")
    mdl.CreateSurfaceOutput("mdl").ConnectToSource(mdl_shader.ConnectableAPI(), "out")
    # an unknown MaterialX node on the universal surface output
    mtlx = UsdShade.Material.Define(stage, "/Looks/Mtlx")
    mtlx_shader = UsdShade.Shader.Define(stage, "/Looks/Mtlx/SR")
    mtlx_shader.CreateIdAttr("ND_my_surface_surfaceshader")
    mtlx_shader.CreateInput("base_color", F.Color3f).Set(Gf.Vec3f(1, 0, 0))
    mtlx.CreateSurfaceOutput().ConnectToSource(mtlx_shader.ConnectableAPI(), "surface")
    empty = UsdShade.Material.Define(stage, "/Looks/Empty")
    prims = []
    for i, material in enumerate((mdl, mtlx, empty)):
        prim = UsdGeom.Cube.Define(stage, f"/C{i}").GetPrim()
        bind(prim, material)
        prims.append(prim)
    warnings = WarningLog()
    lib = MaterialLibrary(stage, warnings)
    for prim, material in zip(prims, (mdl, mtlx, empty)):
        m = material_of(lib, prim)
        assert m.model != "UsdPreviewSurface"
        assert dataclasses.replace(m, model=DEFAULT_MATERIAL.model) == Material(path=str(material.GetPath()))
    assert warnings.entries["unsupported surface shader mdl:Custom_Paint.mdl (defaults used)"] == ["/Looks/Omni"]
    assert warnings.entries["unsupported surface shader ND_my_surface_surfaceshader (defaults used)"] == [
        "/Looks/Mtlx"]
    assert warnings.entries["material has no surface shader (defaults used)"] == ["/Looks/Empty"]


@pytest.mark.parametrize(
    "name,vtype,value,field,expected",
    [("roughness", F.Float, 1.5, "roughness", 1.0), ("metallic", F.Float, -0.5, "metallic", 0.0),
     ("diffuseColor", F.Color3f, Gf.Vec3f(2.0, 0.5, -1.0), "diffuse_color", (1.0, 0.5, 0.0)),
     ("emissiveColor", F.Color3f, Gf.Vec3f(-1.0, 50.0, 0.0), "emissive_color", (0.0, 50.0, 0.0)),
     ("ior", F.Float, 0.5, "ior", 1.0), ("useSpecularWorkflow", F.Int, 3, "use_specular_workflow", True),
     ("opacity", F.Double, 2.0, "opacity", 1.0)],
)
def test_out_of_range_values_are_clamped_with_warning(name, vtype, value, field, expected):
    stage = Usd.Stage.CreateInMemory()
    material, _ = preview_material(stage, "/Looks/M", **{name: (vtype, value)})
    prim = UsdGeom.Cube.Define(stage, "/Cube").GetPrim()
    bind(prim, material)
    warnings = WarningLog()
    lib = MaterialLibrary(stage, warnings)
    got = getattr(material_of(lib, prim), field)
    assert got == (pytest.approx(expected) if not isinstance(expected, bool) else expected)
    assert warnings.entries[f"UsdPreviewSurface input out of range (clamped): {name}"] == ["/Looks/M"]


@pytest.mark.parametrize(
    "name,vtype,value,match",
    [("roughness", F.Float, float("nan"), "NaN"), ("diffuseColor", F.Color3f, Gf.Vec3f(0, float("inf"), 0), "NaN"),
     ("diffuseColor", F.Float, 0.5, "color3f"), ("roughness", F.String, "rough", "float"),
     ("useSpecularWorkflow", F.Float, 1.0, "int"), ("metallic", F.Float3, Gf.Vec3f(1, 1, 1), "float")],
)
def test_garbage_values_raise_stage_error(name, vtype, value, match):
    stage = Usd.Stage.CreateInMemory()
    material, _ = preview_material(stage, "/Looks/M", **{name: (vtype, value)})
    prim = UsdGeom.Cube.Define(stage, "/Cube").GetPrim()
    bind(prim, material)
    lib = MaterialLibrary(stage, WarningLog())
    with pytest.raises(StageError, match=match) as err:
        lib.index_for(prim)
    assert f"/Looks/M/Surface: inputs:{name}" in str(err.value)


def test_geom_subset_binding():
    stage = Usd.Stage.CreateInMemory()
    red, _ = preview_material(stage, "/Looks/Red", diffuseColor=(F.Color3f, Gf.Vec3f(1, 0, 0)))
    mesh = UsdGeom.Mesh.Define(stage, "/Mesh")
    subset = UsdGeom.Subset.Define(stage, "/Mesh/Top")
    subset.CreateElementTypeAttr("face")
    subset.CreateFamilyNameAttr("materialBind")
    subset.CreateIndicesAttr([0])
    bind(subset.GetPrim(), red)
    lib = MaterialLibrary(stage, WarningLog())
    assert lib.index_for(mesh.GetPrim()) == 0  # the mesh itself is unbound
    assert material_of(lib, subset.GetPrim()).diffuse_color == (1.0, 0.0, 0.0)


def test_instanced_materials_are_converted_once():
    stage = Usd.Stage.CreateInMemory()
    asset = UsdGeom.Xform.Define(stage, "/Asset").GetPrim()
    material, _ = preview_material(stage, "/Asset/Looks/Paint", roughness=(F.Float, 0.2))
    leaf = UsdGeom.Cube.Define(stage, "/Asset/Geo").GetPrim()
    bind(leaf, material)
    for i in range(3):
        inst = UsdGeom.Xform.Define(stage, f"/I{i}").GetPrim()
        inst.GetReferences().AddInternalReference(asset.GetPath())
        inst.SetInstanceable(True)
    lib = MaterialLibrary(stage, WarningLog())
    indices = [lib.index_for(stage.GetPrimAtPath(f"/I{i}/Geo")) for i in range(3)]
    assert stage.GetPrimAtPath("/I1/Geo").IsInstanceProxy()
    assert indices == [1, 1, 1] and len(lib.materials) == 2
    assert lib.materials[1].path == "/I0/Looks/Paint" and lib.materials[1].roughness == pytest.approx(0.2)


@pytest.mark.parametrize("asset", ["mcusd/McUsd.usda", "teapot/Teapot.usd", "native_metallic/nativeMetallic.usda"])
def test_real_assets(asset):
    path = ASSETS / asset
    require_asset(path)
    stage = Usd.Stage.Open(str(path))
    warnings = WarningLog()
    lib = MaterialLibrary(stage, warnings)
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if prim.IsA(UsdGeom.Gprim) or prim.IsA(UsdGeom.Subset):
            index = lib.index_for(prim)
            bound, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(UsdShade.Tokens.full)
            assert lib.materials[index].path == (str(bound.GetPath()) if bound else "<default>")
    assert len(lib.materials) > 1
    if asset.startswith("mcusd"):
        assert len(warnings.entries["texture input not supported yet (fallback used): diffuseColor"]) == 23
    if asset.startswith("native_metallic"):
        gold = [m for m in lib.materials if m.metallic == 1.0]
        assert gold and all(m.diffuse_color[0] > m.diffuse_color[2] for m in gold)
