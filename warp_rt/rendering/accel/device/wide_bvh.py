"""Device half of the 4-wide BVH (accel.wide_bvh): closest-hit and any-hit traversal.

One wide node's four child boxes are tested in one straight-line block (the 24 floats of the node
side by side: lo_x[0..3], lo_y[0..3], ..., hi_z[0..3]), the hit children sorted by entry distance
(a five-exchange sorting network) and pushed farthest first, each with its entry distance, so a
popped entry farther than the closest hit so far is dropped unvisited.  The stack holds
accel.wide_bvh.STACK_SIZE entries; the builder guarantees the tree fits it (no hit lost in a deep
tree, unlike a fixed stack that overflows).

The triangle test is Warp's own watertight test (``intersect_ray_tri_woop``, native/intersect.h,
Woop, Benthin and Wald 2013) written out operation for operation: t is Warp's to the bit.  Its
FMA-compensated a*b - c*d (``diff_product``) is emulated in float64 in the Warp-language query (``_edge``: Warp's
Python has no fma) and is the fused multiply-add itself in the native ones (``fmaf``; on four and sixteen lanes
``__builtin_elementwise_fma``: 7% faster packets than the float64 emulation, docs/performance-levers.md); the two
differ only where the float64 result falls on a float32 halfway point, which no test ray meets (the tests
compare them bit for bit, and both with ``wp.mesh_query_ray``).  Where several triangles are met at the same t
(a ray through a shared edge or vertex, coincident surfaces) the lowest triangle index wins, whatever
order the tree visits them in; Warp's binary traversal keeps the first it tests, so there the two may
name different triangles of the tie (tests/stability/test_wide_bvh.py compares hit for hit).

The queries the scene query uses (``wide_closest_hit``, ``wide_any_hit``) are that traversal written out in
native code (``make_native_query``: a ``wp.func_native`` C++ snippet on clang's 4-lane vector types, a leaf's
triangles four at a time), the same operations in the same order, so the same hits bit for bit; Warp's code
for the Python version keeps its vector temporaries in memory and tests lanes one by one (~1.4x slower,
tools/bench_wide_traversal.py, docs/performance-levers.md).  ``make_wide_query`` stays as the reference the
tests compare against.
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


#: The slab test every native traversal shares (the one-ray node test and traversal below, device.wide_packet's
#: packets on 4 and 16 lanes, CUDA's per-lane loops), written once so that every site runs the same operations in
#: the same order: Warp's NaN-aware min/max (native/builtin.h ``_wp_native_fmin``: ``a <= b ? a : (b == b ? b :
#: a)``); ``WRT_SLAB(T, zero, x1, y1, z1, x2, y2, z2, tn, tf)``, the entry and exit distances ``tn``, ``tf`` (type
#: ``T``: float or a clang vector) of the boxes whose slab distances are x1 .. z2, tn clamped at ``zero``; and
#: ``WRT_BOXES(p)``, a node's 24 floats (min x, y, z and max x, y, z of its four children) as six 4-lane vectors
#: ``lx`` .. ``hz``.  A snippet splices ``WRT_SLAB_MACROS`` in where it starts and ``WRT_SLAB_UNDEF`` where it ends.
_SLAB_MACROS = r"""
#define WRT_FMIN(a, b) ((a) <= (b) ? (a) : ((b) == (b) ? (b) : (a)))
#define WRT_FMAX(a, b) ((a) >= (b) ? (a) : ((b) == (b) ? (b) : (a)))
#define WRT_SLAB(T, zero, x1, y1, z1, x2, y2, z2, tn, tf) \
    const T tn##_a0 = WRT_FMIN(x1, x2), tn##_a1 = WRT_FMIN(y1, y2), tn##_a2 = WRT_FMIN(z1, z2); \
    const T tf##_b0 = WRT_FMAX(x1, x2), tf##_b1 = WRT_FMAX(y1, y2), tf##_b2 = WRT_FMAX(z1, z2); \
    const T tn##_m01 = WRT_FMAX(tn##_a0, tn##_a1), tn##_m012 = WRT_FMAX(tn##_m01, tn##_a2); \
    const T tn = WRT_FMAX(tn##_m012, zero); \
    const T tf##_n01 = WRT_FMIN(tf##_b0, tf##_b1); \
    const T tf = WRT_FMIN(tf##_n01, tf##_b2);
#define WRT_BOXES(p) wrt_f4 lx, ly, lz, hx, hy, hz; \
    __builtin_memcpy(&lx, p, 16); __builtin_memcpy(&ly, p + 4, 16); __builtin_memcpy(&lz, p + 8, 16); \
    __builtin_memcpy(&hx, p + 12, 16); __builtin_memcpy(&hy, p + 16, 16); __builtin_memcpy(&hz, p + 20, 16);
"""
_SLAB_UNDEF = r"""
#undef WRT_FMIN
#undef WRT_FMAX
#undef WRT_SLAB
#undef WRT_BOXES
"""


#: _slab4 as native code (``wp.func_native``): the same operations, the same order, Warp's NaN-aware min/max
#: (native/builtin.h ``_wp_native_fmin``: ``a <= b ? a : (b == b ? b : a)``) on clang's 4-lane vector type, so
#: the result is _slab4's bit for bit (tests/stability/test_wide_bvh.py).  Warp's own code for _slab4 keeps each
#: vec4 temporary in memory and tests the lanes one by one (~700 scalar instructions per node in the object
#: code); this one is ~40 packed ones (vsubps, vmulps, vcmpleps, vblendmps) and runs ~4.8x faster per node
#: (tools/bench_wide_traversal.py).  On CUDA (where the wide BVH is not used) it is the same code per lane.
_SLAB4_NATIVE = r"""
WRT_SLAB_MACROS
#if defined(__CUDA_ARCH__)
    wp::vec4 r;
    const int b = node * 6;
    for (int k = 0; k < 4; ++k) {
        const float x1 = (boxes[b][k] - o[0]) * inv[0], y1 = (boxes[b + 1][k] - o[1]) * inv[1];
        const float z1 = (boxes[b + 2][k] - o[2]) * inv[2], x2 = (boxes[b + 3][k] - o[0]) * inv[0];
        const float y2 = (boxes[b + 4][k] - o[1]) * inv[1], z2 = (boxes[b + 5][k] - o[2]) * inv[2];
        WRT_SLAB(float, 0.0f, x1, y1, z1, x2, y2, z2, tn, tf)
        r[k] = (tf >= tn && tn <= best) ? tn : INFINITY;
    }
#else
    typedef float wrt_f4 __attribute__((ext_vector_type(4)));
    const float* p = reinterpret_cast<const float*>(&boxes[node * 6]);
    WRT_BOXES(p)
    const float ox = o[0], oy = o[1], oz = o[2], ix = inv[0], iy = inv[1], iz = inv[2];
    const wrt_f4 x1 = (lx - ox) * ix, y1 = (ly - oy) * iy, z1 = (lz - oz) * iz;
    const wrt_f4 x2 = (hx - ox) * ix, y2 = (hy - oy) * iy, z2 = (hz - oz) * iz;
    const wrt_f4 zero = 0.0f, inf = INFINITY;
    WRT_SLAB(wrt_f4, zero, x1, y1, z1, x2, y2, z2, tn, tf)
    const wrt_f4 v = (tf >= tn && tn <= best) ? tn : inf;
    const wp::vec4 r(v[0], v[1], v[2], v[3]);
#endif
WRT_SLAB_UNDEF
    return r;
""".replace("WRT_SLAB_MACROS", _SLAB_MACROS).replace("WRT_SLAB_UNDEF", _SLAB_UNDEF)


@wp.func_native(_SLAB4_NATIVE)
def slab4(boxes: wp.array(dtype=wp.vec4), node: int, o: wp.vec3, inv: wp.vec3, best: float) -> wp.vec4:
    """_slab4 in packed SIMD code (see _SLAB4_NATIVE): the same result bit for bit."""
    ...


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


#: tri_woop in C++ (a lambda of the native snippets): the same operations in the same order (the snippets turn FMA
#: contraction off; diff_product's fmaf is Warp's own, which tri_woop emulates), t, u, v as tri_woop's bit for bit
#: (see the module docstring); false on a miss.
_TRI_WOOP_NATIVE = r"""
#define WRT_SOA_TRI(name, j) wp::vec3 name[3]; { \
        const float* q_ = reinterpret_cast<const float*>(wp::address(tri_soa, ((j) >> 2) * 9)) + ((j) & 3); \
        name[0] = wp::vec3(q_[0], q_[4], q_[8]); name[1] = wp::vec3(q_[12], q_[16], q_[20]); \
        name[2] = wp::vec3(q_[24], q_[28], q_[32]); }
    auto wrt_tri = [](const wp::vec3* tp, const float ox, const float oy, const float oz, const int kx, const int ky,
                      const int kz, const float shx, const float shy, const float shz, float& t, float& u,
                      float& v) -> bool {
        const float ax0 = tp[0][0] - ox, ax1 = tp[0][1] - oy, ax2 = tp[0][2] - oz;
        const float bx0 = tp[1][0] - ox, bx1 = tp[1][1] - oy, bx2 = tp[1][2] - oz;
        const float cx0 = tp[2][0] - ox, cx1 = tp[2][1] - oy, cx2 = tp[2][2] - oz;
        const float aa[3] = {ax0, ax1, ax2}, bb[3] = {bx0, bx1, bx2}, cc[3] = {cx0, cx1, cx2};
        const float Ax = aa[kx] - shx * aa[kz], Ay = aa[ky] - shy * aa[kz];
        const float Bx = bb[kx] - shx * bb[kz], By = bb[ky] - shy * bb[kz];
        const float Cx = cc[kx] - shx * cc[kz], Cy = cc[ky] - shy * cc[kz];
        // Warp's diff_product (native/intersect.h) with its fmaf (tri_woop's _edge emulates it in float64)
        float cd = Cy * Bx;
        float U = fmaf(Cx, By, -cd) + fmaf(-Cy, Bx, cd);
        cd = Ay * Cx;
        float V = fmaf(Ax, Cy, -cd) + fmaf(-Ay, Cx, cd);
        cd = By * Ax;
        float W = fmaf(Bx, Ay, -cd) + fmaf(-By, Ax, cd);
        if (U == 0.0f || V == 0.0f || W == 0.0f) {
            U = (float)((double)Cx * (double)By - (double)Cy * (double)Bx);
            V = (float)((double)Ax * (double)Cy - (double)Ay * (double)Cx);
            W = (float)((double)Bx * (double)Ay - (double)By * (double)Ax);
        }
        if ((U < 0.0f || V < 0.0f || W < 0.0f) && (U > 0.0f || V > 0.0f || W > 0.0f)) return false;
        const float det = U + V + W;
        if (det == 0.0f) return false;
        const float Az = shz * aa[kz], Bz = shz * bb[kz], Cz = shz * cc[kz];
        const float ua = U * Az, vb = V * Bz, wc = W * Cz;
        const float uv = ua + vb;
        const float T = uv + wc;
        if ((det < 0.0f && T > 0.0f) || (det > 0.0f && T < 0.0f)) return false;
        const float rd = 1.0f / det;
        t = T * rd;
        u = U * rd;
        v = V * rd;
        return true;
    };
"""

#: tri_woop on four lanes (CPU; clang vector types): four (triangle, ray) pairs sharing the ray's axes x, y, z,
#: the vertices already less the origins; the same operations as _TRI_WOOP_NATIVE, so lane by lane the same t, u,
#: v.  Returns the lanes that miss (-1) and the others' t, u, v.  Used for a leaf's triangles against one ray
#: (make_native_query) and for one triangle against a packet's four rays (device.wide_packet).
_TRI4_NATIVE = r"""
#define WRT_ANY(m) (m[0] | m[1] | m[2] | m[3])
    typedef float wrt_v4 __attribute__((ext_vector_type(4)));
    typedef double wrt_d4 __attribute__((ext_vector_type(4)));
    typedef int wrt_m4 __attribute__((ext_vector_type(4)));
    auto wrt_tri4 = [](const wrt_v4* aa, const wrt_v4* bb, const wrt_v4* cc, const int x, const int y, const int z,
                       const wrt_v4 SX, const wrt_v4 SY, const wrt_v4 SZ, wrt_v4& tv, wrt_v4& uu,
                       wrt_v4& vv) -> wrt_m4 {
        const wrt_v4 Ax = aa[x] - SX * aa[z], Ay = aa[y] - SY * aa[z];
        const wrt_v4 Bx = bb[x] - SX * bb[z], By = bb[y] - SY * bb[z];
        const wrt_v4 Cx = cc[x] - SX * cc[z], Cy = cc[y] - SY * cc[z];
#define WRT_D(v) __builtin_convertvector(v, wrt_d4)
#define WRT_F(v) __builtin_convertvector(v, wrt_v4)
        // Warp's diff_product with its fmaf on every lane (a fused multiply-add: one rounding)
        wrt_v4 cd = Cy * Bx;
        wrt_v4 U = __builtin_elementwise_fma(Cx, By, -cd) + __builtin_elementwise_fma(-Cy, Bx, cd);
        cd = Ay * Cx;
        wrt_v4 V = __builtin_elementwise_fma(Ax, Cy, -cd) + __builtin_elementwise_fma(-Ay, Cx, cd);
        cd = By * Ax;
        wrt_v4 W = __builtin_elementwise_fma(Bx, Ay, -cd) + __builtin_elementwise_fma(-By, Ax, cd);
        const wrt_m4 zero = (U == 0.0f) || (V == 0.0f) || (W == 0.0f);
        if (WRT_ANY(zero)) {
            U = zero ? WRT_F(WRT_D(Cx) * WRT_D(By) - WRT_D(Cy) * WRT_D(Bx)) : U;
            V = zero ? WRT_F(WRT_D(Ax) * WRT_D(Cy) - WRT_D(Ay) * WRT_D(Cx)) : V;
            W = zero ? WRT_F(WRT_D(Bx) * WRT_D(Ay) - WRT_D(By) * WRT_D(Ax)) : W;
        }
#undef WRT_D
#undef WRT_F
        const wrt_v4 det = U + V + W;
        const wrt_v4 Az = SZ * aa[z], Bz = SZ * bb[z], Cz = SZ * cc[z];
        const wrt_v4 ua = U * Az, vb = V * Bz, wc = W * Cz;
        const wrt_v4 uv = ua + vb;
        const wrt_v4 T = uv + wc;
        const wrt_m4 miss = (((U < 0.0f) || (V < 0.0f) || (W < 0.0f)) && ((U > 0.0f) || (V > 0.0f) || (W > 0.0f)))
                            || (det == 0.0f) || ((det < 0.0f) && (T > 0.0f)) || ((det > 0.0f) && (T < 0.0f));
        const wrt_v4 rd = 1.0f / det;
        tv = T * rd;
        uu = U * rd;
        vv = V * rd;
        return miss;
    };
#undef WRT_ANY
"""

#: _TRI4_NATIVE on sixteen lanes (``wrt_tri16``; AVX-512 holds them in one register; the float64 fallback's in two):
#: the packet traversal's four rays against a block of four triangles at once (device.wide_packet).
_TRI16_NATIVE = (_TRI4_NATIVE.replace("wrt_v4", "wrt_v16").replace("wrt_d4", "wrt_d16").replace("wrt_m4", "wrt_m16")
                 .replace("ext_vector_type(4)", "ext_vector_type(16)").replace("wrt_tri4", "wrt_tri16")
                 .replace("(m[0] | m[1] | m[2] | m[3])", "(__builtin_reduce_or(m) != 0)"))

#: The whole wide-BVH traversal as native code: the Warp-language query below (slab4 for the boxes, tri_woop
#: for the triangles) written out in C++, operation for operation and in the same order (no contraction into
#: FMAs: ``#pragma clang fp contract(off)``), so t, u, v and the triangle are the Warp-language query's bit for
#: bit (tests/stability/test_wide_bvh.py compares them).  What it saves is Warp's code around the arithmetic:
#: the stack is a plain uninitialised C array (Warp zeroes a vector of STACK_SIZE entries per query), the
#: vector temporaries stay in registers.  Returns (t, u, v, j): j the leaf-ordered triangle as a float (exact
#: below 2^24 triangles; accel.wide_bvh.WIDE_MAX_TRIANGLES is 4M), -1 on a miss.
_TRAVERSE_NATIVE = r"""
{
#if !defined(__CUDA_ARCH__)
#pragma clang fp contract(off)
#endif
WRT_SLAB_MACROS
#define WRT_SWAP(i, k) if (t##k < t##i) { const float tt = t##i; t##i = t##k; t##k = tt; const int rr = r##i; r##i = r##k; r##k = rr; }
    const float sdx = d[0] == 0.0f ? 1.0e-20f : d[0];
    const float sdy = d[1] == 0.0f ? 1.0e-20f : d[1];
    const float sdz = d[2] == 0.0f ? 1.0e-20f : d[2];
    const float ix = 1.0f / sdx, iy = 1.0f / sdy, iz = 1.0f / sdz;
    const float ox = o[0], oy = o[1], oz = o[2];
    int kz = 0;
    if (fabsf(d[1]) > fabsf(d[0])) kz = 1;
    if (fabsf(d[2]) > fabsf(d[kz])) kz = 2;
    int kx = (kz + 1) % 3;
    int ky = (kx + 1) % 3;
    if (d[kz] < 0.0f) { const int tmp = kx; kx = ky; ky = tmp; }
    const float shx = d[kx] / d[kz], shy = d[ky] / d[kz], shz = 1.0f / d[kz];
WRT_TRI_WOOP
#if !defined(__CUDA_ARCH__)
WRT_TRI4
#endif
    float best = t_max, bu = 0.0f, bv = 0.0f;
    int bj = -1;
    int refs[WRT_WIDE_STACK];
    float dist[WRT_WIDE_STACK];
    refs[0] = 0;
    dist[0] = -1.0f;
    int sp = 1;
    while (sp > 0) {
        --sp;
        const int ref = refs[sp];
        if (dist[sp] > best) continue;
        if (ref >= 0) {
            float t0, t1, t2, t3;
#if defined(__CUDA_ARCH__)
            float tv[4];
            for (int k = 0; k < 4; ++k) {
                const int b = ref * 6;
                const float x1 = (wp::index(boxes, b)[k] - ox) * ix, y1 = (wp::index(boxes, b + 1)[k] - oy) * iy;
                const float z1 = (wp::index(boxes, b + 2)[k] - oz) * iz, x2 = (wp::index(boxes, b + 3)[k] - ox) * ix;
                const float y2 = (wp::index(boxes, b + 4)[k] - oy) * iy, z2 = (wp::index(boxes, b + 5)[k] - oz) * iz;
                WRT_SLAB(float, 0.0f, x1, y1, z1, x2, y2, z2, tn, tf)
                tv[k] = (tf >= tn && tn <= best) ? tn : INFINITY;
            }
            t0 = tv[0]; t1 = tv[1]; t2 = tv[2]; t3 = tv[3];
#else
            typedef float wrt_f4 __attribute__((ext_vector_type(4)));
            const float* p = reinterpret_cast<const float*>(wp::address(boxes, ref * 6));
            WRT_BOXES(p)
            const wrt_f4 x1 = (lx - ox) * ix, y1 = (ly - oy) * iy, z1 = (lz - oz) * iz;
            const wrt_f4 x2 = (hx - ox) * ix, y2 = (hy - oy) * iy, z2 = (hz - oz) * iz;
            const wrt_f4 zero = 0.0f, inf = INFINITY;
            WRT_SLAB(wrt_f4, zero, x1, y1, z1, x2, y2, z2, tn, tf)
            const wrt_f4 tv = (tf >= tn && tn <= best) ? tn : inf;
            t0 = tv[0]; t1 = tv[1]; t2 = tv[2]; t3 = tv[3];
#endif
            const int* cp = wp::address(children, ref * 4);
            int r0 = cp[0], r1 = cp[1], r2 = cp[2], r3 = cp[3];
            if (!any_hit) {
                WRT_SWAP(0, 1) WRT_SWAP(2, 3) WRT_SWAP(0, 2) WRT_SWAP(1, 3) WRT_SWAP(1, 2)
            }
            if (t3 <= best && t3 < INFINITY) { refs[sp] = r3; dist[sp] = t3; ++sp; }
            if (t2 <= best && t2 < INFINITY) { refs[sp] = r2; dist[sp] = t2; ++sp; }
            if (t1 <= best && t1 < INFINITY) { refs[sp] = r1; dist[sp] = t1; ++sp; }
            if (t0 <= best && t0 < INFINITY) { refs[sp] = r0; dist[sp] = t0; ++sp; }
        } else if (ref < -1) {
            const int code = -2 - ref;
            const int start = code >> 3, end = start + (code & 7);
#if defined(__CUDA_ARCH__)
            for (int j = start; j < end; ++j) {
                float t, u, v;
                WRT_SOA_TRI(tp, j)
                if (!wrt_tri(tp, ox, oy, oz, kx, ky, kz, shx, shy, shz, t, u, v)) continue;
                if (t >= 0.0f && (t < best || (t == best && bj >= 0 && wp::index(tri_face, j) < wp::index(tri_face, bj)))) {
                    best = t;
                    bu = u;
                    bv = v;
                    bj = j;
                    if (any_hit) return wp::vec4(best, bu, bv, (float)bj);
                }
            }
#else
            // four of the leaf's triangles at a time on four lanes, then taken in order as the scalar loop does
            const wrt_v4 SX = shx, SY = shy, SZ = shz;
            for (int j0 = start; j0 < end; j0 += 4) {
                const int cnt = end - j0 < 4 ? end - j0 : 4;
                wrt_v4 aa[3], bb[3], cc[3];
                // the block's nine vectors (leaves start at multiples of 4)
                const float* q = reinterpret_cast<const float*>(wp::address(tri_soa, (j0 >> 2) * 9));
                __builtin_memcpy(&aa[0], q, 16); __builtin_memcpy(&aa[1], q + 4, 16); __builtin_memcpy(&aa[2], q + 8, 16);
                __builtin_memcpy(&bb[0], q + 12, 16); __builtin_memcpy(&bb[1], q + 16, 16);
                __builtin_memcpy(&bb[2], q + 20, 16); __builtin_memcpy(&cc[0], q + 24, 16);
                __builtin_memcpy(&cc[1], q + 28, 16); __builtin_memcpy(&cc[2], q + 32, 16);
                aa[0] -= ox; aa[1] -= oy; aa[2] -= oz; bb[0] -= ox; bb[1] -= oy; bb[2] -= oz;
                cc[0] -= ox; cc[1] -= oy; cc[2] -= oz;
                wrt_v4 tv, uu, vv;
                const wrt_m4 miss = wrt_tri4(aa, bb, cc, kx, ky, kz, SX, SY, SZ, tv, uu, vv);
                {  // no lane can change the hit (most blocks): skip the lane-by-lane updates below
                    const wrt_m4 slot = {0, 1, 2, 3};
                    const wrt_m4 cand = (miss == 0) & (slot < cnt) & (tv >= 0.0f) & (tv <= best);
                    if ((cand[0] | cand[1] | cand[2] | cand[3]) == 0) continue;
                }
                for (int l = 0; l < cnt; ++l) {
                    if (miss[l]) continue;
                    const int j = j0 + l;
                    const float t = tv[l];
                    if (t >= 0.0f && (t < best || (t == best && bj >= 0 && wp::index(tri_face, j) < wp::index(tri_face, bj)))) {
                        best = t;
                        bu = uu[l];
                        bv = vv[l];
                        bj = j;
                        if (any_hit) return wp::vec4(best, bu, bv, (float)bj);
                    }
                }
            }
#endif
        }
    }
WRT_SLAB_UNDEF
#undef WRT_SWAP
    return wp::vec4(best, bu, bv, (float)bj);
}
""".replace("WRT_WIDE_STACK", str(STACK_SIZE)).replace("WRT_TRI_WOOP", _TRI_WOOP_NATIVE).replace("WRT_TRI4", _TRI4_NATIVE)
_TRAVERSE_NATIVE = _TRAVERSE_NATIVE.replace("WRT_SLAB_MACROS", _SLAB_MACROS).replace("WRT_SLAB_UNDEF", _SLAB_UNDEF)


@wp.func_native(_TRAVERSE_NATIVE)
def wide_traverse(boxes: wp.array(dtype=wp.vec4), children: wp.array(dtype=int), tri_face: wp.array(dtype=int),
                  tri_soa: wp.array(dtype=wp.vec4), o: wp.vec3, d: wp.vec3, t_max: float, any_hit: int) -> wp.vec4:
    """(t, u, v, j) of the closest hit (``any_hit`` 0) or the first hit found: see _TRAVERSE_NATIVE."""
    ...


@wp.func
def soa_vertex(m: WideMesh, j: int, k: int) -> wp.vec3:
    """Vertex ``k`` (0, 1, 2) of leaf-ordered triangle ``j``: lane j % 4 of its block of tri_soa."""
    b = (j >> 2) * 9 + 3 * k
    lane = j & 3
    return wp.vec3(m.tri_soa[b][lane], m.tri_soa[b + 1][lane], m.tri_soa[b + 2][lane])


@wp.func
def soa_normal(m: WideMesh, j: int) -> wp.vec3:
    """normalize(cross(b - a, c - a)) of leaf-ordered triangle ``j`` from tri_soa (the mesh's exact vertices)."""
    b = (j >> 2) * 9
    k = j & 3
    s = m.tri_soa
    a = wp.vec3(s[b][k], s[b + 1][k], s[b + 2][k])
    return wp.normalize(wp.cross(wp.vec3(s[b + 3][k], s[b + 4][k], s[b + 5][k]) - a,
                                 wp.vec3(s[b + 6][k], s[b + 7][k], s[b + 8][k]) - a))


@wp.func
def soa_point(m: WideMesh, j: int, u: float, v: float) -> wp.vec3:
    """The point of barycentrics (u, v) of leaf-ordered triangle ``j`` from tri_soa: ``u a + v b + (1 - u - v) c``,
    traverse.hit_point_object's expression on the same floats (the padded mesh's corners), so its bits."""
    b = (j >> 2) * 9
    k = j & 3
    s = m.tri_soa
    return (u * wp.vec3(s[b][k], s[b + 1][k], s[b + 2][k]) + v * wp.vec3(s[b + 3][k], s[b + 4][k], s[b + 5][k])
            + (1.0 - u - v) * wp.vec3(s[b + 6][k], s[b + 7][k], s[b + 8][k]))


@functools.cache
def make_native_query(any_hit: bool):
    """make_wide_query's query through wide_traverse (the same hits, bit for bit)."""
    flag = 1 if any_hit else 0

    # forced inline: the path kernel compiles with a lower inline threshold (rendering.compile_flags), and a call
    # per ray there cost its render ~10%
    @wp.func(inline=True)
    def query(m: WideMesh, o: wp.vec3, d: wp.vec3, t_max: float) -> WideHit:
        r = wide_traverse(m.boxes, m.children, m.tri_face, m.tri_soa, o, d, t_max, flag)
        hit = WideHit()
        hit.result = False
        hit.t = r[0]
        hit.u = r[1]
        hit.v = r[2]
        hit.face = -1
        j = int(r[3])
        if j >= 0:
            hit.result = True
            if wp.static(not any_hit):
                hit.face = m.tri_face[j]
                hit.normal = soa_normal(m, j)
        return hit

    return query


@functools.cache
def make_wide_query(any_hit: bool, native_slab: bool = True):
    """``query(mesh: WideMesh, o, d, t_max) -> WideHit``: closest hit with 0 <= t < t_max, or with
    ``any_hit`` the first hit found (``result`` only).  ``native_slab``: the child boxes tested by ``slab4``
    (packed SIMD) rather than ``_slab4`` (Warp's code for the same operations; kept for the benchmark)."""
    node_test = slab4 if native_slab else _slab4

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
                ts = node_test(m.boxes, ref, o, inv, hit.t)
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
                    r = tri_woop(o, kx, ky, kz, shear, soa_vertex(m, j, 0), soa_vertex(m, j, 1), soa_vertex(m, j, 2))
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
            hit.normal = soa_normal(m, best_j)
        return hit

    return query


#: The queries the scene query uses (device.query through fast_closest / fast_any): the native traversal.
wide_closest_hit = make_native_query(False)
wide_any_hit = make_native_query(True)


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
