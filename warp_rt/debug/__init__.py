"""Ray path debugging: record the rays of chosen pixels and look at them with the scene in 3D.

    from warp_rt import load_stage, RenderSettings
    from warp_rt.debug import trace_pixels, show, save_vtm

    scene = load_stage("stages/mirror_glass.usda")
    records = trace_pixels(scene, [(80, 60)], RenderSettings(width=160, height=120, integrator="whitted"))
    show(records, scene)                 # a window, a notebook cell, or off screen
    save_vtm("rays.vtm", records, scene)  # for ParaView

pyvista is imported on first use (by ``show`` and ``save_vtm``).
"""

from __future__ import annotations

from .trace import SEGMENT_KINDS, RayRecords, sample_pixels, summary_table, trace_pixels
from .view import show
from .vtk_io import KIND_COLORS, save_vtm

__all__ = ["KIND_COLORS", "SEGMENT_KINDS", "RayRecords", "sample_pixels", "save_vtm", "show", "summary_table",
           "trace_pixels"]
