"""Packets of eight rays through the 4-wide BVH (accel.wide_bvh), CPU only: device.wide_packet on 32 lanes.

``packet8_traverse`` is device.wide_packet.packet_traverse16 for eight rays (eight consecutive camera pixels): a
node's four child boxes against the eight rays in one block of 32 lanes (lane 4 r + c: ray r, child c), a leaf's
block of four triangles (tri_soa) against them in another (lane 4 r + l: ray r, triangle l), so the stack's pops,
the children's order and pushes and the memory latency of a node are shared by eight rays rather than four.
The same operations as the single-ray traversal lane by lane, so each ray's t, u, v are the single-ray
traversal's bit for bit and its triangle the same but in ties at shared edges and vertices (the packet visits in
its own order; tests/stability/test_wide_bvh.py).  The ray-cast API uses it for eight coherent rays
(accel.device.cast, accel.wide_bvh.PACKET8).  The snippet uses clang's vector types: compiling it for CUDA stops
with an #error.
"""

from __future__ import annotations

import warp as wp

from ..wide_bvh import STACK_SIZE
from ...device.types import WideMesh
from .wide_bvh import _TRI4_NATIVE, _TRI_WOOP_NATIVE

#: Eight rays' origins or directions (rows) and their closest hits (rows of t, u, v, j).
Mat83 = wp.types.matrix(shape=(8, 3), dtype=wp.float32)
Mat84 = wp.types.matrix(shape=(8, 4), dtype=wp.float32)
Vec8 = wp.types.vector(length=8, dtype=wp.float32)

#: _TRI4_NATIVE on 32 lanes (``wrt_tri32``).
_TRI32_NATIVE = (_TRI4_NATIVE.replace("wrt_v4", "wrt_v32").replace("wrt_d4", "wrt_d32").replace("wrt_m4", "wrt_m32")
                 .replace("ext_vector_type(4)", "ext_vector_type(32)").replace("wrt_tri4", "wrt_tri32")
                 .replace("(m[0] | m[1] | m[2] | m[3])", "(__builtin_reduce_or(m) != 0)"))


def _shuffle(name: str, lanes: list[int]) -> str:
    return f"#define {name}(v) __builtin_shufflevector(v, v, {', '.join(map(str, lanes))})"


