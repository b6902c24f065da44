"""Lever 2 of issue 31, packets: four rays traversed together through the 4-wide BVH (accel.wide_bvh), CPU only.

``packet_traverse`` takes four rays (a 2x2 block or a row of four camera pixels) and returns each one's
closest hit: t bit for bit the single-ray traversal's (device.wide_bvh.wide_closest_hit), the same triangle
but in ties at shared edges and vertices (tests/stability/test_wide_bvh.py, assert_traversals_agree).  When
the four share their axes their triangle tests run on four lanes.  ``packet_traverse16`` (what the packet paths
use, accel.wide_bvh.PACKET16) runs the same operations on sixteen lanes: a node's four boxes against the four
rays at once, a leaf's block of four triangles (WideMesh.tri_soa) against them at once; each ray's results are
packet_traverse's bit for bit.  On bench_raycast's 1M-triangle sphere (camera 1024^2, one core) it traces at
172.6 ns per ray against packet_traverse's 199.2 and embree's ~185 (tools/bench_wide_traversal.py,
docs/performance-levers.md section 2b).  The scene query's packet entry (accel.device.query.packet_closest)
hands it the rays of the camera kernels' 2x2 pixel tiles (integrators.shell) and the lidar's sub-rays, through one
wide BVH or through the top level (``packet_objects``: the top-level wp.Bvh walked once for four rays), and the
ray-cast API (accel.device.cast) its own, when ``coherent`` says they are close.  The snippet uses clang's vector
types: on CUDA (where no wide BVH is built, so it is never called) it compiles to a trap.
"""

from __future__ import annotations

import warp as wp

from ..wide_bvh import STACK_SIZE
from ...device.types import WideMesh
from .wide_bvh import _SLAB_MACROS, _SLAB_UNDEF, _TRI16_NATIVE, _TRI4_NATIVE, _TRI_WOOP_NATIVE

