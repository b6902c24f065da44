#!/usr/bin/env python
"""Traversal levers of issue 18, measured against the renderer's traversal in one process.

One displaced UV sphere (``--triangles``) seen by a pinhole camera (``--side`` x ``--side`` rays, the
bench_raycast camera), uploaded once through warp_rt's ``build_mesh`` (padded BVH, one-object top
level). One thread (a CPU launch is one serial loop), interleaved runs, medians over ``--repeats``:

* **top level skipped** -- the renderer's ray-cast kernel with ``SceneData.single_mesh`` 0
  (``two-level``: scene-box entry, top-level ``wp.Bvh`` over objects, then ``wp.mesh_query_ray``)
  and 1 (``one-level``: object 0's mesh queried directly, what the build sets for a scene of one
  mesh object without cut-outs).
* **launch order** -- the same two-level kernel with the rays stored (and therefore launched) row
  by row, in 8x8 tiles, or along a Morton (Z-order) curve: neighbouring launches are neighbouring
  pixels either way within a row; tiles and Morton keep them close in both directions.
* **shadow rays** -- from each primary hit toward a point light: closest hit (``mesh_query_ray``)
  against any hit (``mesh_query_ray_anyhit``, what ``scene_occluded`` uses).
* **BVH builder and leaf size** (``--only-bvh``) -- ``sah`` / ``median`` / ``cubql`` with leaves of
  1, 2, 4 and 8 triangles for the padded mesh BVH (``upload.padded_mesh.BVH_CONSTRUCTOR`` /
  ``BVH_LEAF_SIZE``): build time, then camera rays and rays from just inside the surface in random
  directions (as bounces leave it) through ``wp.mesh_query_ray``; then Cornell-box path renders
  (the flat mesh) by builder and leaf size.
* **flattened scene** (``--flat-stage``, default the Cornell box: 8 mesh objects) -- the two-level
  traversal against the one world-space BVH the build adds for a static scene of a few mesh
  objects (``SceneData.geom.flat_mesh``): random rays from inside the scene's box (as bounces
  are), then whole renders (raycast 4 spp, path 16 spp, 128x96) with the flat mesh on and off.

Every variant's answers are checked against the reference (same t / same occlusion on every ray).

Usage::

    python tools/bench_traversal_levers.py                       # 300k triangles, 512 x 512
    python tools/bench_traversal_levers.py --triangles 1000000 --side 1024 --repeats 7
    python tools/bench_traversal_levers.py --only-flat            # the flattened-scene lever alone
    python tools/bench_traversal_levers.py --only-bvh             # BVH builder and leaf size alone
"""

from __future__ import annotations

from pathlib import Path

import harness
import numpy as np
import warp as wp
from bench_watertight import mesh_kernel
from harness import bumpy_sphere

from warp_rt.rendering.accel.device.cast import cast_kernel
from warp_rt.rendering.accel.device.query import STATIC_QUERY
from warp_rt.rendering.device import init_warp
from warp_rt.rendering.device.types import SceneData
from warp_rt.rendering.raycast_api import build_mesh

scene_intersect = STATIC_QUERY.intersect

#: Camera distance from the sphere's centre and vertical field of view [deg] (as bench_raycast).
EYE_DISTANCE = 3.0
VERTICAL_FOV_DEG = 30.0
#: Point light position for the shadow rays [scene units].
LIGHT = (3.0, 4.0, 2.0)
#: Shadow-ray origin offset along the hit normal [scene units] (the sphere has radius ~1).
SHADOW_OFFSET = 1e-4


@wp.kernel(enable_backward=False)
def shadow_closest_kernel(
    mesh: wp.uint64, origins: wp.array(dtype=wp.vec3), dirs: wp.array(dtype=wp.vec3), dist: wp.array(dtype=float),
    blocked: wp.array(dtype=int),
):
    i = wp.tid()
    q = wp.mesh_query_ray(mesh, origins[i], dirs[i], dist[i])
    blocked[i] = wp.where(q.result, 1, 0)


@wp.kernel(enable_backward=False)
def shadow_anyhit_kernel(
    mesh: wp.uint64, origins: wp.array(dtype=wp.vec3), dirs: wp.array(dtype=wp.vec3), dist: wp.array(dtype=float),
    blocked: wp.array(dtype=int),
):
    i = wp.tid()
    blocked[i] = wp.where(wp.mesh_query_ray_anyhit(mesh, origins[i], dirs[i], dist[i]), 1, 0)


@wp.kernel(enable_backward=False)
def scene_t_kernel(scene: SceneData, origins: wp.array(dtype=wp.vec3), dirs: wp.array(dtype=wp.vec3),
                   t_out: wp.array(dtype=float)):
    i = wp.tid()
    h = scene_intersect(scene, origins[i], dirs[i], 1.0e30, 0.0)
    t_out[i] = wp.where(h.obj >= 0, h.t, -1.0)


