"""Material lookup at a hit: the one place where a surface's UsdPreviewSurface inputs are resolved.

Integrators call ``surface_material(scene, s)`` rather than indexing the material
table, so that texture lookups (and normal maps, which change ``s.ns``) slot in
here without touching any integrator.
"""

from __future__ import annotations

import warp as wp

from .types import MaterialData, SceneData, Surface


@wp.func
def surface_material(scene: SceneData, s: Surface) -> MaterialData:
    """The material inputs at surface point s (constants for now)."""
    return scene.materials[s.material]
