#!/usr/bin/env python
"""Issue 31 lever 3: secondary rays in order -- bounce rays traced as they come against sorted into bins.

The megakernel traces each path's bounce right after its primary hit, so the bounce rays of one
launch come in pixel order with directions scattered over the hemisphere.  A wavefront pass would
first gather them, sort them by a key (here: direction octant, 3 bits, above a 30-bit Morton code
of the origin in the scene's box), trace them in that order and scatter the hits back.  This script
measures what that order is worth to the traversal, on one core (CPU seconds, interleaved, medians):

* ``pixel order`` -- the bounce rays traced as the megakernel meets them (the peer).
* ``sorted, trace only`` -- the same rays traced in key order (their sort not counted: the most
  the lever can give the traversal).
* ``sorted, with sort`` -- keys computed, sorted (``wp.utils.radix_sort_pairs``), rays gathered,
  traced and the hits scattered back to pixel order: the wavefront pass's traversal side.

Scenes: the Cornell box (its flattened world mesh; bounce rays from the primary hits of a
``--width`` x ``--height`` raycast render, cosine-distributed about the normal, one per pixel) and,
with ``--sphere N``, bench_raycast's sphere of N triangles with rays from random points inside its
box in random directions (the most incoherent case).  Coherence is reported as the fraction of
neighbouring rays (in launch order) that share a direction octant.  Every order's hits are checked
against pixel order's (t bit for bit, the same triangle).

Usage::

    python tools/bench_wavefront_order.py --repeats 7
    python tools/bench_wavefront_order.py --sphere 1000000 --repeats 5
"""

from __future__ import annotations

import sys
import time

import harness
import numpy as np
import warp as wp
from bench_wide_bvh import cornell_world
from bench_wide_traversal import inside_rays
from harness import Report, bumpy_sphere

from warp_rt.rendering.accel.device.wide_bvh import wide_closest_hit
from warp_rt.rendering.accel.padded_mesh import make_padded_mesh
from warp_rt.rendering.accel.wide_bvh import build_wide_bvh, wide_struct
from warp_rt.rendering.device.types import WideMesh


@wp.kernel(enable_backward=False)
def trace_kernel(m: WideMesh, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t: wp.array(dtype=float),
                 f: wp.array(dtype=int)):
    i = wp.tid()
    h = wide_closest_hit(m, o[i], d[i], 1.0e30)
    t[i] = wp.where(h.result, h.t, -1.0)
    f[i] = h.face


@wp.func
def _spread(x: int) -> int:
    """The low 10 bits of x spread to every third bit (a Morton code's one axis)."""
    v = x & 1023
    v = (v | (v << 16)) & 0x030000FF
    v = (v | (v << 8)) & 0x0300F00F
    v = (v | (v << 4)) & 0x030C30C3
    v = (v | (v << 2)) & 0x09249249
    return v


@wp.kernel(enable_backward=False)
def key_kernel(o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), lo: wp.vec3, scale: wp.vec3,
               keys: wp.array(dtype=int), values: wp.array(dtype=int)):
    """keys[i]: direction octant (3 bits) above the 30-bit Morton code of the origin (28 bits kept: 31-bit key)."""
    i = wp.tid()
    q = wp.cw_mul(o[i] - lo, scale)
    x = wp.clamp(int(q[0]), 0, 1023)
    y = wp.clamp(int(q[1]), 0, 1023)
    z = wp.clamp(int(q[2]), 0, 1023)
    morton = (_spread(x) << 2) | (_spread(y) << 1) | _spread(z)
    octant = wp.where(d[i][0] < 0.0, 4, 0) + wp.where(d[i][1] < 0.0, 2, 0) + wp.where(d[i][2] < 0.0, 1, 0)
    keys[i] = (octant << 28) | (morton >> 2)
    values[i] = i