#: Lever 2, packets: four rays (a 2x2 pixel block) traversed together in native code.  A node's six box vectors
#: are loaded once for the packet and tested against each ray whose entry distance into it is within that ray's
#: closest hit so far; a child is pushed when any ray enters it (its per-ray entry distances kept with it, inf
#: for the rays that do not), nearest first by the packet's smallest entry distance; a leaf's triangles are
#: loaded once and tested for each ray still in.  Every ray keeps its own closest hit with the single-ray
#: traversal's tie rule (lowest triangle index at equal t), which does not depend on the visiting order, so each
#: ray's t, u, v and triangle are the single-ray traversal's bit for bit.
_PACKET_NATIVE = r"""
{
#if defined(__CUDA_ARCH__)
    // CPU only (clang vector types): no wide BVH is built on CUDA (accel.wide_bvh.wide_allowed), so the packet
    // paths (geom.wide_on) never run there; the kernels that hold them still compile
    __trap();
    return wp::mat44();
#else
#pragma clang fp contract(off)
WRT_SLAB_MACROS
    typedef float wrt_f4 __attribute__((ext_vector_type(4)));
WRT_TRI_WOOP
WRT_TRI4
    const wp::vec3 O[4] = {o0, o1, o2, o3};
    const wp::vec3 D[4] = {d0, d1, d2, d3};
    float ox[4], oy[4], oz[4], ix[4], iy[4], iz[4], shx[4], shy[4], shz[4], best[4], bu[4], bv[4];
    int kx[4], ky[4], kz[4], bj[4];
    wrt_f4 DX, DY, DZ, DKX, DKY, DKZ;
    for (int r = 0; r < 4; ++r) {
        const wp::vec3 d = D[r];
        DX[r] = d[0]; DY[r] = d[1]; DZ[r] = d[2];
        ox[r] = O[r][0]; oy[r] = O[r][1]; oz[r] = O[r][2];
        int z = 0;
        if (fabsf(d[1]) > fabsf(d[0])) z = 1;
        if (fabsf(d[2]) > fabsf(d[z])) z = 2;
        int x = (z + 1) % 3;
        int y = (x + 1) % 3;
        if (d[z] < 0.0f) { const int tmp = x; x = y; y = tmp; }
        kx[r] = x; ky[r] = y; kz[r] = z;
        DKX[r] = d[x]; DKY[r] = d[y]; DKZ[r] = d[z];
        best[r] = t_max[r]; bu[r] = 0.0f; bv[r] = 0.0f; bj[r] = -1;
    }
    {  // the divisions of the four rays at once (IEEE division: the values of one ray at a time)
        const wrt_f4 tiny = 1.0e-20f, one = 1.0f;
        const wrt_f4 ivx = one / ((DX == 0.0f) ? tiny : DX), ivy = one / ((DY == 0.0f) ? tiny : DY);
        const wrt_f4 ivz = one / ((DZ == 0.0f) ? tiny : DZ);
        const wrt_f4 svx = DKX / DKZ, svy = DKY / DKZ, svz = one / DKZ;
        for (int r = 0; r < 4; ++r) {
            ix[r] = ivx[r]; iy[r] = ivy[r]; iz[r] = ivz[r];
            shx[r] = svx[r]; shy[r] = svy[r]; shz[r] = svz[r];
        }
    }
    // the four rays share their axes (as neighbouring pixels do): their triangle tests run as one 4-lane test
    const bool same_axes = kx[1] == kx[0] && kx[2] == kx[0] && kx[3] == kx[0] && kz[1] == kz[0] && kz[2] == kz[0]
                           && kz[3] == kz[0];
    const wrt_f4 OX = {ox[0], ox[1], ox[2], ox[3]}, OY = {oy[0], oy[1], oy[2], oy[3]}, OZ = {oz[0], oz[1], oz[2], oz[3]};
    const wrt_f4 SX = {shx[0], shx[1], shx[2], shx[3]}, SY = {shy[0], shy[1], shy[2], shy[3]};
    const wrt_f4 SZ = {shz[0], shz[1], shz[2], shz[3]};
#if WRT_P16
    // sixteen lanes, lane 4 r + c: ray r against child c (or triangle c of a leaf block)
    typedef float wrt_f16 __attribute__((ext_vector_type(16)));
#define WRT_RAYS16(v) __builtin_shufflevector(v, v, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3)
#define WRT_KIDS16(v) __builtin_shufflevector(v, v, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3)
WRT_TRI16
    const wrt_f4 IX = {ix[0], ix[1], ix[2], ix[3]}, IY = {iy[0], iy[1], iy[2], iy[3]}, IZ = {iz[0], iz[1], iz[2], iz[3]};
    const wrt_f16 OX16 = WRT_RAYS16(OX), OY16 = WRT_RAYS16(OY), OZ16 = WRT_RAYS16(OZ);
    const wrt_f16 IX16 = WRT_RAYS16(IX), IY16 = WRT_RAYS16(IY), IZ16 = WRT_RAYS16(IZ);
    const wrt_f16 SX16 = WRT_RAYS16(SX), SY16 = WRT_RAYS16(SY), SZ16 = WRT_RAYS16(SZ);
    const wrt_f16 zero16 = 0.0f, inf16 = INFINITY;
#endif
    int refs[WRT_STACK];
    wrt_f4 dist[WRT_STACK];
    refs[0] = 0;
    dist[0] = -1.0f;
    int sp = 1;
    const wrt_f4 zero = 0.0f, inf = INFINITY;
    while (sp > 0) {
        --sp;
        const int ref = refs[sp];
        const wrt_f4 de = dist[sp];
        const wrt_f4 bv4 = {best[0], best[1], best[2], best[3]};
        const auto in = de <= bv4;  // the rays still in this entry (dist > best: entered beyond their hit)
        if (!(in[0] | in[1] | in[2] | in[3])) continue;
        if (ref >= 0) {
            const float* p = reinterpret_cast<const float*>(wp::address(boxes, ref * 6));
            WRT_BOXES(p)
            wrt_f4 tc[4];
#if WRT_P16
            {  // the same operations as the loop below, the four rays at once
                const wrt_f16 LX = WRT_KIDS16(lx), LY = WRT_KIDS16(ly), LZ = WRT_KIDS16(lz);
                const wrt_f16 HX = WRT_KIDS16(hx), HY = WRT_KIDS16(hy), HZ = WRT_KIDS16(hz);
                const wrt_f16 x1 = (LX - OX16) * IX16, y1 = (LY - OY16) * IY16, z1 = (LZ - OZ16) * IZ16;
                const wrt_f16 x2 = (HX - OX16) * IX16, y2 = (HY - OY16) * IY16, z2 = (HZ - OZ16) * IZ16;
                WRT_SLAB(wrt_f16, zero16, x1, y1, z1, x2, y2, z2, tn, tf)
                const wrt_f16 B16 = WRT_RAYS16(bv4);
                const auto in16 = WRT_RAYS16(in);
                const wrt_f16 tr = ((in16 != 0) & (tf >= tn) & (tn <= B16)) ? tn : inf16;
                tc[0] = __builtin_shufflevector(tr, tr, 0, 4, 8, 12);
                tc[1] = __builtin_shufflevector(tr, tr, 1, 5, 9, 13);
                tc[2] = __builtin_shufflevector(tr, tr, 2, 6, 10, 14);
                tc[3] = __builtin_shufflevector(tr, tr, 3, 7, 11, 15);
            }
#else
            wrt_f4 tr[4];
            for (int r = 0; r < 4; ++r) {
                if (!in[r]) { tr[r] = inf; continue; }
                const wrt_f4 x1 = (lx - ox[r]) * ix[r], y1 = (ly - oy[r]) * iy[r], z1 = (lz - oz[r]) * iz[r];
                const wrt_f4 x2 = (hx - ox[r]) * ix[r], y2 = (hy - oy[r]) * iy[r], z2 = (hz - oz[r]) * iz[r];
                WRT_SLAB(wrt_f4, zero, x1, y1, z1, x2, y2, z2, tn, tf)
                tr[r] = (tf >= tn && tn <= best[r]) ? tn : inf;
            }
            // per child c: entry distances of the four rays (transpose)
            for (int c = 0; c < 4; ++c) tc[c] = (wrt_f4){tr[0][c], tr[1][c], tr[2][c], tr[3][c]};
#endif
            // the packet's nearest entry as the key
            float key[4];
            int rc[4];
            const int* cp = wp::address(children, ref * 4);
            for (int c = 0; c < 4; ++c) {
                key[c] = WRT_FMIN(WRT_FMIN(tc[c][0], tc[c][1]), WRT_FMIN(tc[c][2], tc[c][3]));
                rc[c] = cp[c];
            }
            const int hits = (key[0] < INFINITY) + (key[1] < INFINITY) + (key[2] < INFINITY) + (key[3] < INFINITY);
            if (hits <= 1) {  // nothing to order (the exchanges below are data-dependent branches)
                for (int c = 0; c < 4; ++c) {
                    if (key[c] < INFINITY) { refs[sp] = rc[c]; dist[sp] = tc[c]; ++sp; }
                }
                continue;
            }
#define WRT_PSWAP(i, k) if (key[k] < key[i]) { const float kk = key[i]; key[i] = key[k]; key[k] = kk; \
    const int rr = rc[i]; rc[i] = rc[k]; rc[k] = rr; const wrt_f4 vv = tc[i]; tc[i] = tc[k]; tc[k] = vv; }
            WRT_PSWAP(0, 1) WRT_PSWAP(2, 3) WRT_PSWAP(0, 2) WRT_PSWAP(1, 3) WRT_PSWAP(1, 2)
#undef WRT_PSWAP
            for (int c = 3; c >= 0; --c) {
                if (key[c] < INFINITY) { refs[sp] = rc[c]; dist[sp] = tc[c]; ++sp; }
            }
        } else if (ref < -1) {
            const int code = -2 - ref;
            const int start = code >> 3, end = start + (code & 7);
#if WRT_P16
            if (same_axes) {  // a block of four triangles (tri_soa) against the four rays: wrt_tri16, the same results
                for (int j0 = start; j0 < end; j0 += 4) {
                    const int cnt = end - j0 < 4 ? end - j0 : 4;
                    const float* q = reinterpret_cast<const float*>(wp::address(tri_soa, (j0 >> 2) * 9));
                    wrt_f4 v[9];
                    __builtin_memcpy(v, q, 144);
                    const wrt_f16 aa[3] = {WRT_KIDS16(v[0]) - OX16, WRT_KIDS16(v[1]) - OY16, WRT_KIDS16(v[2]) - OZ16};
                    const wrt_f16 bb[3] = {WRT_KIDS16(v[3]) - OX16, WRT_KIDS16(v[4]) - OY16, WRT_KIDS16(v[5]) - OZ16};
                    const wrt_f16 cc[3] = {WRT_KIDS16(v[6]) - OX16, WRT_KIDS16(v[7]) - OY16, WRT_KIDS16(v[8]) - OZ16};
                    wrt_f16 tv, uu, vv;
                    const wrt_m16 miss = wrt_tri16(aa, bb, cc, kx[0], ky[0], kz[0], SX16, SY16, SZ16, tv, uu, vv);
                    {  // no lane can change a ray's hit (most blocks): skip the lane-by-lane updates below
                        const wrt_f4 bnow = {best[0], best[1], best[2], best[3]};
                        const wrt_m16 slot = {0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3};
                        const wrt_m16 cand = (miss == 0) & (WRT_RAYS16(in) != 0) & (slot < cnt) & (tv >= 0.0f)
                                             & (tv <= WRT_RAYS16(bnow));
                        if (__builtin_reduce_or(cand) == 0) continue;
                    }
                    for (int r = 0; r < 4; ++r) {
                        if (!in[r]) continue;
                        for (int l = 0; l < cnt; ++l) {
                            if (miss[4 * r + l]) continue;
                            const int j = j0 + l;
                            const float t = tv[4 * r + l];
                            if (t >= 0.0f && (t < best[r] || (t == best[r] && bj[r] >= 0
                                                              && wp::index(tri_face, j) < wp::index(tri_face, bj[r])))) {
                                best[r] = t; bu[r] = uu[4 * r + l]; bv[r] = vv[4 * r + l]; bj[r] = j;
                            }
                        }
                    }
                }
                continue;
            }
#endif
            for (int j = start; j < end; ++j) {
                WRT_SOA_TRI(tp, j)
                if (same_axes) {  // wrt_tri4: the same operations, lane by lane the same results
                    const wrt_f4 aa[3] = {tp[0][0] - OX, tp[0][1] - OY, tp[0][2] - OZ};
                    const wrt_f4 bb[3] = {tp[1][0] - OX, tp[1][1] - OY, tp[1][2] - OZ};
                    const wrt_f4 cc[3] = {tp[2][0] - OX, tp[2][1] - OY, tp[2][2] - OZ};
                    wrt_f4 tv, uu, vv;
                    const wrt_m4 miss = wrt_tri4(aa, bb, cc, kx[0], ky[0], kz[0], SX, SY, SZ, tv, uu, vv);
                    for (int r = 0; r < 4; ++r) {
                        if (!in[r] || miss[r]) continue;
                        const float t = tv[r];
                        if (t >= 0.0f && (t < best[r] || (t == best[r] && bj[r] >= 0
                                                          && wp::index(tri_face, j) < wp::index(tri_face, bj[r])))) {
                            best[r] = t; bu[r] = uu[r]; bv[r] = vv[r]; bj[r] = j;
                        }
                    }
                    continue;
                }
                for (int r = 0; r < 4; ++r) {
                    if (!in[r]) continue;
                    float t, u, v;
                    if (!wrt_tri(tp, ox[r], oy[r], oz[r], kx[r], ky[r], kz[r], shx[r], shy[r], shz[r], t, u, v)) continue;
                    if (t >= 0.0f && (t < best[r] || (t == best[r] && bj[r] >= 0
                                                      && wp::index(tri_face, j) < wp::index(tri_face, bj[r])))) {
                        best[r] = t; bu[r] = u; bv[r] = v; bj[r] = j;
                    }
                }
            }
        }
    }
WRT_SLAB_UNDEF
#if WRT_P16
#undef WRT_RAYS16
#undef WRT_KIDS16
#endif
    return wp::mat44(best[0], bu[0], bv[0], (float)bj[0], best[1], bu[1], bv[1], (float)bj[1],
                     best[2], bu[2], bv[2], (float)bj[2], best[3], bu[3], bv[3], (float)bj[3]);
#endif
}
""".replace("WRT_STACK", str(STACK_SIZE)).replace("WRT_TRI_WOOP", _TRI_WOOP_NATIVE).replace("WRT_TRI4", _TRI4_NATIVE)
_PACKET_NATIVE = (_PACKET_NATIVE.replace("WRT_TRI16", _TRI16_NATIVE).replace("WRT_SLAB_MACROS", _SLAB_MACROS)
                  .replace("WRT_SLAB_UNDEF", _SLAB_UNDEF))


