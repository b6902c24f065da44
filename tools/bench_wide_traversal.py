#!/usr/bin/env python
"""Issue 31: the wide-BVH traversal's variants against Embree and each other, per core, in one process.

bench_raycast's scene (a displaced UV sphere of ``--triangles`` triangles, a pinhole camera of
``--side`` squared rays through the pixel centres) and, with ``--inside``, rays from random points
inside the sphere's box in random directions (incoherent, as path bounces).  The variants run in
turn (A, B, C, ...; harness.interleaved) and are timed in CPU seconds of this process
(``time.process_time``): on this project's shared 2-core machine the wall clock mostly measures
the other agents, the CPU clock what the traversal costs one core.  Medians over ``--repeats``.

Rows:

* ``embree`` -- embreex ``EmbreeScene.run`` (one thread, its own BVH): the peer of every ratio.
* ``cast_rays`` -- warp_rt's ``cast_rays_prebuilt(threads=1)``: what tools/bench_raycast.py times
  (four consecutive rays a packet on a single mesh with a wide BVH, raycast_api.PACKETS).
* ``cast_rays, 4-lane packets`` -- the same with accel.wide_bvh.PACKET16 off (packet_traverse: the packet's
  rays one by one against a node's four boxes, one triangle at a time against the four rays).
* ``cast_rays, one ray a thread`` -- the same with PACKETS off (cast_kernel: the scene query per ray).
* ``wide warp`` -- the 4-wide query in Warp's language (device.wide_bvh.make_wide_query, native_slab
  False): the traversal as lever 1 left it.
* ``wide nslab`` -- the same with the child boxes tested by native packed code (slab4).
* ``wide native`` -- the whole traversal in native code (make_native_query): what the scene query uses.
* ``wide packet 2x2`` -- lever 2: the camera rays in 2x2 blocks, each block traversed together
  (accel.device.wide_packet.packet_traverse).
* ``wide packet 4x1`` -- four consecutive rays as one packet (a row of four pixels for camera rays; any four
  rays for the others).
* ``wide packet16 4x1`` -- the same on sixteen lanes (packet_traverse16: the four rays against a node's
  boxes at once, against a leaf's block of four triangles at once).
* ``mesh_query_ray`` -- Warp's binary BVH (the reference).

Every wide variant's t (bit for bit) and triangle are checked against ``wide warp``'s.

Usage::

    python tools/bench_wide_traversal.py                                  # 1M triangles, 1024^2 camera rays
    python tools/bench_wide_traversal.py --triangles 20000 --side 512 --inside --repeats 5
"""

from __future__ import annotations

import sys
import time

import harness
import numpy as np
import warp as wp
from harness import Report, bumpy_sphere

from warp_rt.rendering.accel.device.wide_bvh import make_native_query, make_wide_query
from warp_rt.rendering.accel.device.wide_packet import packet16_rays_kernel, packet_camera_kernel, packet_rays_kernel
from warp_rt.rendering.device.types import WideMesh




def _kernels():
    """{name: (kernel, argument kind)} of the direct traversal variants (kernels over the wide mesh)."""

    def kernel_of(query):
        @wp.kernel(enable_backward=False, module="unique")
        def k(m: WideMesh, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t: wp.array(dtype=float),
              f: wp.array(dtype=int)):
            i = wp.tid()
            h = query(m, o[i], d[i], 1.0e30)
            t[i] = wp.where(h.result, h.t, -1.0)
            f[i] = h.face

        return k

    @wp.kernel(enable_backward=False, module="unique")
    def ref(mesh: wp.uint64, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t: wp.array(dtype=float),
            f: wp.array(dtype=int)):
        i = wp.tid()
        q = wp.mesh_query_ray(mesh, o[i], d[i], 1.0e30)
        t[i] = wp.where(q.result, q.t, -1.0)
        f[i] = wp.where(q.result, q.face, -1)

    return {"wide warp": (kernel_of(make_wide_query(False, False)), "wide"),
            "wide nslab": (kernel_of(make_wide_query(False, True)), "wide"),
            "wide native": (kernel_of(make_native_query(False)), "wide"),
            "mesh_query_ray": (ref, "mesh")}


