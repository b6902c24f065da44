"""Host -> device: the material table (``SceneData.mat.materials``, rows of ``device.types.MaterialData``)."""

from __future__ import annotations

import warp as wp

from ..device.types import MaterialData, SceneData
from ...core.scene import Scene


def material_rows(scene: Scene) -> list:
    """Material table as MaterialData rows.

    With opacityThreshold > 0, opacity is presence only (the spec's cut-out mode):
    surfaces that remain are opaque.
    """
    rows = []
    for mat in scene.materials:
        m = MaterialData()
        m.diffuse = wp.vec3(*mat.diffuse_color)
        m.emissive = wp.vec3(*mat.emissive_color)
        m.specular = wp.vec3(*mat.specular_color)
        m.use_specular_workflow = int(mat.use_specular_workflow)
        m.metallic = float(mat.metallic)
        m.roughness = float(mat.roughness)
        m.clearcoat = float(mat.clearcoat)
        m.clearcoat_roughness = float(mat.clearcoat_roughness)
        m.opacity = 1.0 if mat.opacity_threshold > 0.0 else float(mat.opacity)
        m.opacity_threshold = float(mat.opacity_threshold)
        m.ior = float(mat.ior)
        m.occlusion = float(mat.occlusion)
        lobe_rows(m, mat)
        rows.append(m)
    return rows


def lobe_rows(m, mat) -> None:
    """The MaterialData fields of the lobes beyond UsdPreviewSurface (zero = neutral; warp_rt.rendering.bsdf.dielectric)."""
    from ..bsdf.dielectric import absorption_coefficient, coat_f0
    from ..bsdf.sheen import sheen_rows

    m.coat_absorb = wp.vec3(*(1.0 - min(max(float(c), 0.0), 1.0) for c in mat.coat_color))
    m.coat_f0 = coat_f0(mat.coat_ior)
    m.thin_walled = int(bool(mat.thin_walled))
    m.rough_transmission = int(bool(mat.rough_transmission))
    sigma, surface_tint = absorption_coefficient(mat.transmission_color, mat.transmission_depth, mat.thin_walled)
    m.sigma_a = wp.vec3(*sigma)
    m.trans_absorb = wp.vec3(*(1.0 - c for c in surface_tint))
    colour, loss, r = sheen_rows(mat.sheen, mat.sheen_color, mat.sheen_roughness)
    m.sheen = wp.vec3(*colour)
    m.sheen_loss = float(loss)
    m.sheen_roughness = float(r)
    m.diffuse_roughness = min(max(float(mat.diffuse_roughness), 0.0), 1.0)  # EON (warp_rt.rendering.bsdf.oren_nayar)


def build_materials(scene: Scene, data: SceneData, device: str, keep: list) -> None:
    """Fill ``data.materials`` (one row per Scene material)."""
    data.mat.materials = wp.array(material_rows(scene), dtype=MaterialData, device=device)
    keep.append(data.mat.materials)
