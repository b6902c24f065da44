"""Features: what a scene and its settings call for, and why.

A frozen value computed once per render.  Kernel factories compile code only for
the features that are on (``if wp.static(features.x):``) and kernels are cached
by this value, so a simple scene never pays for effects it does not use.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, fields, replace

import numpy as np

from ..core.scene import LightKind, Material, Scene
from ..core.settings import FresnelMode, Integrator, RenderSettings, Sampler


@dataclass(frozen=True)
class Features:
    """Switches that select kernel code.  ``reasons`` is not part of the identity."""

    integrator: str = "raycast"
    lights: bool = False  # any light other than a DomeLight
    environment: bool = False  # a DomeLight (background radiance)
    emission: bool = False  # any emissive material
    shadows: bool = False  # shadow rays toward lights and emitters
    soft_shadows: bool = False  # any light with an area or an angle, or an emissive mesh
    specular: bool = False  # any used material has a specular lobe (F0 > 0); off: pure Lambert shading
    reflection: bool = False  # any material whose specular response can exceed min_weight
    refraction: bool = False  # any material with opacity < 1
    glossy: bool = False  # specular with 0 < roughness < 1: GGX reflection rays
    fresnel_schlick: bool = False  # Schlick instead of exact dielectric Fresnel (only with refraction)
    light_shaping: bool = False  # a light with UsdLux ShapingAPI (cone, focus, IES): warp_rt.rendering.lights.shaping
    light_linking: bool = False  # a light with a non-default lightLink/shadowLink: warp_rt.rendering.lights.linking
    dome_portals: bool = False  # a DomeLight with PortalLights: its NEE samples them (warp_rt.rendering.lights.dome)
    rough_transmission: bool = False  # a transmissive material with roughness >= 0.01: GGX refraction (Walter 2007)
    thin_walled: bool = False  # a transmissive thin-walled material: two interfaces, no bend
    absorption: bool = False  # a transmissive material with transmission_color < 1 (Beer-Lambert or surface tint)
    sheen: bool = False  # a material with a sheen lobe (sheen > 0, sheen_color > 0): warp_rt.rendering.bsdf.sheen
    coat_color: bool = False  # a clearcoat with coat_color != white or coat_IOR != 1.5: warp_rt.rendering.bsdf.opaque
    oren_nayar: bool = False  # a material with diffuse_roughness > 0: energy-preserving Oren-Nayar (bsdf.oren_nayar)
    textures: bool = False  # a material input, DomeLight or RectLight reads a texture
    alpha_cutouts: bool = False  # textured opacity with opacityThreshold > 0 (rays pass the cut parts)
    sampler_sobol: bool = False  # path: Owen-scrambled Sobol instead of independent hashes
    russian_roulette: bool = False  # path: Russian roulette after RR_DEPTH segments (settings.russian_roulette)
    record: bool = False  # ray recording for chosen pixels (warp_rt.debug)
    lens_distortion: bool = False  # the camera authors omni:lensdistortion:model (warp_rt.core.lens)
    lens_model: int = 0  # warp_rt.core.lens.LensModel of the camera (0: ideal pinhole)
    depth_of_field: bool = False  # thin lens: the camera's fStop > 0 (and not --no-dof)
    denoise_guides: bool = False  # accumulate the denoiser's albedo/normal guides (settings.denoise)
    timed: bool = False  # camera samples carry a time: the moving traversal is compiled (motion_blur or rolling_shutter)
    moving_lights: bool = False  # timed, and a UsdLux light moves: lights are posed at each sample's time (device.motion.light_at)
    # what the time is for (reported; one kernel serves both, so they are not part of the identity):
    motion_blur: bool = field(default=False, compare=False)  # moving objects/camera over an open shutter
    rolling_shutter: bool = field(default=False, compare=False)  # per-line exposure start, something moving
    aov_distance_to_image_plane: bool = False
    aov_distance_to_camera: bool = False
    aov_normals: bool = False
    aov_albedo: bool = False
    aov_position: bool = False
    aov_instance_id: bool = False
    aov_semantic_id: bool = False
    aov_occlusion: bool = False
    reasons: tuple[tuple[str, str], ...] = field(default=(), compare=False, hash=False)

    @property
    def any_aov(self) -> bool:
        return any(getattr(self, f"aov_{name}") for name in AOV_FLAGS)

    @property
    def secondary_rays(self) -> bool:
        """Whether any ray can spawn another (reflection or refraction): the loop is compiled."""
        return self.reflection or self.refraction

    def describe(self) -> list[str]:
        """Human-readable lines: each effect with on/off and the reason it is on."""
        why = dict(self.reasons)
        lines = [f"integrator {self.integrator}"]
        for f in fields(self):
            if f.type not in ("bool", bool) or f.name.startswith("aov_"):
                continue
            state = "on " if getattr(self, f.name) else "off"
            lines.append(f"{state} {f.name}" + (f": {why[f.name]}" if f.name in why else ""))
        aovs = [name for name in AOV_FLAGS if getattr(self, f"aov_{name}")]
        lines.append("AOVs: " + (", ".join(aovs) if aovs else "none"))
        return lines


AOV_FLAGS = (  # AOVs written from the pixel-centre hit (variance is the path integrator's own)
    "distance_to_image_plane",
    "distance_to_camera",
    "normals",
    "albedo",
    "position",
    "instance_id",
    "semantic_id",
    "occlusion",
)


#: Switches that are not effects of the scene: they choose how to sample or what to output, so turning
#: one on changes the image by design (integrator, sampler, Fresnel mode, camera model, time, recording, AOVs).
NOT_EFFECTS = frozenset({"integrator", "fresnel_schlick", "sampler_sobol", "russian_roulette", "record",
                         "lens_distortion", "lens_model", "depth_of_field", "denoise_guides", "timed", "motion_blur",
                         "rolling_shutter"})
#: Every effect switch: every other boolean field of Features (a new Feature is an effect unless named above).
EFFECTS = tuple(f.name for f in fields(Features) if f.type in (bool, "bool") and f.compare
                and f.name not in NOT_EFFECTS and not f.name.startswith("aov_"))
#: ``WARP_RT_ALL_EFFECTS_KERNEL=1``: every render compiles the general kernel of its Features
#: (:func:`general_kernel_features`; integrators.shell.camera_kernel, film.upload.allocate_film): one kernel
#: per integrator and non-effect switch instead of one per scene and AOV set; the same images to float
#: tolerance (tests/rendering/test_feature_kernels.py), slower per sample.  The test suite sets it (tests/conftest.py)
#: to compile fewer kernels.
ALL_EFFECTS_ENV = "WARP_RT_ALL_EFFECTS_KERNEL"


def all_effects(f: Features) -> Features:
    """``f`` with every effect switch on (the switches in NOT_EFFECTS and the AOVs kept): the general kernel."""
    return replace(f, **{name: True for name in EFFECTS})


def general_kernel_features(f: Features) -> Features:
    """The all-effects kernel of ``f`` that also writes every AOV (the film then holds every AOV buffer)."""
    return replace(all_effects(f), **{f"aov_{name}": True for name in AOV_FLAGS})


def general_kernels() -> bool:
    """Whether ``$WARP_RT_ALL_EFFECTS_KERNEL`` is ``1`` (renders use :func:`general_kernel_features`)."""
    return os.environ.get(ALL_EFFECTS_ENV, "").strip() == "1"


def specular_f0(mat: Material) -> tuple[float, float, float]:
    """UsdPreviewSurface normal-incidence reflectance (same rule as device bsdf.preview_f0: metallic and
    the result clamped to [0, 1], so out-of-range inputs select the kernel their clamped values need)."""
    if mat.use_specular_workflow:
        return tuple(min(max(float(c), 0.0), 1.0) for c in mat.specular_color)
    r = ((1.0 - mat.ior) / (1.0 + mat.ior)) ** 2
    m = min(max(float(mat.metallic), 0.0), 1.0)
    return tuple(min(max(r + (d - r) * m, 0.0), 1.0) for d in mat.diffuse_color)


def specular_f90(f0: tuple[float, float, float]) -> float:
    """Grazing reflectance: Filament's rule, so F0 = 0 means no specular at all (device preview_f90)."""
    return min(max(50.0 * 0.33 * sum(f0), 0.0), 1.0)