#: Four rays are traced as a packet when their directions are within PACKET_COS of the first's (2.6 degrees)
#: and their origins within PACKET_SPREAD of the scene's diagonal: neighbouring camera pixels and lidar beams;
#: bounce rays and random rays are traced one at a time (as a packet they ran 0.88x, tools/bench_wide_traversal.py).
PACKET_COS = wp.constant(0.999)
PACKET_SPREAD = wp.constant(0.01)


@wp.func
def coherent(size: float, o0: wp.vec3, d0: wp.vec3, o1: wp.vec3, d1: wp.vec3, o2: wp.vec3, d2: wp.vec3, o3: wp.vec3,
             d3: wp.vec3) -> bool:
    """Whether four rays are close enough to share a traversal (PACKET_COS, PACKET_SPREAD; ``size`` the scene's
    diagonal): the cosines and distances compared squared (no square root, no division; the gate only picks
    packet or one ray at a time, whose answers agree)."""
    n0 = wp.dot(d0, d0)
    c1 = wp.dot(d0, d1)
    c2 = wp.dot(d0, d2)
    c3 = wp.dot(d0, d3)
    k = PACKET_COS * PACKET_COS * n0
    near = (c1 > 0.0 and c1 * c1 >= k * wp.dot(d1, d1) and c2 > 0.0 and c2 * c2 >= k * wp.dot(d2, d2)
            and c3 > 0.0 and c3 * c3 >= k * wp.dot(d3, d3))
    r = PACKET_SPREAD * size
    s = wp.max(wp.max(wp.length_sq(o1 - o0), wp.length_sq(o2 - o0)), wp.length_sq(o3 - o0))
    return near and s <= r * r


