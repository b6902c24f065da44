#!/usr/bin/env python
"""What watertight traversal costs: Warp's plain mesh BVH against warp_rt's padded one, same rays.

Timed in one process, interleaved, one thread (a CPU launch is one serial loop), medians over
``--repeats``:

* ``plain``: ``wp.mesh_query_ray`` on ``wp.Mesh(points, indices)`` (shared vertices, exact
  triangle boxes: the BVH that loses rays at shared edges, tests/stability/test_watertight.py);
* ``padded``: ``wp.mesh_query_ray`` on ``padded_mesh.make_padded_mesh`` (one vertex copy per
  corner, boxes grown by the pad, exact vertices written back);
* ``scene``: warp_rt's ray-cast API kernel on the padded mesh (scene-box entry, top-level BVH,
  mesh query), what the renderer runs per camera ray;
* ``pad x K``: the padded mesh with the pad a small object gets in a scene K times its size
  (2^-16 K diagonals): why the renderer caps K at MESH_BVH_REACH_CAP (more padding, less culling).

Also: build times, and how many rays aimed at edges and vertices each one loses.

Usage::

    python tools/bench_watertight.py                      # 300k triangles, 512 x 512 rays
    python tools/bench_watertight.py --triangles 1000000 --rays 1048576 --repeats 5
"""

from __future__ import annotations

import harness
import numpy as np
import warp as wp
from harness import bumpy_sphere, once

from warp_rt.rendering.accel.device.cast import cast_kernel
from warp_rt.rendering.accel.padded_mesh import make_padded_mesh, padded_corners
from warp_rt.rendering.device import init_warp
from warp_rt.rendering.device.constants import MESH_BVH_PAD_RELATIVE
from warp_rt.rendering.raycast_api import build_mesh


@wp.kernel(enable_backward=False)
def mesh_kernel(mesh: wp.uint64, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t: wp.array(dtype=float)):
    i = wp.tid()
    q = wp.mesh_query_ray(mesh, o[i], d[i], 1.0e30)
    t[i] = wp.where(q.result, q.t, wp.inf)


def camera_rays(n: int, distance: float = 3.0):
    side = int(np.sqrt(n))
    u = np.linspace(-0.55, 0.55, side)
    x, y = np.meshgrid(u, u)
    d = np.stack([x.ravel(), y.ravel(), -np.ones(side * side)], -1)
    o = np.broadcast_to([0.0, 0.0, distance], d.shape)
    return np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32)


def edge_rays(pts, tris):
    """Rays from the centre at every vertex and edge midpoint (the watertightness probe)."""
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    targets = np.concatenate([pts.astype(np.float64), (pts[e[:, 0]].astype(np.float64) + pts[e[:, 1]]) / 2])
    o = np.zeros_like(targets, np.float32)
    return o, targets.astype(np.float32)


def main(argv=None) -> int:
    ap = harness.arg_parser(__doc__, repeats=9)
    ap.add_argument("--triangles", type=int, default=300_000)
    ap.add_argument("--rays", type=int, default=512 * 512)
    ap.add_argument("--reaches", default="16,64,256", help="scene sizes (in object diagonals) for the pad rows")
    args = harness.apply_quick(ap.parse_args(argv), triangles=2_000, rays=32 * 32, reaches="16")
    init_warp()
    print(harness.load_line())
    pts, tris = bumpy_sphere(args.triangles)
    o, d = camera_rays(args.rays)
    print(f"mesh: {len(tris):,} triangles, {len(pts):,} vertices; rays: {len(o):,}; repeats {args.repeats} (medians)")

    builds = {}
    builds["plain"], plain = once(lambda: wp.Mesh(points=wp.array(pts, dtype=wp.vec3),
                                                  indices=wp.array(tris.reshape(-1), dtype=int)))
    builds["padded"], padded = once(lambda: make_padded_mesh(pts, tris, "cpu"))
    builds["scene"], scene = once(lambda: build_mesh(pts, tris))
    diag = float(np.linalg.norm(pts.max(0) - pts.min(0)))
    wide = {}
    for k in (float(v) for v in args.reaches.split(",") if v):
        def wide_mesh(k=k):
            build, exact = padded_corners(pts, tris, MESH_BVH_PAD_RELATIVE * k * diag)
            mesh = wp.Mesh(points=build, indices=wp.array(np.arange(len(build), dtype=np.int32), dtype=int))
            wp.copy(build, exact)
            return mesh, build

        builds[f"pad x {k:g}"], wide[f"pad x {k:g}"] = once(wide_mesh)

    oa, da = wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3)
    n = len(o)
    out = wp.zeros(n, dtype=float)
    prim = wp.zeros(n, dtype=int)
    nrm = wp.zeros(n, dtype=wp.vec3)
    runs = {
        "plain": lambda: wp.launch(mesh_kernel, dim=n, inputs=[plain.id, oa, da, out]),
        "padded": lambda: wp.launch(mesh_kernel, dim=n, inputs=[padded.mesh.id, oa, da, out]),
        "scene": lambda: wp.launch(cast_kernel, dim=n, inputs=[scene.data_array(), 0, oa, da, out, prim, nrm]),
    }
    for name, (mesh, _) in wide.items():
        runs[name] = lambda mesh_id=mesh.id: wp.launch(mesh_kernel, dim=n, inputs=[mesh_id, oa, da, out])
    timings = harness.interleaved(runs, args.repeats, sync=wp.synchronize)  # the warm-up compiles, fills caches

    eo, ed = edge_rays(pts, tris)
    eoa, eda = wp.array(eo, dtype=wp.vec3), wp.array(ed, dtype=wp.vec3)
    lost = {}
    for name, mesh_id in (("plain", plain.id), ("padded", padded.mesh.id)):
        t = wp.zeros(len(eo), dtype=float)
        wp.launch(mesh_kernel, dim=len(eo), inputs=[mesh_id, eoa, eda, t])
        lost[name] = int((~np.isfinite(t.numpy())).sum())
    t = wp.zeros(len(eo), dtype=float)
    wp.launch(cast_kernel, dim=len(eo), inputs=[scene.data_array(), 0, eoa, eda, t, wp.zeros(len(eo), dtype=int),
                                                wp.zeros(len(eo), dtype=wp.vec3)])
    lost["scene"] = int((~np.isfinite(t.numpy())).sum())
    for name, (mesh, _) in wide.items():
        t = wp.zeros(len(eo), dtype=float)
        wp.launch(mesh_kernel, dim=len(eo), inputs=[mesh.id, eoa, eda, t])
        lost[name] = int((~np.isfinite(t.numpy())).sum())

    base = timings["plain"].median
    print(f"\n{'traversal':10} {'build [s]':>10} {'trace [s]':>10} {'Mrays/s':>8} {'vs plain':>9} "
          f"{'lost of ' + format(len(eo), ','):>16}")
    for name in runs:
        med = timings[name].median
        print(f"{name:10} {builds[name]:10.3f} {med:10.4f} {n / med / 1e6:8.2f} {base / med:9.2f}x {lost[name]:16,}")
    print("\none thread; 'lost': rays from the centre aimed at every vertex and edge midpoint that found no hit.")
    return harness.finish(args, {"builds_s": builds, "trace": timings, "lost": lost, "probe_rays": len(eo)})


if __name__ == "__main__":
    raise SystemExit(main())