def max_specular(mat: Material) -> float:
    """The largest reflectance Schlick's curve reaches between F0 and F90."""
    f0 = specular_f0(mat)
    return max(max(f0), specular_f90(f0)) if max(f0) > 0.0 else 0.0


def used_materials(scene: Scene) -> list[Material]:
    """Materials some drawn triangle or shape uses (the default material only when one does)."""
    used: set[int] = set(int(m) for m in scene.shapes.material)
    drawn = set(int(p) for p in scene.instances.prototype)
    for index in drawn:
        tm = np.asarray(scene.prototypes[index].triangle_materials)
        if len(tm) and tm.min() == tm.max():  # one material (the usual mesh): 0.5 ms, not 25 ms, for 1M triangles
            used.add(int(tm[0]))
        else:
            used.update(int(m) for m in np.unique(tm))
    return [scene.materials[i] for i in sorted(used) if 0 <= i < len(scene.materials)]


def compute_features(scene: Scene, settings: RenderSettings) -> Features:
    """Derive the Features of a scene under settings, with a reason for each one on.

    A scene with ``default_light`` set counts the default light rig's lights (the renderer adds
    them once it knows the camera: ``warp_rt.core.default_light``).
    """
    from ..core.default_light import rig_for_features

    scene = rig_for_features(scene)
    reasons: dict[str, str] = {}
    materials = used_materials(scene)
    lights = [l for l in scene.lights if l.kind != LightKind.DOME]
    domes = [l for l in scene.lights if l.kind == LightKind.DOME]
    emissive = [m for m in materials if m.is_emissive]
    if lights:
        reasons["lights"] = f"{len(lights)} light(s), first {lights[0].path}"
    if domes:
        reasons["environment"] = f"DomeLight {domes[0].path}"
    if emissive:
        reasons["emission"] = f"emissive material {emissive[0].path}"
    shaped = [l for l in lights if l.shaping is not None]
    if shaped:
        reasons["light_shaping"] = f"ShapingAPI on {shaped[0].path}"
    textured = [m for m in materials if m.texture_inputs]
    lit_textures = [l for l in scene.lights if l.texture >= 0]
    if not emissive:
        emissive = [m for m in materials if m.textured("emissiveColor")]
        if emissive:
            reasons["emission"] = f"emissiveColor texture of {emissive[0].path}"
    on: dict[str, bool] = {"lights": bool(lights), "environment": bool(domes), "emission": bool(emissive)}
    if shaped:
        on["light_shaping"] = True
    portaled = [l for l in domes if l.portals]
    if portaled:
        on["dome_portals"] = True
        reasons["dome_portals"] = f"DomeLight {portaled[0].path} has {len(portaled[0].portals)} portal(s)"
    linked = [l for l in lights if l.unlit_instances or l.shadowless_instances]
    if linked:
        on["light_linking"] = True
        reasons["light_linking"] = f"collection:lightLink/shadowLink on {linked[0].path}"
    if textured or lit_textures:
        on["textures"] = True
        reasons["textures"] = (f"material {textured[0].path} reads {textured[0].texture_inputs[0].input} from a texture"
                               if textured else f"light {lit_textures[0].path} has a texture:file")
    cutouts = [m for m in textured if m.textured("opacity") and m.opacity_threshold > 0.0]
    if cutouts:
        on["alpha_cutouts"] = True
        reasons["alpha_cutouts"] = f"material {cutouts[0].path}: opacity texture with opacityThreshold"

    integrator = Integrator(settings.integrator)
    if integrator != Integrator.RAYCAST:
        # the path tracer samples the dome by next-event estimation too, so a dome alone casts shadows
        dome_shadows = bool(domes) and integrator == Integrator.PATH
        if settings.shadows and (lights or emissive or dome_shadows):
            on["shadows"] = True
            reasons["shadows"] = reasons.get("lights") or reasons.get("emission") or reasons["environment"]
            soft = [l for l in lights if _has_extent(l)]
            if soft:
                on["soft_shadows"] = True
                reasons["soft_shadows"] = f"area or angular light {soft[0].path}"
            elif emissive:
                on["soft_shadows"] = True
                reasons["soft_shadows"] = f"emissive mesh material {emissive[0].path}"
        _opaque_lobes(materials, on, reasons)
        specular = [m for m in materials if max_specular(m) > 0.0 or m.clearcoat > 0.0 or m.texture_inputs]
        if specular:
            on["specular"] = True
            reasons["specular"] = f"material {specular[0].path} has a specular lobe (F0 > 0)"
        if settings.reflection:
            shiny = [m for m in materials if m.roughness < 1.0 and max_specular(m) >= settings.min_weight]
            if shiny:
                on["reflection"] = True
                reasons["reflection"] = f"specular material {shiny[0].path} (F up to {max_specular(shiny[0]):.3g})"
                glossy = [m for m in shiny if m.roughness > 0.0]
                if settings.glossy and glossy:
                    on["glossy"] = True
                    reasons["glossy"] = f"material {glossy[0].path} has roughness {glossy[0].roughness:g}"
        if settings.refraction:
            clear = [m for m in materials if (m.opacity < 1.0 or m.textured("opacity")) and not _cut_out(m)]
            if clear:
                on["refraction"] = True
                reasons["refraction"] = f"material {clear[0].path} has opacity {clear[0].opacity:g}"
                on["fresnel_schlick"] = settings.fresnel == FresnelMode.SCHLICK
                _dielectric_lobes(clear, on, reasons)
    if integrator == Integrator.PATH:
        on["sampler_sobol"] = Sampler(settings.sampler) == Sampler.SOBOL
        if settings.russian_roulette:
            on["russian_roulette"] = True
            reasons["russian_roulette"] = "path: weak paths end early by throughput (--no-russian-roulette: never)"
    from .camera.features import camera_features

    camera_on, camera_reasons = camera_features(scene, settings)
    on.update(camera_on)
    reasons.update(camera_reasons)
    if settings.denoise:
        on["denoise_guides"] = True
        reasons["denoise_guides"] = "--denoise: albedo and normal guides for Open Image Denoise"
    from ..core.shutter import motion_features

    timed, timed_reasons = motion_features(scene, settings)
    on.update(timed)
    reasons.update(timed_reasons)
    if timed:
        on["timed"] = True
        reasons["timed"] = "; ".join(timed_reasons[k] for k in ("motion_blur", "rolling_shutter") if k in timed_reasons)
    aovs = set(settings.aovs)
    return Features(
        integrator=integrator.value,
        reasons=tuple(sorted(reasons.items())),
        **on,
        **{f"aov_{name}": name in aovs for name in AOV_FLAGS},
    )


