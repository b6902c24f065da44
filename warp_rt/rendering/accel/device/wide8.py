"""8-wide BVH traversal (accel.wide_bvh.collapse with width 8), CPU only: one ray, and packets of four rays.

A node holds 8 children: 48 floats (lo_x[0..7], lo_y[0..7], ..., hi_z[0..7]: 12 vec4) and 8 child references
(the 4-wide tree's encoding).  One ray tests the eight boxes in one 8-lane block (AVX2 / AVX-512 registers), the
hit children are found from the lane mask and pushed farthest first (insertion by entry distance), so the
nearest is popped next; a packet of four rays tests them in one 32-lane block (lane 8 r + c: ray r, child c),
each child keyed by the packet's nearest entry.  Leaves are the 4-wide tree's (blocks of four triangles in
tri_soa, device.wide_bvh), tested with the same operations, so t, u, v are the 4-wide traversal's bit for bit
and the triangle the same but in ties at shared edges and vertices (the visiting order differs).
"""

from __future__ import annotations

import warp as wp

from ..wide_bvh import STACK_SIZE8
from .wide_bvh import _TRI16_NATIVE, _TRI4_NATIVE, _TRI_WOOP_NATIVE


def _shuffle(name: str, lanes: list[int]) -> str:
    return f"#define {name}(v) __builtin_shufflevector(v, v, {', '.join(map(str, lanes))})"


#: One ray through the 8-wide tree (closest hit, or with ``any_hit`` the first hit found).
_WIDE8_NATIVE = r"""
{
#if defined(__CUDA_ARCH__)
#error "warp_rt wide8_traverse is CPU-only (clang vector types)"
#endif
#pragma clang fp contract(off)
#define WRT_FMIN(a, b) ((a) <= (b) ? (a) : ((b) == (b) ? (b) : (a)))
#define WRT_FMAX(a, b) ((a) >= (b) ? (a) : ((b) == (b) ? (b) : (a)))
    typedef float wrt_f8 __attribute__((ext_vector_type(8)));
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
WRT_TRI4
    float best = t_max, bu = 0.0f, bv = 0.0f;
    int bj = -1;
    int refs[WRT_STACK];
    float dist[WRT_STACK];
    refs[0] = 0;
    dist[0] = -1.0f;
    int sp = 1;
    const wrt_f8 zero = 0.0f, inf = INFINITY;
    while (sp > 0) {
        --sp;
        const int ref = refs[sp];
        if (dist[sp] > best) continue;
        if (ref >= 0) {
            const float* p = reinterpret_cast<const float*>(wp::address(boxes, ref * 12));
            wrt_f8 lx, ly, lz, hx, hy, hz;
            __builtin_memcpy(&lx, p, 32);
            __builtin_memcpy(&ly, p + 8, 32);
            __builtin_memcpy(&lz, p + 16, 32);
            __builtin_memcpy(&hx, p + 24, 32);
            __builtin_memcpy(&hy, p + 32, 32);
            __builtin_memcpy(&hz, p + 40, 32);
            const wrt_f8 x1 = (lx - ox) * ix, y1 = (ly - oy) * iy, z1 = (lz - oz) * iz;
            const wrt_f8 x2 = (hx - ox) * ix, y2 = (hy - oy) * iy, z2 = (hz - oz) * iz;
            const wrt_f8 a0 = WRT_FMIN(x1, x2), a1 = WRT_FMIN(y1, y2), a2 = WRT_FMIN(z1, z2);
            const wrt_f8 b0 = WRT_FMAX(x1, x2), b1 = WRT_FMAX(y1, y2), b2 = WRT_FMAX(z1, z2);
            const wrt_f8 m01 = WRT_FMAX(a0, a1), m012 = WRT_FMAX(m01, a2), tn = WRT_FMAX(m012, zero);
            const wrt_f8 n01 = WRT_FMIN(b0, b1), tf = WRT_FMIN(n01, b2);
            const auto hit = (tf >= tn) & (tn <= best) & (tn < inf);
            unsigned mask = 0;
            for (int c = 0; c < 8; ++c) mask |= (hit[c] ? 1u : 0u) << c;
            const int* cp = wp::address(children, ref * 8);
            if (any_hit) {
                for (int c = 7; c >= 0; --c) {
                    if (mask & (1u << c)) { refs[sp] = cp[c]; dist[sp] = tn[c]; ++sp; }
                }
                continue;
            }
            // the hit children onto the stack, farthest lowest: insertion by entry distance
            const int base = sp;
            while (mask) {
                const int c = __builtin_ctz(mask);
                mask &= mask - 1;
                const float t = tn[c];
                int pos = sp++;
                while (pos > base && dist[pos - 1] < t) { dist[pos] = dist[pos - 1]; refs[pos] = refs[pos - 1]; --pos; }
                dist[pos] = t;
                refs[pos] = cp[c];
            }
        } else if (ref < -1) {
            const int code = -2 - ref;
            const int start = code >> 3, end = start + (code & 7);
            const wrt_v4 SX = shx, SY = shy, SZ = shz;
            for (int j0 = start; j0 < end; j0 += 4) {
                const int cnt = end - j0 < 4 ? end - j0 : 4;
                wrt_v4 aa[3], bb[3], cc[3];
                const float* q = reinterpret_cast<const float*>(wp::address(tri_soa, (j0 >> 2) * 9));
                __builtin_memcpy(&aa[0], q, 16); __builtin_memcpy(&aa[1], q + 4, 16); __builtin_memcpy(&aa[2], q + 8, 16);
                __builtin_memcpy(&bb[0], q + 12, 16); __builtin_memcpy(&bb[1], q + 16, 16);
                __builtin_memcpy(&bb[2], q + 20, 16); __builtin_memcpy(&cc[0], q + 24, 16);
                __builtin_memcpy(&cc[1], q + 28, 16); __builtin_memcpy(&cc[2], q + 32, 16);
                aa[0] -= ox; aa[1] -= oy; aa[2] -= oz; bb[0] -= ox; bb[1] -= oy; bb[2] -= oz;
                cc[0] -= ox; cc[1] -= oy; cc[2] -= oz;
                wrt_v4 tv, uu, vv;
                const wrt_m4 miss = wrt_tri4(aa, bb, cc, kx, ky, kz, SX, SY, SZ, tv, uu, vv);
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
        }
    }
#undef WRT_FMIN
#undef WRT_FMAX
    return wp::vec4(best, bu, bv, (float)bj);
}
""".replace("WRT_STACK", str(STACK_SIZE8)).replace("WRT_TRI4", _TRI4_NATIVE)


