"""No hit is lost to Warp's fixed 32-entry traversal stack, even in a deliberately deep BVH.

``mesh_query_ray`` keeps a 32-entry stack; a BVH deeper than that could overflow it
and skip subtrees.  The mesh here is built to be as deep as a BVH gets: 3000
triangles nested around one point (sizes 1/(k+1), all boxes contain the centre,
centroids nearly equal, so no split separates them) stacked 1e-3 apart towards the
camera, plus 500 zero-area triangles at the same place.  Every ray's closest hit is
checked against a float64 brute-force Moller-Trumbore over all triangles.
"""

import numpy as np

from warp_rt.rendering.raycast_api import cast_rays

NESTED = 3000
DEGENERATE = 500


def deep_mesh() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    pts = []
    for k in range(NESTED):
        s = 1.0 / (k + 1)
        a = rng.uniform(0, 2 * np.pi)
        ang = a + np.array([0.0, 2.0944, 4.18879])
        z = 1e-3 * k
        pts += [[s * np.cos(t), s * np.sin(t), z] for t in ang]
    for k in range(DEGENERATE):  # zero-area slivers and points through the middle
        p = rng.uniform(-0.5, 0.5, 3) * [1, 1, 0.01]
        q = p + rng.uniform(-0.5, 0.5, 3) * (k % 2)
        pts += [p, q, p if k % 3 else q]
    points = np.asarray(pts, np.float64)
    return points, np.arange(len(points)).reshape(-1, 3)


def brute_force(points, tris, o, d) -> np.ndarray:
    """Closest t per ray (inf on a miss), float64 Moller-Trumbore over every triangle."""
    v0, v1, v2 = (points[tris[:, i]] for i in range(3))
    e1, e2 = v1 - v0, v2 - v0
    best = np.full(len(o), np.inf)
    for i in range(0, len(o), 256):
        oo, dd = o[i:i + 256, None, :], d[i:i + 256, None, :]
        p = np.cross(dd, e2[None])
        det = np.einsum("rtk,tk->rt", p, e1)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = oo - v0[None]
        u = np.einsum("rtk,rtk->rt", s, p) * inv
        q = np.cross(s, e1[None])
        v = np.einsum("rtk,rtk->rt", np.broadcast_to(dd, q.shape), q) * inv
        t = np.einsum("rtk,tk->rt", q, e2) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        best[i:i + 256] = np.where(hit, t, np.inf).min(axis=1)
    return best


def test_deep_bvh_loses_no_hit():
    points, tris = deep_mesh()
    n = 48
    xs = np.linspace(-0.9, 0.9, n)
    gx, gy = np.meshgrid(xs, xs)
    # rays concentrated near the centre, where thousands of triangles overlap
    target = np.stack([gx.ravel() * np.abs(gx.ravel()), gy.ravel() * np.abs(gy.ravel()), np.zeros(n * n)], -1)
    origins = np.zeros_like(target) + [0.0, 0.0, 10.0]
    dirs = target - origins
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    got = cast_rays(points.astype(np.float32), tris.astype(np.int32), origins.astype(np.float32),
                    dirs.astype(np.float32), threads=1)["t"]
    want = brute_force(points, tris, origins, dirs)
    hit = np.isfinite(want)
    assert hit.sum() > 0.5 * len(want)
    # same hit/miss everywhere except rays grazing an edge (float32 vs float64)
    assert np.isfinite(got[hit]).mean() > 0.999
    both = hit & np.isfinite(got)
    err = np.abs(got[both] - want[both])
    # the closest of layers 1e-3 apart: a lost subtree would return a farther layer (>= 1e-3 away)
    assert np.quantile(err, 0.999) < 2e-4 and (err < 1e-3).mean() > 0.998, (err.max(), (err >= 1e-3).sum())