_PACKET8_NATIVE = r"""
{
#if defined(__CUDA_ARCH__)
#error "warp_rt packet8_traverse is CPU-only (clang vector types)"
#endif
#pragma clang fp contract(off)
#define WRT_FMIN(a, b) ((a) <= (b) ? (a) : ((b) == (b) ? (b) : (a)))
#define WRT_FMAX(a, b) ((a) >= (b) ? (a) : ((b) == (b) ? (b) : (a)))
    typedef float wrt_f4 __attribute__((ext_vector_type(4)));
    typedef float wrt_f8 __attribute__((ext_vector_type(8)));
    typedef float wrt_f32 __attribute__((ext_vector_type(32)));
WRT_DEFINE_RAYS32
WRT_DEFINE_KIDS32
WRT_TRI_WOOP
WRT_TRI32
    float ox[8], oy[8], oz[8], shx[8], shy[8], shz[8], bu[8], bv[8];
    int kx[8], ky[8], kz[8], bj[8];
    wrt_f8 OX, OY, OZ, IX, IY, IZ, SX, SY, SZ, B;
    for (int r = 0; r < 8; ++r) {
        const float dx = D.data[r][0], dy = D.data[r][1], dz = D.data[r][2];
        const float d[3] = {dx, dy, dz};
        const float sdx = dx == 0.0f ? 1.0e-20f : dx;
        const float sdy = dy == 0.0f ? 1.0e-20f : dy;
        const float sdz = dz == 0.0f ? 1.0e-20f : dz;
        IX[r] = 1.0f / sdx; IY[r] = 1.0f / sdy; IZ[r] = 1.0f / sdz;
        ox[r] = O.data[r][0]; oy[r] = O.data[r][1]; oz[r] = O.data[r][2];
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
    bool same_axes = true;  // the eight rays share their axes (as neighbouring pixels do): one 32-lane test
    for (int r = 1; r < 8; ++r) same_axes = same_axes && kx[r] == kx[0] && kz[r] == kz[0];
    const wrt_f32 OX32 = WRT_RAYS32(OX), OY32 = WRT_RAYS32(OY), OZ32 = WRT_RAYS32(OZ);
    const wrt_f32 IX32 = WRT_RAYS32(IX), IY32 = WRT_RAYS32(IY), IZ32 = WRT_RAYS32(IZ);
    const wrt_f32 SX32 = WRT_RAYS32(SX), SY32 = WRT_RAYS32(SY), SZ32 = WRT_RAYS32(SZ);
    const wrt_f32 zero32 = 0.0f, inf32 = INFINITY;
    int refs[WRT_STACK];
    wrt_f8 dist[WRT_STACK];
    refs[0] = 0;
    dist[0] = -1.0f;
    int sp = 1;
    while (sp > 0) {
        --sp;
        const int ref = refs[sp];
        const auto in = dist[sp] <= B;  // the rays still in this entry (dist > best: entered beyond their hit)
        if (__builtin_reduce_or(in) == 0) continue;
        if (ref >= 0) {
            const float* p = reinterpret_cast<const float*>(wp::address(boxes, ref * 6));
            wrt_f4 lx, ly, lz, hx, hy, hz;
            __builtin_memcpy(&lx, p, 16);
            __builtin_memcpy(&ly, p + 4, 16);
            __builtin_memcpy(&lz, p + 8, 16);
            __builtin_memcpy(&hx, p + 12, 16);
            __builtin_memcpy(&hy, p + 16, 16);
            __builtin_memcpy(&hz, p + 20, 16);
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
            // per child c: the eight rays' entry distances, the packet's nearest entry as the key
            wrt_f8 tc[4];
            tc[0] = WRT_KID0(tr); tc[1] = WRT_KID1(tr); tc[2] = WRT_KID2(tr); tc[3] = WRT_KID3(tr);
            float key[4];
            int rc[4];
            const int* cp = wp::address(children, ref * 4);
            for (int c = 0; c < 4; ++c) {
                const wrt_f8 v = tc[c];
                key[c] = WRT_FMIN(WRT_FMIN(WRT_FMIN(v[0], v[1]), WRT_FMIN(v[2], v[3])),
                                  WRT_FMIN(WRT_FMIN(v[4], v[5]), WRT_FMIN(v[6], v[7])));
                rc[c] = cp[c];
            }
#define WRT_PSWAP(i, k) if (key[k] < key[i]) { const float kk = key[i]; key[i] = key[k]; key[k] = kk; \
    const int rr = rc[i]; rc[i] = rc[k]; rc[k] = rr; const wrt_f8 vv = tc[i]; tc[i] = tc[k]; tc[k] = vv; }
            WRT_PSWAP(0, 1) WRT_PSWAP(2, 3) WRT_PSWAP(0, 2) WRT_PSWAP(1, 3) WRT_PSWAP(1, 2)
#undef WRT_PSWAP
            for (int c = 3; c >= 0; --c) {
                if (key[c] < INFINITY) { refs[sp] = rc[c]; dist[sp] = tc[c]; ++sp; }
            }
        } else if (ref < -1) {
            const int code = -2 - ref;
            const int start = code >> 3, end = start + (code & 7);
            if (same_axes) {  // a block of four triangles (tri_soa) against the eight rays: wrt_tri32
                for (int j0 = start; j0 < end; j0 += 4) {
                    const int cnt = end - j0 < 4 ? end - j0 : 4;
                    const float* q = reinterpret_cast<const float*>(wp::address(tri_soa, (j0 >> 2) * 9));
                    wrt_f4 v[9];
                    __builtin_memcpy(v, q, 144);
                    const wrt_v32 aa[3] = {WRT_KIDS32(v[0]) - OX32, WRT_KIDS32(v[1]) - OY32, WRT_KIDS32(v[2]) - OZ32};
                    const wrt_v32 bb[3] = {WRT_KIDS32(v[3]) - OX32, WRT_KIDS32(v[4]) - OY32, WRT_KIDS32(v[5]) - OZ32};
                    const wrt_v32 cc[3] = {WRT_KIDS32(v[6]) - OX32, WRT_KIDS32(v[7]) - OY32, WRT_KIDS32(v[8]) - OZ32};
                    wrt_v32 tv, uu, vv;
                    const wrt_m32 miss = wrt_tri32(aa, bb, cc, kx[0], ky[0], kz[0], SX32, SY32, SZ32, tv, uu, vv);
                    for (int r = 0; r < 8; ++r) {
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
                for (int r = 0; r < 8; ++r) {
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
#undef WRT_KID0
#undef WRT_KID1
#undef WRT_KID2
#undef WRT_KID3
    wp::mat_t<8, 4, float> res;
    for (int r = 0; r < 8; ++r) {
        res.data[r][0] = B[r]; res.data[r][1] = bu[r]; res.data[r][2] = bv[r]; res.data[r][3] = (float)bj[r];
    }
    return res;
}
"""
_PACKET8_NATIVE = (
    _PACKET8_NATIVE.replace("WRT_STACK", str(STACK_SIZE)).replace("WRT_TRI_WOOP", _TRI_WOOP_NATIVE)
    .replace("WRT_TRI32", _TRI32_NATIVE)
    .replace("WRT_DEFINE_RAYS32\n", _shuffle("WRT_RAYS32", [r for r in range(8) for _ in range(4)]) + "\n")
    .replace("WRT_DEFINE_KIDS32\n", _shuffle("WRT_KIDS32", [c for _ in range(8) for c in range(4)]) + "\n"
             + "\n".join(_shuffle(f"WRT_KID{c}", [4 * r + c for r in range(8)]) for c in range(4)) + "\n")
)