def bench(points: np.ndarray, tris: np.ndarray, o: np.ndarray, d: np.ndarray, label: str, repeats: int,
          embree: bool = True, side: int = 0) -> dict:
    """Time every variant on the rays (o, d) [N, 3]; print the table and the hit checks."""
    from warp_rt.rendering.raycast_api import build_mesh, cast_rays_prebuilt

    n = len(o)
    handle = build_mesh(points, tris, "cpu")
    wide = wide_struct_of(handle)
    mesh_id = handle.data.geom.proto_mesh.numpy()[0]
    oa, da = wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3)
    variants, outs = {}, {}
    if embree:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        scene = rtcore_scene.EmbreeScene()
        TriangleMesh(scene, points, tris)
        scene.run(o[:1], d[:1])  # commits (builds) the scene
        variants["embree"] = lambda: scene.run(o, d, output=1)
    variants["cast_rays"] = lambda: cast_rays_prebuilt(handle, o, d, 1)
    variants["cast_rays, 4-lane packets"] = lambda: four_lane_cast(handle, o, d)
    variants["cast_rays, one ray a thread"] = lambda: single_ray_cast(handle, o, d)
    if side:
        outs["wide packet 2x2"] = (wp.zeros(n, dtype=float), wp.zeros(n, dtype=int))
        variants["wide packet 2x2"] = lambda: wp.launch(packet_camera_kernel, dim=n // 4,
                                                        inputs=[wide, oa, da, *outs["wide packet 2x2"], side])
    outs["wide packet 4x1"] = (wp.zeros(n, dtype=float), wp.zeros(n, dtype=int))
    variants["wide packet 4x1"] = lambda: wp.launch(packet_rays_kernel, dim=(n + 3) // 4,
                                                    inputs=[wide, oa, da, *outs["wide packet 4x1"]])
    outs["wide packet16 4x1"] = (wp.zeros(n, dtype=float), wp.zeros(n, dtype=int))
    variants["wide packet16 4x1"] = lambda: wp.launch(packet16_rays_kernel, dim=(n + 3) // 4,
                                                      inputs=[wide, oa, da, *outs["wide packet16 4x1"]])
    for name, (kern, kind) in _kernels().items():
        outs[name] = (wp.zeros(n, dtype=float), wp.zeros(n, dtype=int))
        arg = wide if kind == "wide" else wp.uint64(int(mesh_id))
        variants[name] = (lambda k=kern, a=arg, out=outs[name]: wp.launch(k, dim=n, inputs=[a, oa, da, *out]))
    timings = harness.interleaved(variants, repeats, warmup=1, clock=time.process_time, sync=wp.synchronize)
    rep = Report(f"{label}: {n:,} rays, CPU seconds per trace (one core), ratio = embree / row", kind="speedup")
    for name, t in timings.items():
        rep.add(name, t, ns_per_ray=round(t.median / n * 1e9, 1), mrays_per_s=round(n / t.median / 1e6, 3))
    rep.print()
    t_ref, f_ref = (a.numpy() for a in outs["wide warp"])
    for name in outs:
        t_v, f_v = (a.numpy() for a in outs[name])
        same_t = (t_v.view(np.uint32) == t_ref.view(np.uint32)).mean()
        print(f"  {name}: t bit-identical to wide warp on {same_t:.4%} of rays, same triangle on "
              f"{(f_v == f_ref).mean():.4%}")
    cast = timings["cast_rays"].result
    single = timings["cast_rays, one ray a thread"].result
    print(f"  cast_rays (packets) vs one ray a thread: t bit-identical on "
          f"{(cast['t'].view(np.uint32) == single['t'].view(np.uint32)).mean():.4%}, same triangle on "
          f"{(cast['prim'] == single['prim']).mean():.4%}")
    if embree:
        res = timings["embree"].result
        hit_e = res["primID"] != -1
        print(f"  cast_rays vs embree: hit/miss agree on {(np.isfinite(cast['t']) == hit_e).mean():.4%}, "
              f"same primitive on {(cast['prim'][hit_e] == res['primID'][hit_e]).mean():.4%} of embree's hits")
    return rep.as_dict()


def single_ray_cast(handle, o: np.ndarray, d: np.ndarray) -> dict:
    """cast_rays_prebuilt (one thread) with its packets off: cast_kernel, one ray per thread."""
    from warp_rt.rendering import raycast_api

    raycast_api.PACKETS = False
    try:
        return raycast_api.cast_rays_prebuilt(handle, o, d, 1)
    finally:
        raycast_api.PACKETS = True


def four_lane_cast(handle, o: np.ndarray, d: np.ndarray) -> dict:
    """cast_rays_prebuilt (one thread) with its packets traversed ray by ray on four lanes (PACKET16 off)."""
    from warp_rt.rendering import raycast_api
    from warp_rt.rendering.accel import wide_bvh

    was, wide_bvh.PACKET16 = wide_bvh.PACKET16, False
    try:
        return raycast_api.cast_rays_prebuilt(handle, o, d, 1)
    finally:
        wide_bvh.PACKET16 = was


def wide_struct_of(handle):
    """The WideMesh struct the device scene traces (its single-mesh fast path)."""
    if not handle.data.geom.wide_on:
        raise SystemExit("no wide BVH built for the mesh (WARP_RT_WIDE_BVH=0?)")
    return handle.data.geom.wide


def inside_rays(points: np.ndarray, n: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Rays from random points in the middle of the mesh's box, in random directions (unit)."""
    lo, hi = points.min(0), points.max(0)
    rng = np.random.default_rng(seed)
    o = (lo + (hi - lo) * rng.uniform(0.2, 0.8, (n, 3))).astype(np.float32)
    d = rng.normal(size=(n, 3)).astype(np.float32)
    return o, (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)


def main(argv=None) -> int:
    ap = harness.arg_parser(__doc__, repeats=5)
    ap.add_argument("--triangles", type=int, default=1_000_000)
    ap.add_argument("--side", type=int, default=1024, help="camera rays per side (default 1024)")
    ap.add_argument("--inside", action="store_true", help="also rays from inside in random directions")
    ap.add_argument("--no-embree", action="store_true")
    args = harness.apply_quick(ap.parse_args(argv), triangles=2000, side=32)
    wp.config.quiet = True
    wp.init()
    print(f"{harness.load_line()}; warp {wp.__version__}")
    points, tris = bumpy_sphere(args.triangles)
    out = {}
    o, d = harness.pinhole_rays(args.side, args.side, 3.0, 30.0)
    out["camera"] = bench(points, tris, o, d, f"sphere {len(tris):,} triangles, camera {args.side}^2", args.repeats,
                          not args.no_embree, args.side if args.side % 2 == 0 else 0)
    if args.inside:
        o, d = inside_rays(points, args.side * args.side)
        out["inside"] = bench(points, tris, o, d, f"sphere {len(tris):,} triangles, rays from inside", args.repeats,
                              not args.no_embree)
    return harness.finish(args, out)


if __name__ == "__main__":
    sys.exit(main())
