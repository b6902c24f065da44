"""Features: what a scene and its settings call for, and why.

A frozen value computed once per render.  Kernel factories compile code only for
the features that are on (``if wp.static(features.x):``) and kernels are cached
by this value, so a simple scene never pays for effects it does not use.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .scene import LightKind, Scene
from .settings import RenderSettings


@dataclass(frozen=True)
class Features:
    """Switches that select kernel code.  ``reasons`` is not part of the identity."""

    lights: bool = False  # any light other than a DomeLight
    environment: bool = False  # a DomeLight (background radiance)
    emission: bool = False  # any emissive material
    aov_distance_to_image_plane: bool = False
    aov_distance_to_camera: bool = False
    aov_normals: bool = False
    aov_albedo: bool = False
    aov_position: bool = False
    aov_instance_id: bool = False
    aov_semantic_id: bool = False
    reasons: tuple[tuple[str, str], ...] = field(default=(), compare=False, hash=False)

    @property
    def any_aov(self) -> bool:
        return any(getattr(self, f"aov_{name}") for name in AOV_FLAGS)

    def describe(self) -> list[str]:
        """Human-readable lines: each feature that is on, with the reason."""
        why = dict(self.reasons)
        lines = []
        for name in ("lights", "environment", "emission"):
            state = "on " if getattr(self, name) else "off"
            lines.append(f"{state} {name}" + (f": {why[name]}" if name in why else ""))
        aovs = [name for name in AOV_FLAGS if getattr(self, f"aov_{name}")]
        lines.append("AOVs: " + (", ".join(aovs) if aovs else "none"))
        return lines


AOV_FLAGS = (
    "distance_to_image_plane",
    "distance_to_camera",
    "normals",
    "albedo",
    "position",
    "instance_id",
    "semantic_id",
)


def compute_features(scene: Scene, settings: RenderSettings) -> Features:
    """Derive the Features of a scene under settings, with a reason for each one on."""
    reasons: list[tuple[str, str]] = []
    lights = [l for l in scene.lights if l.kind != LightKind.DOME]
    domes = [l for l in scene.lights if l.kind == LightKind.DOME]
    if lights:
        reasons.append(("lights", f"{len(lights)} light(s), first {lights[0].path}"))
    if domes:
        reasons.append(("environment", f"DomeLight {domes[0].path}"))
    emissive = [m for m in scene.materials if m.is_emissive]
    if emissive:
        reasons.append(("emission", f"emissive material {emissive[0].path}"))
    aovs = set(settings.aovs)
    return Features(
        lights=bool(lights),
        environment=bool(domes),
        emission=bool(emissive),
        reasons=tuple(reasons),
        **{f"aov_{name}": name in aovs for name in AOV_FLAGS},
    )