@wp.func_native(_PACKET_NATIVE.replace("WRT_P16", "1"))
def packet_traverse16(boxes: wp.array(dtype=wp.vec4), children: wp.array(dtype=int), tri_face: wp.array(dtype=int),
                      tri_soa: wp.array(dtype=wp.vec4), o0: wp.vec3, d0: wp.vec3, o1: wp.vec3, d1: wp.vec3,
                      o2: wp.vec3, d2: wp.vec3, o3: wp.vec3, d3: wp.vec3, t_max: wp.vec4) -> wp.mat44:
    """packet_traverse on sixteen lanes: a node's boxes against the four rays at once, a leaf's blocks of four
    triangles (tri_soa) against them at once (accel.wide_bvh.PACKET16); the same results bit for bit."""
    ...


@wp.func_native(_PACKET_NATIVE.replace("WRT_P16", "0"))
def packet_traverse(boxes: wp.array(dtype=wp.vec4), children: wp.array(dtype=int), tri_face: wp.array(dtype=int),
                    tri_soa: wp.array(dtype=wp.vec4), o0: wp.vec3, d0: wp.vec3, o1: wp.vec3, d1: wp.vec3, o2: wp.vec3,
                    d2: wp.vec3, o3: wp.vec3, d3: wp.vec3, t_max: wp.vec4) -> wp.mat44:
    """Rows r = 0..3: (t, u, v, j) of ray r's closest hit with 0 <= t < t_max[r] (j the leaf-ordered triangle,
    -1: none; t is then t_max[r])."""
    ...