@wp.func_native(_PACKET8_NATIVE)
def packet8_traverse(boxes: wp.array(dtype=wp.vec4), children: wp.array(dtype=int), tri_points: wp.array(dtype=wp.vec3),
                     tri_face: wp.array(dtype=int), tri_soa: wp.array(dtype=wp.vec4), O: Mat83, D: Mat83,
                     t_max: Vec8) -> Mat84:
    """Rows r = 0..7: (t, u, v, j) of ray (O[r], D[r])'s closest hit with 0 <= t < t_max[r] (j the leaf-ordered
    triangle, -1: none; t is then t_max[r])."""
    ...


@wp.kernel(enable_backward=False)
def packet8_rays_kernel(m: WideMesh, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
                        t_max: wp.array(dtype=float), out: wp.array(dtype=wp.vec4)):
    """Rays 8p .. 8p + 7 as one packet per thread (the last packet repeats the last ray): (t, u, v, j) of each
    (t -1 and j -1 on a miss; j the leaf-ordered triangle)."""
    p = wp.tid()
    n = o.shape[0]
    oo = Mat83()
    dd = Mat83()
    tm = Vec8()
    for k in range(8):
        i = wp.min(8 * p + k, n - 1)
        oo[k] = o[i]
        dd[k] = d[i]
        tm[k] = t_max[i]
    r = packet8_traverse(m.boxes, m.children, m.tri_points, m.tri_face, m.tri_soa, oo, dd, tm)
    for k in range(8):
        if 8 * p + k < n:
            j = int(r[k, 3])
            out[8 * p + k] = wp.vec4(wp.where(j >= 0, r[k, 0], -1.0), r[k, 1], r[k, 2], float(j))