def flattened_scene(stage: str, n: int, repeats: int) -> None:
    """The flat world-space BVH against the two-level traversal: rays, then whole renders."""
    import warp_rt
    from warp_rt.rendering.device_scene import device_scene_for

    scene = warp_rt.load_stage(stage)
    ds = device_scene_for(scene, "cpu")
    flat = ds.data.geom.flat_mesh
    if int(flat) == 0:
        print(f"\n{stage}: not flattened (see upload.geometry.flat_mesh_allowed)")
        return
    lo, hi = (np.asarray(v, np.float64) for v in scene.bounds())
    rng = np.random.default_rng(1)
    o = (lo + (hi - lo) * rng.uniform(0.1, 0.9, (n, 3))).astype(np.float32)
    d = rng.normal(size=(n, 3)).astype(np.float32)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    oa, da = wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3)
    outs = {"two-level": wp.zeros(n, dtype=float), "flat": wp.zeros(n, dtype=float)}

    def cast(name):
        def run():
            ds.data.geom.flat_mesh = flat if name == "flat" else wp.uint64(0)
            wp.launch(scene_t_kernel, dim=n, inputs=[ds.data, oa, da, outs[name]])
        return run

    med = medians({k: cast(k) for k in outs}, repeats)
    a, b = outs["two-level"].numpy(), outs["flat"].numpy()
    report(f"flattened scene: {stage}, {len(scene.instances.prototype)} objects, {scene.num_triangles} triangles, "
           f"random rays from inside", n, med, "two-level",
           {"flat": f"{np.isclose(a, b, rtol=2e-5, atol=1e-6).mean():.4%} same t"})
    for integrator, spp in (("raycast", 4), ("path", 16)):
        st = warp_rt.RenderSettings(width=128, height=96, integrator=integrator, spp=spp, threads=1)
        images = {}

        def render(name, st=st):
            def run():
                ds.data.geom.flat_mesh = flat if name == "flat" else wp.uint64(0)
                images[name] = warp_rt.render(scene, st).beauty
            return run

        med = medians({k: render(k) for k in ("two-level", "flat")}, repeats)
        print(f"  render {integrator} 128x96 {spp} spp: two-level {med['two-level']:.3f} s, flat {med['flat']:.3f} s, "
              f"{med['two-level'] / med['flat']:.2f}x; image means {images['two-level'].mean():.5f} / "
              f"{images['flat'].mean():.5f}")
    ds.data.geom.flat_mesh = flat


#: (builder, leaf size) variants of the BVH lever; ("sah", 4) is Warp's CPU default, the reference.
BVH_VARIANTS = [(c, leaf) for c in ("sah", "median", "cubql") for leaf in (1, 2, 4, 8)]


