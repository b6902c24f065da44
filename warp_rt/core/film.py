"""Film: the resolved image and AOVs of one render, as numpy arrays.

Writers (``warp_rt.output.exr.write_exr``, ``warp_rt.output.png.write_png``) know only this class; it knows no writer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(eq=False)
class Film:
    """A finished render.

    Attributes:
        beauty: [H, W, 4] float32 linear RGBA (A = 1 where geometry is hit, 0 else).
        aovs: name -> array: float AOVs are [H, W] (one channel) or [H, W, C] float32;
            ``instance_id`` / ``semantic_id`` are [H, W] uint32.  Channel names per
            AOV are in ``warp_rt.core.settings.AOV_CHANNELS``.  Distances are +inf where
            nothing is hit.
        metadata: str -> str/float/array, written to the EXR header (camera matrices,
            stage path, settings, version).
        instance_map: instance id -> {"prim": path, "index": instance index or -1}.
        semantic_map: semantic id -> label.
    """

    beauty: np.ndarray
    aovs: dict[str, np.ndarray] = field(default_factory=dict)
    metadata: dict[str, object] = field(default_factory=dict)
    instance_map: dict[int, dict] = field(default_factory=dict)
    semantic_map: dict[int, str] = field(default_factory=dict)
    isp: np.ndarray | None = None  # [H, W, 3] uint8 sRGB from the sensor + ISP (warp_rt.sensors), when asked for
    rays: list | None = None  # recorded ray segments per pixel (warp_rt.debug), when asked for
    plan: object = None  # the RenderPlan it was rendered from (warp_rt.rendering.plan): camera, model, Features

    @property
    def height(self) -> int:
        return int(self.beauty.shape[0])

    @property
    def width(self) -> int:
        return int(self.beauty.shape[1])