def make_four_unit_rows(body: str) -> str:
    """A native snippet returning rows r = 0..3 of a mat44 as the unit vectors (vx, vy, vz)[r] that ``body`` leaves in
    ``wrt_f4 vx, vy, vz`` (clang vectors), normalized four at once as wp::normalize does (native/vec.h): the squared
    length summed in its order, a zero vector left zero.  CPU only: on CUDA it traps, so that the kernels that hold
    it (query.packet_closest: the lidar's, the AOV-only kernel's) still compile there, where no packet path runs."""
    return (r"""
#if defined(__CUDA_ARCH__)
    __trap();
    return wp::mat44();
#else
    typedef float wrt_f4 __attribute__((ext_vector_type(4)));
""" + body + r"""
    wrt_f4 l2 = vx * vx;
    l2 += vy * vy;
    l2 += vz * vz;
    const wrt_f4 l = __builtin_elementwise_sqrt(l2);
    const wrt_f4 zero = 0.0f;
    const wrt_f4 ux = l > 0.0f ? vx / l : zero, uy = l > 0.0f ? vy / l : zero, uz = l > 0.0f ? vz / l : zero;
    return wp::mat44(ux[0], uy[0], uz[0], 0.0f, ux[1], uy[1], uz[1], 0.0f, ux[2], uy[2], uz[2], 0.0f,
                     ux[3], uy[3], uz[3], 0.0f);
#endif
""")