def bvh_variants(triangles: int, side: int, stage: str, repeats: int) -> None:
    """The padded mesh BVH built by each (builder, leaf size): build time, camera and bounce-like rays, renders."""
    import warp_rt
    from warp_rt.rendering.accel import padded_mesh
    from warp_rt.rendering.device_scene import _DEVICE_SCENES, build_device_scene

    pts, tris = bumpy_sphere(triangles)
    pts = np.asarray(pts, np.float32)
    tris = np.asarray(tris, np.int32).reshape(-1, 3)
    o, d = camera_rays(side)
    n = len(o)
    rng = np.random.default_rng(0)
    o2 = (pts[tris[rng.integers(0, len(tris), n), 0]] * 0.97).astype(np.float32)  # just inside the surface
    d2 = rng.normal(size=(n, 3)).astype(np.float32)
    d2 /= np.linalg.norm(d2, axis=1, keepdims=True)
    sets = {"camera": (wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3)),
            "bounce": (wp.array(o2, dtype=wp.vec3), wp.array(d2, dtype=wp.vec3))}
    meshes, build_s = {}, {}
    saved = padded_mesh.BVH_CONSTRUCTOR, padded_mesh.BVH_LEAF_SIZE
    try:
        for v in BVH_VARIANTS:
            padded_mesh.BVH_CONSTRUCTOR, padded_mesh.BVH_LEAF_SIZE = v
            build = harness.time_it(lambda: padded_mesh.make_padded_mesh(pts, tris, "cpu"), 3, warmup=0)
            meshes[v], build_s[v] = build.result, build.median
        outs = {(v, k): wp.zeros(n, dtype=float) for v in BVH_VARIANTS for k in sets}

        def cast(v, k):
            return lambda: wp.launch(mesh_kernel, dim=n, inputs=[meshes[v].mesh.id, *sets[k], outs[(v, k)]])

        med = medians({(v, k): cast(v, k) for v in BVH_VARIANTS for k in sets}, repeats)
        ref = ("sah", 4)
        print(f"\nBVH builder and leaf size: {len(tris):,} triangles (padded mesh), {n:,} rays per set, one thread, "
              f"medians of {repeats}")
        print(f"  {'builder':8} {'leaf':>4} {'build [s]':>10} {'camera Mrays/s':>15} {'vs sah 4':>9} "
              f"{'bounce Mrays/s':>15} {'vs sah 4':>9}  agreement")
        for v in BVH_VARIANTS:
            same = all(np.allclose(outs[(v, k)].numpy(), outs[(ref, k)].numpy(), rtol=1e-5, atol=1e-6) for k in sets)
            cells = " ".join(f"{n / med[(v, k)] / 1e6:15.2f} {med[(ref, k)] / med[(v, k)]:8.2f}x" for k in sets)
            print(f"  {v[0]:8} {v[1]:4d} {build_s[v]:10.3f} {cells}  {'same t' if same else 'DIFFERENT t'}")

        scene = warp_rt.load_stage(stage)
        settings = warp_rt.RenderSettings(width=128, height=96, integrator="path", spp=16, threads=1)
        render_variants = [(c, leaf) for c in ("sah", "cubql") for leaf in (1, 2, 4, 8)]
        devs = {}
        for v in render_variants:
            padded_mesh.BVH_CONSTRUCTOR, padded_mesh.BVH_LEAF_SIZE = v
            devs[v] = build_device_scene(scene, "cpu")
        means = {}

        def render(v):
            def run():
                _DEVICE_SCENES[scene] = {"cpu": devs[v]}
                means[v] = float(warp_rt.render(scene, settings).beauty[..., :3].mean())
            return run

        med = medians({v: render(v) for v in render_variants}, repeats)
        _DEVICE_SCENES.pop(scene, None)
        print(f"  {Path(stage).name} path 128x96 16 spp (flat mesh: {int(devs[ref].data.geom.flat_mesh) != 0}), "
              "one thread:")
        for v in render_variants:
            print(f"    {v[0]:6} leaf {v[1]}: {med[v]:.3f} s, {med[ref] / med[v]:.2f}x vs sah 4; image mean {means[v]:.6f}")
    finally:
        padded_mesh.BVH_CONSTRUCTOR, padded_mesh.BVH_LEAF_SIZE = saved


