"""Cast arbitrary rays against a triangle mesh through warp_rt's traversal (for benchmarks).

The rays go through the renderer's scene query (accel.device.query: a single mesh's wide BVH on the CPU,
else the top-level ``wp.Bvh`` over objects and ``wp.mesh_query_ray``), launched over ranges of rays by the
renderer's launcher (``warp_rt.rendering.parallel.launch_ranges``); on a single mesh with a wide BVH four
consecutive coherent rays go through it as one packet (PACKETS, accel.device.wide_packet).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .device import init_warp
from .accel.device.cast import cast_kernel, make_cast_packet_kernel
from .parallel import launch_ranges
from ..core.scene import AnalyticShapes, Instances, Material, MeshPrototype, Scene, StageMetrics, WarningLog
from .device_scene import DeviceScene, build_device_scene

#: Rays per launch in the CPU thread pool (warp_rt.rendering.parallel.launch_ranges): between MIN_RAYS_PER_CHUNK
#: (launch overhead ~20 us stays negligible) and RAYS_PER_CHUNK.
RAYS_PER_CHUNK = 65536
MIN_RAYS_PER_CHUNK = 4096
#: Whether a single mesh with a wide BVH (CPU) is cast four consecutive rays at a time (accel.device.wide_packet,
#: cast_packet_kernel): the same t; the same triangle but in ties at shared edges and vertices.
PACKETS = True


def mesh_scene(points: np.ndarray, triangles: np.ndarray) -> Scene:
    """A Scene holding one mesh placed at the identity."""
    tris = np.ascontiguousarray(triangles, np.int32)
    proto = MeshPrototype("/Mesh", np.ascontiguousarray(points, np.float32), tris, None, np.zeros(len(tris), np.int32))
    inst = Instances(np.zeros(1, np.int32), np.eye(4)[None], np.ones(1, np.uint32), np.zeros(1, np.uint32))
    return Scene(
        "<mesh>", 0.0, StageMetrics(1.0, "Y"), (Material(),), (proto,), inst, AnalyticShapes.empty(), (), (), ("",),
        {1: ("/Mesh", -1)}, WarningLog(),
    )


def build_mesh(points: np.ndarray, triangles: np.ndarray, device: str | None = None) -> DeviceScene:
    """Upload a mesh (builds its BVH and the one-object top level) to ``device`` (None: ``$WARP_RT_DEVICE``, else cpu)."""
    from ..core.settings import default_device

    device = device or default_device()
    init_warp()
    return build_device_scene(mesh_scene(points, triangles), device)


def cast_rays_prebuilt(
    handle: DeviceScene, origins: np.ndarray, dirs: np.ndarray, threads: int | None = None
) -> dict[str, np.ndarray]:
    """Closest hits of rays [N, 3] (float32): t [N] (inf on miss), prim [N], normal [N, 3]."""
    device = handle.device
    n = len(origins)
    # on the CPU the kernels read the caller's float32 arrays in place (copy=False); t and prim are written for
    # every ray, the normal only on a hit (zero elsewhere)
    copy = not str(device).startswith("cpu")
    o = wp.array(np.ascontiguousarray(origins, np.float32), dtype=wp.vec3, device=device, copy=copy)
    d = wp.array(np.ascontiguousarray(dirs, np.float32), dtype=wp.vec3, device=device, copy=copy)
    t = wp.empty(n, dtype=float, device=device)
    prim = wp.empty(n, dtype=int, device=device)
    normal = wp.zeros(n, dtype=wp.vec3, device=device)

    from .compile_notice import load_kernels

    scenes = handle.data_array()
    geom = handle.data.geom
    if PACKETS and geom.single_mesh != 0 and geom.wide_on != 0 and str(device).startswith("cpu"):
        from .accel import wide_bvh

        kernel = make_cast_packet_kernel(bool(wide_bvh.PACKET16))  # read at each call: a bench switches it
        load_kernels([kernel], device, "ray casting")
        launch_ranges(kernel, (n + 3) // 4, lambda start: [scenes, start, o, d, t, prim, normal], device,
                      threads, MIN_RAYS_PER_CHUNK // 4, RAYS_PER_CHUNK // 4)
    else:
        load_kernels([cast_kernel], device, "ray casting")
        launch_ranges(cast_kernel, n, lambda start: [scenes, start, o, d, t, prim, normal], device, threads,
                      MIN_RAYS_PER_CHUNK, RAYS_PER_CHUNK)
    return {"t": t.numpy(), "prim": prim.numpy(), "normal": normal.numpy()}


def cast_rays(points, triangles, origins, dirs, threads: int | None = None) -> dict[str, np.ndarray]:
    """Build and cast in one call."""
    return cast_rays_prebuilt(build_mesh(points, triangles), origins, dirs, threads)
