"""Device half of the 4-wide BVH (accel.wide_bvh): closest-hit and any-hit traversal.

One wide node's four child boxes are tested in one straight-line block (the 24 floats of the node
side by side: lo_x[0..3], lo_y[0..3], ..., hi_z[0..3]), the hit children sorted by entry distance
(a five-exchange sorting network) and pushed farthest first, each with its entry distance, so a
popped entry farther than the closest hit so far is dropped unvisited.  The stack holds
accel.wide_bvh.STACK_SIZE entries; the builder guarantees the tree fits it (no hit lost in a deep
tree, unlike a fixed stack that overflows).

The triangle test is Warp's own watertight test (``intersect_ray_tri_woop``, native/intersect.h,
Woop, Benthin and Wald 2013) written out operation for operation, its FMA-compensated a*b - c*d
emulated in float64 (``_edge``): t is Warp's to the bit.  Where several triangles are met at the same t
(a ray through a shared edge or vertex, coincident surfaces) the lowest triangle index wins, whatever
order the tree visits them in; Warp's binary traversal keeps the first it tests, so there the two may
name different triangles of the tie (tests/stability/test_wide_bvh.py compares hit for hit).
"""

from __future__ import annotations

import functools

import warp as wp

from ..wide_bvh import STACK_SIZE
from ...device.types import WideMesh

_STACK_SIZE = wp.constant(STACK_SIZE)
_IntStack = wp.types.vector(length=STACK_SIZE, dtype=wp.int32)
_FloatStack = wp.types.vector(length=STACK_SIZE, dtype=wp.float32)


@wp.struct
class WideHit:
    """Closest hit of a wide-BVH query: as ``wp.mesh_query_ray``'s result (``face`` the mesh's triangle,
    ``normal`` normalize(cross(b - a, c - a)), as Warp's)."""

    result: bool
    t: float
    u: float
    v: float
    face: int
    normal: wp.vec3


@wp.func
def _slab4(boxes: wp.array(dtype=wp.vec4), node: int, o: wp.vec3, inv: wp.vec3, best: float) -> wp.vec4:
    """Entry distances of the ray into the four child boxes of wide node ``node`` (inf: missed, or entered
    beyond best; a box entered at best itself may hold a tie), Warp's slab test (hit when t_far >= max(t_near, 0)) on four lanes at once: the six
    vec4 loads and the componentwise arithmetic are what clang's vectoriser turns into packed SIMD."""
    b = node * 6
    ox = wp.vec4(o[0])
    oy = wp.vec4(o[1])
    oz = wp.vec4(o[2])
    x1 = (boxes[b] - ox) * inv[0]
    y1 = (boxes[b + 1] - oy) * inv[1]
    z1 = (boxes[b + 2] - oz) * inv[2]
    x2 = (boxes[b + 3] - ox) * inv[0]
    y2 = (boxes[b + 4] - oy) * inv[1]
    z2 = (boxes[b + 5] - oz) * inv[2]
    t_near = wp.max(wp.max(wp.max(wp.min(x1, x2), wp.min(y1, y2)), wp.min(z1, z2)), wp.vec4(0.0))
    t_far = wp.min(wp.min(wp.max(x1, x2), wp.max(y1, y2)), wp.max(z1, z2))
    inf = float(wp.inf)
    return wp.vec4(wp.where(t_far[0] >= t_near[0] and t_near[0] <= best, t_near[0], inf),
                   wp.where(t_far[1] >= t_near[1] and t_near[1] <= best, t_near[1], inf),
                   wp.where(t_far[2] >= t_near[2] and t_near[2] <= best, t_near[2], inf),
                   wp.where(t_far[3] >= t_near[3] and t_near[3] <= best, t_near[3], inf))


@wp.func
def _edge(ax: float, ay: float, bx: float, by: float) -> float:
    """ax * by - ay * bx as Warp's ``diff_product`` (native/intersect.h): ``fmaf(ax, by, -cd) + fmaf(-ay, bx, cd)``
    with cd = ay * bx.  Warp's Python has no fma: a product of two float32 is exact in float64, so each fmaf is
    one float64 expression rounded to float32 (the second exactly, the first rounded twice, which differs
    from one rounding only when the float64 result falls on a float32 halfway point)."""
    cd = ay * bx
    diff = float(wp.float64(ax) * wp.float64(by) - wp.float64(cd))
    err = float(wp.float64(cd) - wp.float64(ay) * wp.float64(bx))
    return diff + err


