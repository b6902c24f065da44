"""Text report of a loaded Scene (``warp-rt info``)."""

from __future__ import annotations

from collections import Counter

from ..rendering.features import compute_features
from ..core.scene import PRIMVAR_TEXTURE, LightKind, Scene, ShapeKind
from ..core.settings import Integrator, RenderSettings


def describe_scene(scene: Scene, integrator: Integrator | str = RenderSettings.integrator) -> str:
    """Metrics, cameras, lights, materials, geometry counts, the integrator's features and warnings."""
    time = "default" if scene.time != scene.time else f"{scene.time:g}"  # NaN = Usd.TimeCode.Default()
    lines = [f"stage: {scene.source}", f"time code: {time}"]
    m = scene.metrics
    lines.append(f"metersPerUnit: {m.meters_per_unit}  upAxis: {m.up_axis}")
    if scene.render_resolution:
        lines.append(f"RenderSettings resolution: {scene.render_resolution[0]}x{scene.render_resolution[1]}")
    lines.append(f"cameras ({len(scene.cameras)}):")
    for cam in scene.cameras:
        lines.append(f"  {cam.path}  {cam.projection.name.lower()} focalLength {cam.focal_length:g}"
                     + (f" fStop {cam.f_stop:g} focusDistance {cam.focus_distance:g}" if cam.f_stop > 0 else "")
                     + (f" exposure x{cam.exposure_scale:.4g}" if cam.exposure_scale != 1.0 else "")
                     + (f" lens {cam.lens.token}" if cam.lens is not None else ""))
    lines.append(f"lights ({len(scene.lights)}):")
    for light in scene.lights:
        rgb = ", ".join(f"{c:.4g}" for c in light.radiance)
        lines.append(f"  {light.path}  {LightKind(light.kind).name.lower()}  ({rgb})")
    lines.append(f"materials ({len(scene.materials)}, including the default):")
    for mat in scene.materials:
        lines.append(
            f"  {mat.path}  diffuse {tuple(round(c, 4) for c in mat.diffuse_color)}"
            f" metallic {mat.metallic:g} roughness {mat.roughness:g} opacity {mat.opacity:g}"
            + (f" emissive {tuple(round(c, 4) for c in mat.emissive_color)}" if mat.is_emissive else "")
            + "".join(f" {b.input}<-primvar {b.primvar}" for b in mat.texture_inputs if b.texture == PRIMVAR_TEXTURE)
            + f"  [{mat.model}]"
        )
        lines += [f"    {line}" for line in describe_material_mapping(mat)]
    lines.append(
        f"meshes: {len(scene.prototypes)} prototype(s), {scene.num_triangles} triangles stored, "
        f"{len(scene.instances)} placement(s), {scene.num_instanced_triangles} triangles rendered"
    )
    kinds = Counter(ShapeKind(int(k)).name.lower() for k in scene.shapes.kind)
    lines.append(
        "analytic shapes: " + (", ".join(f"{n} {k}" for k, n in sorted(kinds.items())) if kinds else "none")
    )
    subdivided = [(p.path, p.subdivision) for p in scene.prototypes if p.subdivision]
    if subdivided:
        lines.append(f"subdivision surfaces ({len(subdivided)}):")
        lines += [f"  {path}  {how}" for path, how in subdivided[:20]]
        if len(subdivided) > 20:
            lines.append(f"  ... and {len(subdivided) - 20} more")
    if scene.tessellated:
        lines.append(f"tessellated implicit shapes: {len(scene.tessellated)}: " + ", ".join(scene.tessellated[:5]))
    lines.append(f"instance ids: {len(scene.instance_paths)}  semantic labels: {len(scene.semantic_labels) - 1}")
    lo, hi = scene.bounds()
    lines.append(f"bounds: {tuple(round(float(x), 4) for x in lo)} .. {tuple(round(float(x), 4) for x in hi)}")
    lines += describe_textures(scene)
    settings = RenderSettings(integrator=Integrator(integrator)).validate()
    lines.append(f"features ({settings.integrator.value}, default settings otherwise):")
    lines += [f"  {line}" for line in compute_features(scene, settings).describe()]
    warnings = scene.warnings.summary()
    lines.append(f"skipped or approximated ({len(warnings)}):")
    lines += [f"  {line}" for line in warnings] or ["  nothing"]
    return "\n".join(lines)


def describe_material_mapping(mat) -> list[str]:
    """Inputs a material's model could not map, and mapped values the BSDF does not render yet."""
    from dataclasses import fields

    from ..core.scene import NOT_RENDERED, Material

    lines = []
    if mat.unmapped:
        lines.append("not mapped: " + "; ".join(mat.unmapped))
    defaults = {f.name: f.default for f in fields(Material)}
    # a lobe's colour / roughness / index matter only where the lobe is there
    off = set()
    if mat.sheen <= 0.0:
        off |= {"sheen_color", "sheen_roughness"}
    if mat.clearcoat <= 0.0 and not mat.textured("clearcoat"):
        off |= {"coat_color", "coat_ior"}
    if mat.opacity >= 1.0 and not mat.textured("opacity"):
        off |= {"thin_walled", "transmission_color", "transmission_depth"}
    pending = [name for name in NOT_RENDERED if name not in off and getattr(mat, name) != defaults[name]]
    if pending:
        shown = ", ".join(f"{n} {_short(getattr(mat, n))}" for n in pending)
        lines.append(f"mapped, not rendered yet: {shown}")
    return lines


def _short(value) -> str:
    if isinstance(value, tuple):
        return "(" + ", ".join(f"{v:.4g}" for v in value) + ")"
    return f"{value:.4g}" if isinstance(value, float) else str(value)


#: Warning reasons that name a texture that could not be read (see warp_rt.usd.textures).
TEXTURE_FAILURE_PREFIX = "texture file cannot be read"


def describe_textures(scene: Scene) -> list[str]:
    """Decoded textures (size, channels, colour space, users), device atlas memory, and load failures."""
    from ..rendering.materials.texture_atlas import atlas_bytes

    users: dict[int, list[str]] = {}
    for mat in scene.materials:
        for b in mat.texture_inputs:
            if b.texture >= 0:
                users.setdefault(b.texture, []).append(b.input)
    for light in scene.lights:
        if light.texture >= 0:
            users.setdefault(light.texture, []).append(f"{LightKind(light.kind).name.lower()} light")
    mib = atlas_bytes(scene.textures) / 2**20
    lines = [f"textures ({len(scene.textures)}, device texture array {mib:.2f} MiB with mip levels):"]
    for i, tex in enumerate(scene.textures):
        used = sorted(set(users.get(i, [])))
        lines.append(f"  {tex.path}  {tex.width}x{tex.height} {tex.channels} ch {tex.source_bits}-bit"
                     f"  {tex.color_space}" + (f"  ({', '.join(used)})" if used else ""))
    failures = [(reason, paths) for reason, paths in sorted(scene.warnings.entries.items())
                if reason.startswith(TEXTURE_FAILURE_PREFIX)]
    lines.append(f"texture failures ({sum(len(p) for _, p in failures)}):")
    for reason, paths in failures:
        detail = reason.removeprefix(TEXTURE_FAILURE_PREFIX).removeprefix(" (fallback used):").strip()
        lines += [f"  {prim}: {detail}" for prim in paths]
    if not failures:
        lines.append("  none")
    return lines