@wp.func_native(_WIDE8_NATIVE)
def wide8_traverse(boxes: wp.array(dtype=wp.vec4), children: wp.array(dtype=int), tri_face: wp.array(dtype=int),
                   tri_soa: wp.array(dtype=wp.vec4), o: wp.vec3, d: wp.vec3, t_max: float, any_hit: int) -> wp.vec4:
    """(t, u, v, j) of the closest hit (``any_hit`` 0) or the first hit found in an 8-wide tree."""
    ...


#: Four rays through the 8-wide tree together (device.wide_packet.packet_traverse16's scheme on 32 lanes).
_PACKET_WIDE8_NATIVE = r"""
{
#if defined(__CUDA_ARCH__)
#error "warp_rt packet_wide8 is CPU-only (clang vector types)"
#endif
#pragma clang fp contract(off)
#define WRT_FMIN(a, b) ((a) <= (b) ? (a) : ((b) == (b) ? (b) : (a)))
#define WRT_FMAX(a, b) ((a) >= (b) ? (a) : ((b) == (b) ? (b) : (a)))
    typedef float wrt_f4 __attribute__((ext_vector_type(4)));
    typedef float wrt_f8 __attribute__((ext_vector_type(8)));
    typedef float wrt_f16 __attribute__((ext_vector_type(16)));
    typedef float wrt_f32 __attribute__((ext_vector_type(32)));
WRT_DEFINES
WRT_TRI_WOOP
WRT_TRI16
    const wp::vec3 O[4] = {o0, o1, o2, o3};
    const wp::vec3 D[4] = {d0, d1, d2, d3};
    float ox[4], oy[4], oz[4], shx[4], shy[4], shz[4], bu[4], bv[4];
    int kx[4], ky[4], kz[4], bj[4];
    wrt_f4 OX, OY, OZ, IX, IY, IZ, SX, SY, SZ, B;
    for (int r = 0; r < 4; ++r) {
        const wp::vec3 d = D[r];
        const float sdx = d[0] == 0.0f ? 1.0e-20f : d[0];
        const float sdy = d[1] == 0.0f ? 1.0e-20f : d[1];
        const float sdz = d[2] == 0.0f ? 1.0e-20f : d[2];
        IX[r] = 1.0f / sdx; IY[r] = 1.0f / sdy; IZ[r] = 1.0f / sdz;
        ox[r] = O[r][0]; oy[r] = O[r][1]; oz[r] = O[r][2];
        OX[r] = ox[r]; OY[r] = oy[r]; OZ[r] = oz[r];
        int z = 0;
        if (fabsf(d[1]) > fabsf(d[0])) z = 1;
        if (fabsf(d[2]) > fabsf(d[z])) z = 2;
        int x = (z + 1) % 3;
        int y = (x + 1) % 3;
        if (d[z] < 0.0f) { const int tmp = x; x = y; y = tmp; }
        kx[r] = x; ky[r] = y; kz[r] = z;
        shx[r] = d[x] / d[z]; shy[r] = d[y] / d[z]; shz[r] = 1.0f / d[z];
        SX[r] = shx[r]; SY[r] = shy[r]; SZ[r] = shz[r];
        B[r] = t_max[r]; bu[r] = 0.0f; bv[r] = 0.0f; bj[r] = -1;
    }
    const bool same_axes = kx[1] == kx[0] && kx[2] == kx[0] && kx[3] == kx[0] && kz[1] == kz[0] && kz[2] == kz[0]
                           && kz[3] == kz[0];
    const wrt_f32 OX32 = WRT_RAYS32(OX), OY32 = WRT_RAYS32(OY), OZ32 = WRT_RAYS32(OZ);
    const wrt_f32 IX32 = WRT_RAYS32(IX), IY32 = WRT_RAYS32(IY), IZ32 = WRT_RAYS32(IZ);
    const wrt_f16 OX16 = WRT_RAYS16(OX), OY16 = WRT_RAYS16(OY), OZ16 = WRT_RAYS16(OZ);
    const wrt_f16 SX16 = WRT_RAYS16(SX), SY16 = WRT_RAYS16(SY), SZ16 = WRT_RAYS16(SZ);
    const wrt_f32 zero32 = 0.0f, inf32 = INFINITY;
    int refs[WRT_STACK];
    wrt_f4 dist[WRT_STACK];
    float keys[WRT_STACK];
    refs[0] = 0;
    dist[0] = -1.0f;
    keys[0] = -1.0f;
    int sp = 1;
    while (sp > 0) {
        --sp;
        const int ref = refs[sp];
        const auto in = dist[sp] <= B;  // the rays still in this entry
        if (!(in[0] | in[1] | in[2] | in[3])) continue;
        if (ref >= 0) {
            const float* p = reinterpret_cast<const float*>(wp::address(boxes, ref * 12));
            wrt_f8 lx, ly, lz, hx, hy, hz;
            __builtin_memcpy(&lx, p, 32);
            __builtin_memcpy(&ly, p + 8, 32);
            __builtin_memcpy(&lz, p + 16, 32);
            __builtin_memcpy(&hx, p + 24, 32);
            __builtin_memcpy(&hy, p + 32, 32);
            __builtin_memcpy(&hz, p + 40, 32);
            const wrt_f32 LX = WRT_KIDS32(lx), LY = WRT_KIDS32(ly), LZ = WRT_KIDS32(lz);
            const wrt_f32 HX = WRT_KIDS32(hx), HY = WRT_KIDS32(hy), HZ = WRT_KIDS32(hz);
            const wrt_f32 x1 = (LX - OX32) * IX32, y1 = (LY - OY32) * IY32, z1 = (LZ - OZ32) * IZ32;
            const wrt_f32 x2 = (HX - OX32) * IX32, y2 = (HY - OY32) * IY32, z2 = (HZ - OZ32) * IZ32;
            const wrt_f32 a0 = WRT_FMIN(x1, x2), a1 = WRT_FMIN(y1, y2), a2 = WRT_FMIN(z1, z2);
            const wrt_f32 b0 = WRT_FMAX(x1, x2), b1 = WRT_FMAX(y1, y2), b2 = WRT_FMAX(z1, z2);
            const wrt_f32 m01 = WRT_FMAX(a0, a1), m012 = WRT_FMAX(m01, a2), tn = WRT_FMAX(m012, zero32);
            const wrt_f32 n01 = WRT_FMIN(b0, b1), tf = WRT_FMIN(n01, b2);
            const wrt_f32 B32 = WRT_RAYS32(B);
            const auto in32 = WRT_RAYS32(in);
            const wrt_f32 tr = ((in32 != 0) & (tf >= tn) & (tn <= B32)) ? tn : inf32;
            // the packet's nearest entry per child: the minimum over the four rays' lanes 8 r + c
            const wrt_f8 k01 = WRT_FMIN(WRT_RAY8(tr, 0), WRT_RAY8(tr, 1)), k23 = WRT_FMIN(WRT_RAY8(tr, 2), WRT_RAY8(tr, 3));
            const wrt_f8 key = WRT_FMIN(k01, k23);
            unsigned mask = 0;
            for (int c = 0; c < 8; ++c) mask |= (key[c] < INFINITY ? 1u : 0u) << c;
            const int* cp = wp::address(children, ref * 8);
            const int base = sp;
            while (mask) {
                const int c = __builtin_ctz(mask);
                mask &= mask - 1;
                const float t = key[c];
                const wrt_f4 tc = {tr[c], tr[8 + c], tr[16 + c], tr[24 + c]};
                int pos = sp++;
                while (pos > base && keys[pos - 1] < t) {
                    keys[pos] = keys[pos - 1]; dist[pos] = dist[pos - 1]; refs[pos] = refs[pos - 1]; --pos;
                }
                keys[pos] = t;
                dist[pos] = tc;
                refs[pos] = cp[c];
            }
        } else if (ref < -1) {
            const int code = -2 - ref;
            const int start = code >> 3, end = start + (code & 7);
            if (same_axes) {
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
                    for (int r = 0; r < 4; ++r) {
                        if (!in[r]) continue;
                        for (int l = 0; l < cnt; ++l) {
                            if (miss[4 * r + l]) continue;
                            const int j = j0 + l;
                            const float t = tv[4 * r + l];
                            if (t >= 0.0f && (t < B[r] || (t == B[r] && bj[r] >= 0
                                                           && wp::index(tri_face, j) < wp::index(tri_face, bj[r])))) {
                                B[r] = t; bu[r] = uu[4 * r + l]; bv[r] = vv[4 * r + l]; bj[r] = j;
                            }
                        }
                    }
                }
                continue;
            }
            for (int j = start; j < end; ++j) {
                const wp::vec3* tp = wp::address(tri_points, 3 * j);
                for (int r = 0; r < 4; ++r) {
                    if (!in[r]) continue;
                    float t, u, v;
                    if (!wrt_tri(tp, ox[r], oy[r], oz[r], kx[r], ky[r], kz[r], shx[r], shy[r], shz[r], t, u, v)) continue;
                    if (t >= 0.0f && (t < B[r] || (t == B[r] && bj[r] >= 0
                                                   && wp::index(tri_face, j) < wp::index(tri_face, bj[r])))) {
                        B[r] = t; bu[r] = u; bv[r] = v; bj[r] = j;
                    }
                }
            }
        }
    }
#undef WRT_FMIN
#undef WRT_FMAX
#undef WRT_RAYS32
#undef WRT_KIDS32
#undef WRT_RAYS16
#undef WRT_KIDS16
#undef WRT_RAY8
    return wp::mat44(B[0], bu[0], bv[0], (float)bj[0], B[1], bu[1], bv[1], (float)bj[1],
                     B[2], bu[2], bv[2], (float)bj[2], B[3], bu[3], bv[3], (float)bj[3]);
}
""".replace("WRT_STACK", str(STACK_SIZE8)).replace("WRT_TRI_WOOP", _TRI_WOOP_NATIVE).replace("WRT_TRI16", _TRI16_NATIVE)
_PACKET_WIDE8_NATIVE = _PACKET_WIDE8_NATIVE.replace("WRT_DEFINES\n", "\n".join([
    _shuffle("WRT_RAYS32", [r for r in range(4) for _ in range(8)]),
    _shuffle("WRT_KIDS32", [c for _ in range(4) for c in range(8)]),
    _shuffle("WRT_RAYS16", [r for r in range(4) for _ in range(4)]),
    _shuffle("WRT_KIDS16", [c for _ in range(4) for c in range(4)]),
    "#define WRT_RAY8(v, r) __builtin_shufflevector(v, v, 8 * r, 8 * r + 1, 8 * r + 2, 8 * r + 3, 8 * r + 4, "
    "8 * r + 5, 8 * r + 6, 8 * r + 7)",
]) + "\n")


@wp.func_native(_PACKET_WIDE8_NATIVE)
def packet_wide8(boxes: wp.array(dtype=wp.vec4), children: wp.array(dtype=int), tri_points: wp.array(dtype=wp.vec3),
                 tri_face: wp.array(dtype=int), tri_soa: wp.array(dtype=wp.vec4), o0: wp.vec3, d0: wp.vec3,
                 o1: wp.vec3, d1: wp.vec3, o2: wp.vec3, d2: wp.vec3, o3: wp.vec3, d3: wp.vec3,
                 t_max: wp.vec4) -> wp.mat44:
    """Rows r = 0..3: (t, u, v, j) of ray r's closest hit in an 8-wide tree (packet_traverse16's answer)."""
    ...