def camera_rays(side: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre rays of a pinhole camera on +z looking at the origin, row-major [side*side, 3]."""
    return harness.pinhole_rays(side, side, EYE_DISTANCE, VERTICAL_FOV_DEG)


def tile_order(side: int, tile: int = 8) -> np.ndarray:
    """Pixel indices (row-major numbering) visited tile by tile, rows within a tile."""
    y, x = np.divmod(np.arange(side * side), side)
    key = ((y // tile) * ((side + tile - 1) // tile) + x // tile) * tile * tile + (y % tile) * tile + x % tile
    return np.argsort(key, kind="stable")


def morton_order(side: int) -> np.ndarray:
    """Pixel indices visited along the Z-order (Morton) curve of (x, y)."""
    y, x = np.divmod(np.arange(side * side, dtype=np.int64), side)

    def spread(v: np.ndarray) -> np.ndarray:
        v = v & 0xFFFF
        v = (v | (v << 8)) & 0x00FF00FF
        v = (v | (v << 4)) & 0x0F0F0F0F
        v = (v | (v << 2)) & 0x33333333
        return (v | (v << 1)) & 0x55555555

    return np.argsort(spread(x) | (spread(y) << 1), kind="stable")


def medians(runs: dict, repeats: int) -> dict[str, float]:
    """Median seconds of each run, interleaved after one warm-up each (compile / load, warm caches)."""
    return {k: t.median for k, t in harness.interleaved(runs, repeats, sync=wp.synchronize).items()}


#: Every table printed by :func:`report` (title -> variant -> median seconds), for ``--json``.
REPORTS: dict[str, dict[str, float]] = {}


def report(title: str, n: int, med: dict[str, float], base: str, agree: dict[str, str]) -> None:
    REPORTS[title] = dict(med)
    print(f"\n{title}")
    print(f"  {'variant':14} {'time [s]':>9} {'Mrays/s':>8} {'vs ' + base:>14}  agreement")
    for name, t in med.items():
        print(f"  {name:14} {t:9.4f} {n / t / 1e6:8.2f} {med[base] / t:13.2f}x  {agree.get(name, '')}")


def main(argv=None) -> int:
    ap = harness.arg_parser(__doc__, repeats=7)
    ap.add_argument("--triangles", type=int, default=300_000)
    ap.add_argument("--side", type=int, default=512, help="camera rays per side")
    ap.add_argument("--flat-stage", default=str(harness.STAGES / "cornell_box.usda"))
    ap.add_argument("--flat-rays", type=int, default=400_000, help="random rays of the flattened-scene lever")
    ap.add_argument("--only-flat", action="store_true", help="measure the flattened-scene lever only")
    ap.add_argument("--only-bvh", action="store_true", help="measure the BVH builder / leaf size lever only")
    args = harness.apply_quick(ap.parse_args(argv), triangles=2_000, side=32, flat_rays=4_096)
    init_warp()
    print(harness.load_line())
    if args.only_flat:
        flattened_scene(args.flat_stage, args.flat_rays, args.repeats)
        return harness.finish(args, {"reports": REPORTS})
    if args.only_bvh:
        bvh_variants(args.triangles, args.side, args.flat_stage, args.repeats)
        return harness.finish(args, {"reports": REPORTS})
    pts, tris = bumpy_sphere(args.triangles)
    handle = build_mesh(pts, tris, "cpu")
    o, d = camera_rays(args.side)
    n = len(o)
    print(f"mesh: {len(tris):,} triangles; rays: {n:,} ({args.side}^2); one thread; medians of {args.repeats}")

    # --- top level skipped / launch order -------------------------------------------------------
    orders = {"row-major": np.arange(n), "8x8 tiles": tile_order(args.side), "Morton": morton_order(args.side)}
    arrays = {k: (wp.array(o[p], dtype=wp.vec3), wp.array(d[p], dtype=wp.vec3)) for k, p in orders.items()}
    outs = {k: wp.zeros(n, dtype=float) for k in [*orders, "one-level"]}
    scratch_prim = wp.zeros(n, dtype=int)
    scratch_n = wp.zeros(n, dtype=wp.vec3)

    single = handle.data.geom.single_mesh

    def cast(order: str, single_mesh: int = 0, out: str | None = None):
        oa, da = arrays[order]

        def run():
            handle.data.geom.single_mesh = single_mesh  # the struct is copied into the launch
            wp.launch(cast_kernel, dim=n, inputs=[handle.data_array(), 0, oa, da, outs[out or order], scratch_prim, scratch_n])

        return run

    if not single:
        raise SystemExit("the build did not mark the one-mesh scene single_mesh: nothing to compare")
    runs = {"two-level": cast("row-major"), "one-level": cast("row-major", 1, "one-level")}
    med = medians(runs, args.repeats)
    ref = outs["row-major"].numpy()
    one = outs["one-level"].numpy()
    same = np.isclose(one, ref, rtol=1e-6) | (np.isinf(one) & np.isinf(ref))
    report("top level skipped (one instance)", n, med, "two-level", {"one-level": f"{same.mean():.4%} same t"})

    med = medians({k: cast(k) for k in orders}, args.repeats)
    agree = {}
    for k, p in orders.items():
        t = np.empty(n, np.float32)
        t[p] = outs[k].numpy()
        agree[k] = f"{(np.isclose(t, ref, rtol=1e-6) | (np.isinf(t) & np.isinf(ref))).mean():.4%} same t"
    report("launch order (cast kernel, two-level)", n, med, "row-major", agree)

    # --- shadow rays: closest against any hit ---------------------------------------------------
    hit = np.isfinite(ref)
    p = o[hit] + ref[hit, None] * d[hit]
    nrm = p / np.linalg.norm(p, axis=1, keepdims=True)  # the bumpy sphere's normal ~ radial: the offset only
    so = (p + SHADOW_OFFSET * nrm).astype(np.float32)
    to = np.asarray(LIGHT, np.float32) - so
    dist = np.linalg.norm(to, axis=1)
    sd = (to / dist[:, None]).astype(np.float32)
    m = len(so)
    soa, sda, dista = wp.array(so, dtype=wp.vec3), wp.array(sd, dtype=wp.vec3), wp.array(dist, dtype=float)
    closest, anyhit = wp.zeros(m, dtype=int), wp.zeros(m, dtype=int)
    mesh_id = int(handle.data.geom.proto_mesh.numpy()[0])  # the padded mesh the renderer queries
    med = medians({
        "closest hit": lambda: wp.launch(shadow_closest_kernel, dim=m, inputs=[mesh_id, soa, sda, dista, closest]),
        "any hit": lambda: wp.launch(shadow_anyhit_kernel, dim=m, inputs=[mesh_id, soa, sda, dista, anyhit]),
    }, args.repeats)
    a, b = closest.numpy(), anyhit.numpy()
    report(f"shadow rays toward a point light ({a.mean():.0%} blocked)", m, med, "closest hit",
           {"any hit": f"{(a == b).mean():.4%} same occlusion"})
    flattened_scene(args.flat_stage, args.flat_rays, args.repeats)
    bvh_variants(args.triangles, args.side, args.flat_stage, args.repeats)
    return harness.finish(args, {"reports": REPORTS})


if __name__ == "__main__":
    raise SystemExit(main())
