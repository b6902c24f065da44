"""The physical camera on the host side: exposure, lens projections and distortion, thin lens.

Nothing here imports pxr or Warp at module import time; the device half of the lens math
lives in ``warp_rt.rendering.camera.device.lens`` (called from ``warp_rt.rendering.camera.device.camera``).
"""