@wp.func
def _edge64(ax: float, ay: float, bx: float, by: float) -> float:
    return float(wp.float64(ax) * wp.float64(by) - wp.float64(ay) * wp.float64(bx))


@wp.func
def tri_woop(o: wp.vec3, kx: int, ky: int, kz: int, shear: wp.vec3, a: wp.vec3, b: wp.vec3, c: wp.vec3) -> wp.vec3:
    """(t, u, v) of the ray at triangle (a, b, c), t = -1 on a miss: Warp's intersect_ray_tri_woop
    with the ray's precomputed axes and shear (Sx, Sy, Sz)."""
    aa = a - o
    bb = b - o
    cc = c - o
    ax = aa[kx] - shear[0] * aa[kz]
    ay = aa[ky] - shear[1] * aa[kz]
    bx = bb[kx] - shear[0] * bb[kz]
    by = bb[ky] - shear[1] * bb[kz]
    cx = cc[kx] - shear[0] * cc[kz]
    cy = cc[ky] - shear[1] * cc[kz]
    u = _edge(cx, cy, bx, by)
    v = _edge(ax, ay, cx, cy)
    w = _edge(bx, by, ax, ay)
    if u == 0.0 or v == 0.0 or w == 0.0:
        u = _edge64(cx, cy, bx, by)
        v = _edge64(ax, ay, cx, cy)
        w = _edge64(bx, by, ax, ay)
    if (u < 0.0 or v < 0.0 or w < 0.0) and (u > 0.0 or v > 0.0 or w > 0.0):
        return wp.vec3(-1.0, 0.0, 0.0)
    det = u + v + w
    if det == 0.0:
        return wp.vec3(-1.0, 0.0, 0.0)
    tt = u * (shear[2] * aa[kz]) + v * (shear[2] * bb[kz]) + w * (shear[2] * cc[kz])
    if (det < 0.0 and tt > 0.0) or (det > 0.0 and tt < 0.0):  # T and det of different signs: behind
        return wp.vec3(-1.0, 0.0, 0.0)
    r = 1.0 / det
    return wp.vec3(tt * r, u * r, v * r)