@wp.kernel(enable_backward=False)
def gather_kernel(perm: wp.array(dtype=int), o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
                  o2: wp.array(dtype=wp.vec3), d2: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    o2[i] = o[perm[i]]
    d2[i] = d[perm[i]]


@wp.kernel(enable_backward=False)
def scatter_kernel(perm: wp.array(dtype=int), t2: wp.array(dtype=float), f2: wp.array(dtype=int),
                   t: wp.array(dtype=float), f: wp.array(dtype=int)):
    i = wp.tid()
    t[perm[i]] = t2[i]
    f[perm[i]] = f2[i]


def cornell_bounce_rays(width: int, height: int, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """One cosine-distributed bounce ray per primary hit of the Cornell box's camera (pixel order)."""
    import warp_rt

    scene = warp_rt.load_stage(str(harness.STAGES / "cornell_box.usda"))
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=width, height=height, integrator="raycast", spp=1,
                                                        threads=1, aovs=("position", "normals")))
    pos = np.asarray(film.aovs["position"], np.float64).reshape(-1, 3)
    nrm = np.asarray(film.aovs["normals"], np.float64).reshape(-1, 3)
    ok = np.isfinite(pos).all(1) & (np.linalg.norm(nrm, axis=1) > 0.5)
    pos, nrm = pos[ok], nrm[ok] / np.linalg.norm(nrm[ok], axis=1, keepdims=True)
    rng = np.random.default_rng(seed)
    u1, u2 = rng.random(len(pos)), rng.random(len(pos))
    r, phi = np.sqrt(u1), 2 * np.pi * u2
    local = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - u1)], 1)
    a = np.where(np.abs(nrm[:, :1]) > 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    tx = np.cross(nrm, a)
    tx /= np.linalg.norm(tx, axis=1, keepdims=True)
    ty = np.cross(nrm, tx)
    d = local[:, :1] * tx + local[:, 1:2] * ty + local[:, 2:] * nrm
    o = pos + 1e-4 * nrm
    return o.astype(np.float32), d.astype(np.float32)


def octant_coherence(d: np.ndarray) -> float:
    """Fraction of neighbouring rays (in the given order) whose directions share an octant."""
    oct_ = (d[:, 0] < 0) * 4 + (d[:, 1] < 0) * 2 + (d[:, 2] < 0)
    return float(np.mean(oct_[1:] == oct_[:-1]))


def bench(points: np.ndarray, tris: np.ndarray, o: np.ndarray, d: np.ndarray, label: str, repeats: int) -> dict:
    n = len(o)
    pm = make_padded_mesh(points, tris, "cpu")
    m = wide_struct(build_wide_bvh(points, tris, padded=pm))
    oa, da = wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3)
    lo, hi = points.min(0), points.max(0)
    scale = wp.vec3(*(1024.0 / np.maximum(hi - lo, 1e-30)))
    keys, values = wp.zeros(2 * n, dtype=int), wp.zeros(2 * n, dtype=int)  # radix_sort_pairs needs 2n of room
    o2, d2 = wp.zeros(n, dtype=wp.vec3), wp.zeros(n, dtype=wp.vec3)
    t1, f1 = wp.zeros(n, dtype=float), wp.zeros(n, dtype=int)
    t2, f2 = wp.zeros(n, dtype=float), wp.zeros(n, dtype=int)
    ts, fs = wp.zeros(n, dtype=float), wp.zeros(n, dtype=int)
    t3, f3 = wp.zeros(n, dtype=float), wp.zeros(n, dtype=int)

    def sort_and_gather():
        wp.launch(key_kernel, dim=n, inputs=[oa, da, wp.vec3(*lo), scale, keys, values])
        wp.utils.radix_sort_pairs(keys, values, n)
        wp.launch(gather_kernel, dim=n, inputs=[values, oa, da, o2, d2])

    def wavefront():
        sort_and_gather()
        wp.launch(trace_kernel, dim=n, inputs=[m, o2, d2, ts, fs])
        wp.launch(scatter_kernel, dim=n, inputs=[values, ts, fs, t3, f3])

    sort_and_gather()
    variants = {
        "pixel order": lambda: wp.launch(trace_kernel, dim=n, inputs=[m, oa, da, t1, f1]),
        "sorted, trace only": lambda: wp.launch(trace_kernel, dim=n, inputs=[m, o2, d2, t2, f2]),
        "sorted, with sort": wavefront,
    }
    timings = harness.interleaved(variants, repeats, warmup=1, clock=time.process_time, sync=wp.synchronize)
    rep = Report(f"{label}: {n:,} rays, CPU seconds on one core, ratio = pixel order / row", kind="speedup")
    for name, t in timings.items():
        rep.add(name, t, ns_per_ray=round(t.median / n * 1e9, 1))
    rep.print()
    perm = values.numpy()[:n]
    sorted_d = d[perm]
    print(f"  octant coherence of neighbouring rays: pixel order {octant_coherence(d):.1%}, "
          f"sorted {octant_coherence(sorted_d):.1%}")
    ref_t, ref_f = t1.numpy(), f1.numpy()
    back_t, back_f = t3.numpy(), f3.numpy()
    print(f"  sorted pass, hits scattered back: t bit-identical on {(back_t.view(np.uint32) == ref_t.view(np.uint32)).mean():.4%}"
          f", same triangle on {(back_f == ref_f).mean():.4%}")
    return rep.as_dict()


def main(argv=None) -> int:
    ap = harness.arg_parser(__doc__, repeats=5)
    ap.add_argument("--width", type=int, default=512)
    ap.add_argument("--height", type=int, default=384)
    ap.add_argument("--sphere", type=int, default=0, help="also the sphere of N triangles, rays from inside")
    args = harness.apply_quick(ap.parse_args(argv), width=32, height=24, sphere=0)
    wp.config.quiet = True
    wp.init()
    print(f"{harness.load_line()}; warp {wp.__version__}")
    out = {}
    p, t = cornell_world()
    o, d = cornell_bounce_rays(args.width, args.height)
    out["cornell"] = bench(p, t, o, d, f"Cornell box bounce rays ({args.width}x{args.height} primary hits)",
                           args.repeats)
    if args.sphere:
        p, t = bumpy_sphere(args.sphere)
        o, d = inside_rays(p, args.width * args.height)
        out["sphere"] = bench(p, t, o, d, f"sphere {len(t):,} triangles, rays from inside", args.repeats)
    return harness.finish(args, out)


if __name__ == "__main__":
    sys.exit(main())