@wp.func_native(make_four_unit_rows(r"""
    wrt_f4 ax, ay, az, bx, by, bz, cx, cy, cz;
    for (int r = 0; r < 4; ++r) {
        const int j = hits.data[r][3] >= 0.0f ? (int)hits.data[r][3] : 0;
        const float* q = reinterpret_cast<const float*>(wp::address(tri_soa, (j >> 2) * 9)) + (j & 3);
        ax[r] = q[0]; ay[r] = q[4]; az[r] = q[8]; bx[r] = q[12]; by[r] = q[16]; bz[r] = q[20];
        cx[r] = q[24]; cy[r] = q[28]; cz[r] = q[32];
    }
    // wp::normalize(wp::cross(b - a, c - a)) (native/vec.h), each expression as written there
    const wrt_f4 ex = bx - ax, ey = by - ay, ez = bz - az, fx = cx - ax, fy = cy - ay, fz = cz - az;
    const wrt_f4 vx = ey * fz - ez * fy;
    const wrt_f4 vy = ez * fx - ex * fz;
    const wrt_f4 vz = ex * fy - ey * fx;
"""))
def packet_soa_normals(tri_soa: wp.array(dtype=wp.vec4), hits: wp.mat44) -> wp.mat44:
    """Rows r = 0..3: soa_normal(j_r) of the packet's hits (j_r = hits[r, 3]; rows of misses are not meaningful,
    slot 0's), the four at once: the divisions and square roots on four lanes (one at a time they cost the packet
    kernel ~10 ns per ray).  The operations of the Warp functions, each expression as written in native/vec.h and
    compiled with the same flags, so the same bits (tests/stability/test_wide_bvh.py)."""
    ...