@functools.cache
def make_wide_query(any_hit: bool):
    """``query(mesh: WideMesh, o, d, t_max) -> WideHit``: closest hit with 0 <= t < t_max, or with
    ``any_hit`` the first hit found (``result`` only)."""

    @wp.func
    def query(m: WideMesh, o: wp.vec3, d: wp.vec3, t_max: float) -> WideHit:
        sd = wp.vec3(wp.where(d[0] == 0.0, 1.0e-20, d[0]), wp.where(d[1] == 0.0, 1.0e-20, d[1]),
                     wp.where(d[2] == 0.0, 1.0e-20, d[2]))
        inv = wp.vec3(1.0 / sd[0], 1.0 / sd[1], 1.0 / sd[2])
        kz = int(0)
        if wp.abs(d[1]) > wp.abs(d[0]):
            kz = 1
        if wp.abs(d[2]) > wp.abs(d[kz]):
            kz = 2
        kx = (kz + 1) % 3
        ky = (kx + 1) % 3
        if d[kz] < 0.0:
            tmp = kx
            kx = ky
            ky = tmp
        shear = wp.vec3(d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz])
        hit = WideHit()
        hit.result = False
        hit.t = t_max
        hit.face = -1
        best_j = int(-1)
        refs = _IntStack()
        dist = _FloatStack()
        refs[0] = 0
        dist[0] = -1.0
        sp = int(1)
        while sp > 0:
            sp -= 1
            ref = refs[sp]
            if dist[sp] > hit.t:  # entered beyond the closest hit (at it: a tie may be inside)
                continue
            if ref >= 0:
                ts = _slab4(m.boxes, ref, o, inv, hit.t)
                t0 = ts[0]
                t1 = ts[1]
                t2 = ts[2]
                t3 = ts[3]
                c = ref * 4
                r0 = m.children[c]
                r1 = m.children[c + 1]
                r2 = m.children[c + 2]
                r3 = m.children[c + 3]
                if wp.static(not any_hit):  # closest hit: nearest child on top; any hit takes them as they come
                    # sort (t, r) ascending: exchanges (0,1) (2,3) (0,2) (1,3) (1,2)
                    if t1 < t0:
                        tt = t0
                        t0 = t1
                        t1 = tt
                        rr = r0
                        r0 = r1
                        r1 = rr
                    if t3 < t2:
                        tt = t2
                        t2 = t3
                        t3 = tt
                        rr = r2
                        r2 = r3
                        r3 = rr
                    if t2 < t0:
                        tt = t0
                        t0 = t2
                        t2 = tt
                        rr = r0
                        r0 = r2
                        r2 = rr
                    if t3 < t1:
                        tt = t1
                        t1 = t3
                        t3 = tt
                        rr = r1
                        r1 = r3
                        r3 = rr
                    if t2 < t1:
                        tt = t1
                        t1 = t2
                        t2 = tt
                        rr = r1
                        r1 = r2
                        r2 = rr
                if t3 <= hit.t and t3 < float(wp.inf):  # misses and empty slots (inf) are never pushed
                    refs[sp] = r3
                    dist[sp] = t3
                    sp += 1
                if t2 <= hit.t and t2 < float(wp.inf):
                    refs[sp] = r2
                    dist[sp] = t2
                    sp += 1
                if t1 <= hit.t and t1 < float(wp.inf):
                    refs[sp] = r1
                    dist[sp] = t1
                    sp += 1
                if t0 <= hit.t and t0 < float(wp.inf):
                    refs[sp] = r0
                    dist[sp] = t0
                    sp += 1
            elif ref < -1:
                code = -2 - ref
                start = code >> 3
                for j in range(start, start + (code & 7)):
                    r = tri_woop(o, kx, ky, kz, shear, m.tri_points[3 * j], m.tri_points[3 * j + 1],
                                 m.tri_points[3 * j + 2])
                    # a tie (an edge or vertex shared by triangles met at the same t) goes to the lowest
                    # triangle index, whatever the order the tree visits them in
                    if r[0] >= 0.0 and (r[0] < hit.t or (r[0] == hit.t and best_j >= 0
                                                          and m.tri_face[j] < m.tri_face[best_j])):
                        hit.t = r[0]
                        hit.u = r[1]
                        hit.v = r[2]
                        best_j = j
                        if wp.static(any_hit):
                            hit.result = True
                            return hit
        if best_j >= 0:
            hit.result = True
            hit.face = m.tri_face[best_j]
            a = m.tri_points[3 * best_j]
            hit.normal = wp.normalize(wp.cross(m.tri_points[3 * best_j + 1] - a, m.tri_points[3 * best_j + 2] - a))
        return hit

    return query


wide_closest_hit = make_wide_query(False)
wide_any_hit = make_wide_query(True)


@wp.func
def fast_closest(wide_on: int, wide: WideMesh, mesh: wp.uint64, o: wp.vec3, d: wp.vec3, t_max: float) -> WideHit:
    """Closest hit in one mesh through its wide BVH (``wide_on``) or ``wp.mesh_query_ray`` (the same fields)."""
    if wide_on != 0:
        return wide_closest_hit(wide, o, d, t_max)
    q = wp.mesh_query_ray(mesh, o, d, t_max)
    h = WideHit()
    h.result = q.result
    h.t = q.t
    h.u = q.u
    h.v = q.v
    h.face = q.face
    h.normal = q.normal
    return h


@wp.func
def fast_any(wide_on: int, wide: WideMesh, mesh: wp.uint64, o: wp.vec3, d: wp.vec3, t_max: float) -> bool:
    """Any hit in one mesh through its wide BVH (``wide_on``) or ``wp.mesh_query_ray_anyhit``."""
    if wide_on != 0:
        return wide_any_hit(wide, o, d, t_max).result
    return wp.mesh_query_ray_anyhit(mesh, o, d, t_max)
