#!/usr/bin/env python
"""Issue 31 lever 1: the 4-wide BVH (accel.wide_bvh) against ``wp.mesh_query_ray`` on the same padded triangles.

Meshes: the Cornell box flattened to world space (36 triangles, the flat mesh the renderer builds for it),
and bench_raycast's bumpy sphere at ``--triangles`` sizes.  Rays: the bench_raycast pinhole camera
(``--side`` squared, coherent) and rays from random points inside the mesh's box in random directions
(incoherent, as path bounces).  One thread (pin the process with ``taskset -c 0``), the two traversals
interleaved, medians over ``--repeats``; every ray's face and t are compared.  Prints ns per ray and the
ratio reference / wide (> 1: the wide BVH is faster).

Usage::

    taskset -c 0 python tools/bench_wide_bvh.py --triangles 20000 300000 --side 256 --repeats 5
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np
import warp as wp

import harness
from bench_raycast import make_rays
from harness import bumpy_sphere as make_mesh

from warp_rt.rendering.accel.device.wide_bvh import WideMesh, wide_any_hit, wide_closest_hit
from warp_rt.rendering.accel.padded_mesh import make_padded_mesh
from warp_rt.rendering.accel.wide_bvh import build_wide_bvh
from warp_rt.rendering.accel.wide_bvh import wide_struct as wide_bvh_struct


@wp.kernel(enable_backward=False)
def wide_kernel(m: WideMesh, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t: wp.array(dtype=float),
                f: wp.array(dtype=int)):
    i = wp.tid()
    h = wide_closest_hit(m, o[i], d[i], 1.0e30)
    t[i] = wp.where(h.result, h.t, -1.0)
    f[i] = h.face


@wp.kernel(enable_backward=False)
def ref_kernel(mesh: wp.uint64, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t: wp.array(dtype=float),
               f: wp.array(dtype=int)):
    i = wp.tid()
    q = wp.mesh_query_ray(mesh, o[i], d[i], 1.0e30)
    t[i] = wp.where(q.result, q.t, -1.0)
    f[i] = wp.where(q.result, q.face, -1)


@wp.kernel(enable_backward=False)
def wide_any_kernel(m: WideMesh, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t: wp.array(dtype=float),
                    f: wp.array(dtype=int)):
    i = wp.tid()
    f[i] = wp.where(wide_any_hit(m, o[i], d[i], 1.0e30).result, 1, 0)


@wp.kernel(enable_backward=False)
def ref_any_kernel(mesh: wp.uint64, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t: wp.array(dtype=float),
                   f: wp.array(dtype=int)):
    i = wp.tid()
    f[i] = wp.where(wp.mesh_query_ray_anyhit(mesh, o[i], d[i], 1.0e30), 1, 0)


def wide_struct(points, tris, padded=None) -> tuple[WideMesh, object, float]:
    t0 = time.perf_counter()
    wb = build_wide_bvh(points, tris, padded=padded)
    build = time.perf_counter() - t0
    return wide_bvh_struct(wb), wb, build


def cornell_world() -> tuple[np.ndarray, np.ndarray]:
    import warp_rt

    scene = warp_rt.load_stage(str(harness.STAGES / "cornell_box.usda"))
    pts, tris, base = [], [], 0
    for p, m in zip(scene.instances.prototype, scene.instances.object_to_world):
        proto = scene.prototypes[int(p)]
        m = np.asarray(m, np.float64).reshape(4, 4)
        pts.append(np.asarray(proto.points, np.float64) @ m[:3, :3].T + m[:3, 3])
        tris.append(np.asarray(proto.triangles, np.int64) + base)
        base += len(proto.points)
    return np.concatenate(pts).astype(np.float32), np.concatenate(tris).astype(np.int32)


def inside_rays(points: np.ndarray, n: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = points.min(0), points.max(0)
    rng = np.random.default_rng(seed)
    o = (lo + (hi - lo) * rng.uniform(0.2, 0.8, (n, 3))).astype(np.float32)
    d = rng.normal(size=(n, 3)).astype(np.float32)
    return o, (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)


def compare(name: str, points, tris, o, d, repeats: int) -> None:
    t0 = time.perf_counter()
    pm = make_padded_mesh(points, tris, "cpu")
    build_ref = time.perf_counter() - t0
    m, wb, build = wide_struct(points, tris, pm)
    n = len(o)
    oa, da = wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3)
    outs = {k: (wp.zeros(n, dtype=float), wp.zeros(n, dtype=int)) for k in ("ref", "wide", "ref_any", "wide_any")}
    runs = {"ref": (ref_kernel, pm.mesh.id), "wide": (wide_kernel, m),
            "ref_any": (ref_any_kernel, pm.mesh.id), "wide_any": (wide_any_kernel, m)}
    times = {k: [] for k in runs}
    for k, (kern, arg) in runs.items():  # compile and warm
        wp.launch(kern, dim=n, inputs=[arg, oa, da, *outs[k]])
    for _ in range(repeats):
        for k, (kern, arg) in runs.items():
            wp.synchronize()
            t0 = time.perf_counter()
            wp.launch(kern, dim=n, inputs=[arg, oa, da, *outs[k]])
            wp.synchronize()
            times[k].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) / n * 1e9 for k, v in times.items()}
    tr, fr = (a.numpy() for a in outs["ref"])
    tw, fw = (a.numpy() for a in outs["wide"])
    hit = tr >= 0
    rel = np.abs(tw[hit] - tr[hit]) / np.maximum(np.abs(tr[hit]), 1e-30)
    same_any = (outs["ref_any"][1].numpy() == outs["wide_any"][1].numpy()).mean()
    print(f"{name}: {len(tris)} triangles, {wb.nodes} wide nodes, {wb.depth} levels ({wb.source} tree), padded wp.Mesh build {build_ref:.2f} s + wide {build:.2f} s; {n} rays, "
          f"{hit.mean():.1%} hit")
    print(f"  closest: mesh_query_ray {med['ref']:.1f} ns/ray, wide {med['wide']:.1f} ns/ray, "
          f"ratio {med['ref'] / med['wide']:.3f}x; faces differ on {(fr != fw).sum()} rays, "
          f"hit/miss differ on {((tr >= 0) != (tw >= 0)).sum()}, max rel t {rel.max() if len(rel) else 0:.2e}")
    print(f"  any hit: mesh_query_ray_anyhit {med['ref_any']:.1f} ns/ray, wide {med['wide_any']:.1f} ns/ray, "
          f"ratio {med['ref_any'] / med['wide_any']:.3f}x; answers agree on {same_any:.4%}")


def renders(repeats: int, mesh_triangles: list[int], side: int) -> None:
    """Whole renders with the device scene's ``geom.wide_on`` 1 and 0, interleaved: the Cornell box (flat
    mesh; raycast 4 spp and path 16 spp at 128 x 96) and bench_raycast's sphere scenes (single mesh; raycast
    1 spp with all AOVs at ``side`` squared)."""
    from bench_raycast import make_scene

    import warp_rt

    cornell = warp_rt.load_stage(str(harness.STAGES / "cornell_box.usda"))
    cases = [("cornell", cornell, "raycast", 4, 128, 96), ("cornell", cornell, "path", 16, 128, 96)]
    for tri in mesh_triangles:
        p, t = make_mesh(tri)
        cases.append((f"sphere {tri}", make_scene(p, t, side, side), "raycast", 1, side, side))
    for name, scene, integrator, spp, w, h in cases:
        render_ab(name, scene, integrator, spp, w, h, repeats)


def render_ab(name, scene, integrator, spp, w, h, repeats) -> None:
    import warp_rt
    from warp_rt.rendering.device_scene import device_scene_for

    ds = device_scene_for(scene, "cpu")
    if not ds.data.geom.wide_on:
        print(f"{name}: no wide BVH built (WARP_RT_WIDE_BVH=0?)")
        return
    if True:
        st = warp_rt.RenderSettings(width=w, height=h, integrator=integrator, spp=spp, threads=1)
        times, images = {1: [], 0: []}, {}
        for on in (1, 0):
            ds.data.geom.wide_on = on
            images[on] = warp_rt.render(scene, st).beauty  # compile / warm
        for _ in range(repeats):
            for on in (1, 0):
                ds.data.geom.wide_on = on
                t0 = time.perf_counter()
                images[on] = warp_rt.render(scene, st).beauty
                times[on].append(time.perf_counter() - t0)
        ds.data.geom.wide_on = 1
        a, b = statistics.median(times[1]), statistics.median(times[0])
        differ = (np.abs(images[1] - images[0]).max(-1) > 1e-4).mean()
        print(f"  render {name} {integrator} {w}x{h} {spp} spp, 1 thread: mesh_query_ray {b:.3f} s, wide {a:.3f} s, "
              f"{b / a:.3f}x; pixels differing > 1e-4: {differ:.3%}")


def main(argv=None) -> int:
    ap = harness.arg_parser(__doc__, repeats=5)
    ap.add_argument("--triangles", type=int, nargs="*", default=[20000, 300000])
    ap.add_argument("--side", type=int, default=256)
    ap.add_argument("--no-cornell", action="store_true")
    ap.add_argument("--renders", action="store_true", help="also time whole Cornell-box renders, wide on / off")
    args = harness.apply_quick(ap.parse_args(argv), triangles=[2000], side=32)
    wp.config.quiet = True
    wp.init()
    print(f"{harness.load_line()}; warp {wp.__version__}")
    n = args.side * args.side
    if not args.no_cornell:
        p, t = cornell_world()
        compare("cornell box (flat, world space), rays from inside", p, t, *inside_rays(p, n), args.repeats)
    if args.renders:
        renders(args.repeats, args.triangles, args.side)
    for tri in args.triangles:
        p, t = make_mesh(tri)
        compare(f"bumpy sphere {tri}, camera rays {args.side}^2", p, t, *make_rays(args.side, args.side), args.repeats)
        compare(f"bumpy sphere {tri}, rays from inside", p, t, *inside_rays(p, n), args.repeats)
    return harness.finish(args, {"triangles": args.triangles, "side": args.side})


if __name__ == "__main__":
    sys.exit(main())