@wp.func_native(make_four_unit_rows(r"""
    const wrt_f4 nx = {n.data[0][0], n.data[1][0], n.data[2][0], n.data[3][0]};
    const wrt_f4 ny = {n.data[0][1], n.data[1][1], n.data[2][1], n.data[3][1]};
    const wrt_f4 nz = {n.data[0][2], n.data[1][2], n.data[2][2], n.data[3][2]};
    wrt_f4 vx, vy, vz;
    {  // traverse.normal_to_world: Warp's code, one operation per statement (no contraction)
#pragma clang fp contract(off)
        vx = m.data[0][0] * nx + m.data[1][0] * ny + m.data[2][0] * nz;
        vy = m.data[0][1] * nx + m.data[1][1] * ny + m.data[2][1] * nz;
        vz = m.data[0][2] * nx + m.data[1][2] * ny + m.data[2][2] * nz;
    }
"""))
def packet_normals_to_world(n: wp.mat44, m: wp.mat44) -> wp.mat44:
    """Rows r = 0..3: traverse.normal_to_world(m, row r of ``n``), the four at once (the same bits, as
    packet_soa_normals)."""
    ...


@wp.func
def packet_normals(tri_soa: wp.array(dtype=wp.vec4), hits: wp.mat44, m: wp.mat44) -> wp.mat44:
    """Rows r = 0..3: normal_to_world(m, soa_normal(j_r)) of the packet's hits (j_r = hits[r, 3]; rows of misses
    are not meaningful): packet_soa_normals then packet_normals_to_world, bit for bit the one-at-a-time Warp
    functions (tests/stability/test_wide_bvh.py compares the packets' normals with cast_one's).  The ray-cast API's
    packets (accel.device.cast) use it."""
    return packet_normals_to_world(packet_soa_normals(tri_soa, hits), m)