def _has_extent(light) -> bool:
    from .lights.registry import has_extent

    return has_extent(light)


def _cut_out(mat: Material) -> bool:
    """opacityThreshold > 0 makes opacity a presence mask (UsdPreviewSurface): no transmission."""
    return mat.opacity_threshold > 0.0


def _dielectric_lobes(clear: list[Material], on: dict[str, bool], reasons: dict[str, str]) -> None:
    """The dielectric layer's optional lobes (warp_rt.rendering.bsdf.dielectric) the transmissive materials need."""
    from .bsdf.flags import MIRROR_ROUGHNESS

    rough = [m for m in clear if m.rough_transmission and not m.thin_walled
             and (m.roughness >= MIRROR_ROUGHNESS or m.textured("roughness"))]
    if rough:
        on["rough_transmission"] = True
        reasons["rough_transmission"] = f"transmissive material {rough[0].path} has roughness {rough[0].roughness:g}"
    thin = [m for m in clear if m.thin_walled]
    if thin:
        on["thin_walled"] = True
        reasons["thin_walled"] = f"material {thin[0].path} is thin-walled"
    tinted = [m for m in clear if min(m.transmission_color) < 1.0]
    if tinted:
        on["absorption"] = True
        how = (f"Beer-Lambert, depth {tinted[0].transmission_depth:g}" if tinted[0].transmission_depth > 0.0
               and not tinted[0].thin_walled else "tint at the surface")
        reasons["absorption"] = (f"material {tinted[0].path} has transmission_color "
                                 f"{tinted[0].transmission_color} ({how})")


def _opaque_lobes(materials: list[Material], on: dict[str, bool], reasons: dict[str, str]) -> None:
    """The opaque layer's optional lobes (warp_rt.rendering.bsdf.opaque) the used materials need (every integrator)."""
    sheen = [m for m in materials if m.sheen > 0.0 and max(m.sheen_color) > 0.0]
    if sheen:
        on["sheen"] = True
        reasons["sheen"] = f"material {sheen[0].path} has sheen {sheen[0].sheen:g}"
    coated = [m for m in materials if (m.clearcoat > 0.0 or m.textured("clearcoat"))
              and (min(m.coat_color) < 1.0 or abs(m.coat_ior - 1.5) > 1e-6)]
    if coated:
        on["coat_color"] = True
        reasons["coat_color"] = (f"material {coated[0].path}: coat_color {coated[0].coat_color}, "
                                 f"coat_IOR {coated[0].coat_ior:g}")
    rough = [m for m in materials if m.diffuse_roughness > 0.0]
    if rough:
        on["oren_nayar"] = True
        reasons["oren_nayar"] = f"material {rough[0].path} has diffuse_roughness {rough[0].diffuse_roughness:g}"
