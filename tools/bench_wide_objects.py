#!/usr/bin/env python
"""Issue 31/28: per-object wide BVHs in the two-level traversal against ``wp.mesh_query_ray`` (instancing, live).

A 6 x 6 grid of instances (moved, rotated, scaled) of bench's bumpy sphere at ``--triangles`` sizes, uploaded
without the flat mesh (as warp_rt.live does), so every ray goes through the top-level loop and the per-object
test.  Camera rays (``--side`` squared) through the scene query's closest hit and any hit, with
``geom.proto_wide_on`` as uploaded (the prototype's wide BVH) and zeroed (``wp.mesh_query_ray``) interleaved in
one process on the same device scene; every ray's object, triangle and t are compared.  Prints ns per ray and
the ratio mesh_query_ray / wide (> 1: the wide BVH is faster): where WIDE_OBJECT_MIN_TRIANGLES should sit.
``--triangles 2`` is a quad and ``12`` a box (a live scene's ground and moving boxes) instead of the sphere.

Usage::

    taskset -c 0 python tools/bench_wide_objects.py --triangles 24 60 112 480 4900 --side 192 --repeats 5
    taskset -c 0 python tools/bench_wide_objects.py --triangles 2 12 24 --side 192 --repeats 7
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np
import warp as wp

import harness
from harness import bumpy_sphere
from harness.stages import instances_scene, mesh_prototype, pinhole_rays

from warp_rt.rendering.accel.device.query import STATIC_QUERY
from warp_rt.rendering.device.types import SceneData


@wp.kernel(enable_backward=False)
def _closest(scenes: wp.array(dtype=SceneData), o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
             t: wp.array(dtype=float), face: wp.array(dtype=int), obj: wp.array(dtype=int)):
    i = wp.tid()
    h = STATIC_QUERY.intersect(scenes[0], o[i], d[i], 1.0e30, 0.0)
    t[i] = h.t
    face[i] = h.face
    obj[i] = h.obj


@wp.kernel(enable_backward=False)
def _any(scenes: wp.array(dtype=SceneData), o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
         hit: wp.array(dtype=int)):
    i = wp.tid()
    hit[i] = int(STATIC_QUERY.occluded(scenes[0], o[i], d[i], 1.0e30, 0.0, -1))


def small_mesh(triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """A unit quad (2 triangles: a live scene's ground), a unit box (12: its moving boxes), else the bumpy sphere."""
    if triangles == 2:
        p = np.array([[-0.5, -0.5, 0.0], [0.5, -0.5, 0.0], [0.5, 0.5, 0.0], [-0.5, 0.5, 0.0]], np.float32)
        return p, np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    if triangles == 12:
        p = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], np.float32)
        quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        return p, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], np.int32)
    return bumpy_sphere(triangles)


def grid_scene(triangles: int):
    p, t = small_mesh(triangles)
    rng = np.random.default_rng(5)
    placements = []
    for k in range(36):
        q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        m = np.eye(4)
        m[:3, :3] = q * rng.uniform(0.25, 0.4, 3)  # rotated, scaled per axis (column vectors, as harness.translate)
        m[:3, 3] = ((k % 6) - 2.5) * 0.8, ((k // 6) - 2.5) * 0.8, rng.uniform(-0.5, 0.5)
        placements.append((0, m))
    return instances_scene([mesh_prototype("/Ball", p, t)], placements), len(t)


def run(triangles: int, side: int, repeats: int) -> None:
    from warp_rt.rendering.device_scene import build_device_scene

    scene, n_tri = grid_scene(triangles)
    dev = build_device_scene(scene, "cpu", flat=False)
    g = dev.data.geom
    built = g.proto_wide_on
    off = wp.zeros(built.shape[0], dtype=int)
    o, d = pinhole_rays(side, side, eye_distance=8.0, vertical_fov_deg=35.0)
    n = len(o)
    o, d = wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3)
    out = {v: (wp.zeros(n, dtype=float), wp.zeros(n, dtype=int), wp.zeros(n, dtype=int), wp.zeros(n, dtype=int))
           for v in ("warp", "wide")}
    times = {(v, k): [] for v in out for k in ("closest", "any")}
    arr = None
    for _ in range(repeats + 1):  # the first round compiles and warms up
        for v in ("warp", "wide"):
            g.proto_wide_on = built if v == "wide" else off
            arr = dev.data_array()
            r = out[v]
            t0 = time.perf_counter()
            wp.launch(_closest, dim=n, inputs=[arr, o, d, r[0], r[1], r[2]])
            wp.synchronize()
            t1 = time.perf_counter()
            wp.launch(_any, dim=n, inputs=[arr, o, d, r[3]])
            wp.synchronize()
            t2 = time.perf_counter()
            times[(v, "closest")].append(t1 - t0)
            times[(v, "any")].append(t2 - t1)
    g.proto_wide_on = built
    a, b = [[x.numpy() for x in out[v]] for v in ("warp", "wide")]
    hit = a[2] >= 0
    same_t = np.array_equal(a[0][hit], b[0][hit]) and np.array_equal(a[2], b[2]) and np.array_equal(a[3], b[3])
    ties = int((hit & (a[1] != b[1])).sum())
    wide_on = bool(built.numpy()[0])
    row = [f"{n_tri:7d} tris x 36, {n} rays ({hit.mean():.0%} hit), wide built: {wide_on};"]
    for k in ("closest", "any"):
        w, x = (statistics.median(times[(v, k)][1:]) / n * 1e9 for v in ("warp", "wide"))
        row.append(f"{k}: mesh_query_ray {w:7.1f} ns/ray, wide {x:7.1f} ns/ray, ratio {w / x:5.2f};")
    row.append(f"same obj/t/any-hit: {same_t}, tie triangles: {ties}")
    print(" ".join(row))


def main(argv=None) -> int:
    ap = harness.arg_parser(__doc__, repeats=5)
    ap.add_argument("--triangles", type=int, nargs="*", default=[24, 60, 112, 480, 4900])
    ap.add_argument("--side", type=int, default=192)
    args = harness.apply_quick(ap.parse_args(argv), triangles=[24, 480], side=48)
    wp.config.quiet = True
    wp.init()
    import warp_rt.rendering.accel.wide_bvh as wb

    wb.WIDE_OBJECT_MIN_TRIANGLES = 1  # build every prototype's, to time both sides of the threshold
    print(f"{harness.load_line()}; warp {wp.__version__}")
    for tri in args.triangles:
        run(tri, args.side, args.repeats)
    return harness.finish(args, {"triangles": args.triangles, "side": args.side})


if __name__ == "__main__":
    sys.exit(main())
