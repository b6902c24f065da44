"""The UsdPreviewSurface inputs warp_rt reads: their Material fields, kinds and valid ranges (one table for
authored constants, textures and primvars alike)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class InputSpec:
    """One UsdPreviewSurface input: Material field, kind, valid range."""

    name: str  # USD input name
    field: str  # scene.Material attribute
    kind: str  # "color", "float" or "int"
    lo: float
    hi: float


INPUTS: tuple[InputSpec, ...] = (
    InputSpec("diffuseColor", "diffuse_color", "color", 0.0, 1.0),
    InputSpec("emissiveColor", "emissive_color", "color", 0.0, math.inf),
    InputSpec("useSpecularWorkflow", "use_specular_workflow", "int", 0, 1),
    InputSpec("specularColor", "specular_color", "color", 0.0, 1.0),
    InputSpec("metallic", "metallic", "float", 0.0, 1.0),
    InputSpec("roughness", "roughness", "float", 0.0, 1.0),
    InputSpec("clearcoat", "clearcoat", "float", 0.0, 1.0),
    InputSpec("clearcoatRoughness", "clearcoat_roughness", "float", 0.0, 1.0),
    InputSpec("opacity", "opacity", "float", 0.0, 1.0),
    InputSpec("opacityThreshold", "opacity_threshold", "float", 0.0, 1.0),
    InputSpec("ior", "ior", "float", 1.0, math.inf),
    InputSpec("occlusion", "occlusion", "float", 0.0, 1.0),
)