@wp.kernel(enable_backward=False)
def packet_camera_kernel(m: WideMesh, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t: wp.array(dtype=float),
                         f: wp.array(dtype=int), width: int):
    """One 2x2 block of row-major camera rays per thread (``width`` rays per row, even sides)."""
    p = wp.tid()
    half = width // 2
    i0 = (p // half) * 2 * width + (p % half) * 2
    i1 = i0 + 1
    i2 = i0 + width
    i3 = i2 + 1
    r = packet_traverse(m.boxes, m.children, m.tri_face, m.tri_soa, o[i0], d[i0], o[i1], d[i1], o[i2], d[i2],
                        o[i3], d[i3], wp.vec4(1.0e30))
    for k in range(4):
        i = wp.where(k == 0, i0, wp.where(k == 1, i1, wp.where(k == 2, i2, i3)))
        j = int(r[k, 3])
        t[i] = wp.where(j >= 0, r[k, 0], -1.0)
        f[i] = wp.where(j >= 0, m.tri_face[wp.max(j, 0)], -1)


def make_packet_rays_kernel(traverse) -> wp.Kernel:
    """A kernel tracing rays 4p .. 4p + 3 (consecutive rays: a row of four camera pixels) as one packet per thread
    through ``traverse`` (packet_traverse or packet_traverse16); the last packet repeats the last ray to fill up."""

    @wp.kernel(enable_backward=False, module="unique")
    def packet_rays(m: WideMesh, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t: wp.array(dtype=float),
                    f: wp.array(dtype=int)):
        p = wp.tid()
        n = o.shape[0]
        i0 = wp.min(4 * p, n - 1)
        i1 = wp.min(4 * p + 1, n - 1)
        i2 = wp.min(4 * p + 2, n - 1)
        i3 = wp.min(4 * p + 3, n - 1)
        r = traverse(m.boxes, m.children, m.tri_face, m.tri_soa, o[i0], d[i0], o[i1], d[i1], o[i2], d[i2],
                     o[i3], d[i3], wp.vec4(1.0e30))
        for k in range(4):
            if 4 * p + k < n:
                j = int(r[k, 3])
                t[4 * p + k] = wp.where(j >= 0, r[k, 0], -1.0)
                f[4 * p + k] = wp.where(j >= 0, m.tri_face[wp.max(j, 0)], -1)

    return packet_rays


#: Four consecutive rays per thread through the 4-lane and the 16-lane packets (tools/bench_wide_traversal.py).
packet_rays_kernel = make_packet_rays_kernel(packet_traverse)
packet16_rays_kernel = make_packet_rays_kernel(packet_traverse16)


#: Objects one packet's top-level walk lists (``packet_objects``); a packet that enters more goes ray by ray.
PACKET_OBJECTS = 16
PacketObjects = wp.types.vector(length=2 * PACKET_OBJECTS + 1, dtype=wp.int32)

_OBJECTS_NATIVE = r"""
{
    // the top-level wp.Bvh walked once for four rays: Warp's own node and item tests (bvh_query_ray /
    // bvh_query_next: wp::intersect_ray_aabb with 1 / dir, kept when t < t_max), per ray, so each ray's list holds
    // every object bvh_query_next would give it with max_dist t_max (a superset of those the per-ray loop tests)
    wp::vec_t<WRT_LEN, int> out;
    const wp::BVH bvh = wp::bvh_get(bvh_id);
    const wp::vec3 O[4] = {o0, o1, o2, o3};
    const wp::vec3 R[4] = {1.0f / d0, 1.0f / d1, 1.0f / d2, 1.0f / d3};
    int stack[64];
    stack[0] = *bvh.root;
    int sp = 1, n = 0;
    while (sp > 0) {
        const int node = stack[--sp];
        const wp::BVHPackedNodeHalf lo = bvh.node_lowers[node], hi = bvh.node_uppers[node];
        int mask = 0;
        for (int r = 0; r < 4; ++r) {
            float t = FLT_MAX;
            if (wp::intersect_ray_aabb(O[r], R[r], reinterpret_cast<const wp::vec3&>(lo),
                                       reinterpret_cast<const wp::vec3&>(hi), t) && !(t >= t_max[r]))
                mask |= 1 << r;
        }
        if (!mask) continue;
        if (!lo.b) {
            if (sp + 2 > 64) { out[0] = -1; return out; }
            stack[sp++] = lo.i;
            stack[sp++] = hi.i;
            continue;
        }
        const int start = lo.i, end = hi.i;
        for (int p = start; p < end; ++p) {
            const int prim = bvh.primitive_indices[p];
            int m = mask;
            if (end - start > 1) {  // a packed leaf: each item's own box (a one-item leaf's box is the item's)
                m = 0;
                for (int r = 0; r < 4; ++r) {
                    float t = FLT_MAX;
                    if (((mask >> r) & 1) && wp::intersect_ray_aabb(O[r], R[r], bvh.item_lowers[prim],
                                                                    bvh.item_uppers[prim], t) && !(t >= t_max[r]))
                        m |= 1 << r;
                }
                if (!m) continue;
            }
            if (n == WRT_MAX) { out[0] = -1; return out; }
            out[1 + 2 * n] = prim;
            out[2 + 2 * n] = m;
            ++n;
        }
    }
    out[0] = n;
    return out;
}
""".replace("WRT_LEN", str(2 * PACKET_OBJECTS + 1)).replace("WRT_MAX", str(PACKET_OBJECTS))


@wp.func_native(_OBJECTS_NATIVE)
def packet_objects(bvh_id: wp.uint64, o0: wp.vec3, d0: wp.vec3, o1: wp.vec3, d1: wp.vec3, o2: wp.vec3, d2: wp.vec3,
                   o3: wp.vec3, d3: wp.vec3, t_max: wp.vec4) -> PacketObjects:
    """The objects (item rows) of the top-level BVH ``bvh_id`` that four rays enter (ray r within t_max[r]), walked
    once for the four: [0] the count n (-1: more than PACKET_OBJECTS, or a tree deeper than the walk's stack), then
    n pairs (object row, lane mask: bit r for ray r)."""
    ...
