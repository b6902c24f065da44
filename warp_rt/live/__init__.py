"""Live scenes: sensors inside a simulation loop, many environments over one upload.

API::

    from warp_rt.live import LiveScene
    live = LiveScene.open("stage.usda", envs=16, env_spacing=(10.0, 0.0, 0.0))
    live.set_transform("/World/Ball", m)          # 4x4 local-to-world, USD's row-vector convention, env 0
    live.set_transforms("/World/Ball", ms)        # [envs, 4, 4] numpy, or a wp.array of wp.transform / wp.mat44
    lidar = live.lidar("/World/Lidar", LidarSettings(preset="velodyne_vlp16", noise=False))
    points = lidar.scan(env=0)
    cam = live.camera("/World/Camera", RenderSettings(width=320, height=240, integrator="raycast"))
    film = cam.capture(env=0)
    films = cam.capture_all()                     # every env in one camera launch
    depth = live.camera("/World/Camera", settings, beauty=False)   # AOVs only (depth captures' fast path)
    radar = live.radar("/World/Radar", RadarSettings(preset="ti_awr1843", noise=False))
    detections = radar.scan(env=0)                # Doppler from the motion since env 0's previous scan

An update rewrites the moved object rows on the device and refits the env's top-level BVH (no mesh
rebuild, no re-upload of materials or textures); see docs/live.md.
"""

from __future__ import annotations

from .scene import LiveScene

__all__ = ["LiveScene"]
