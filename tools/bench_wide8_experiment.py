import sys, time
sys.path.insert(0, "/work/wt/wide8/tools")
import numpy as np, warp as wp
import harness
from harness import bumpy_sphere
wp.config.quiet = True
wp.init()
from warp_rt.rendering.accel.padded_mesh import make_padded_mesh
from warp_rt.rendering.accel.wide_bvh import build_wide_bvh, wide_struct
from warp_rt.rendering.accel.device.wide_bvh import make_native_query
from warp_rt.rendering.accel.device.wide_packet import packet16_rays_kernel
from warp_rt.rendering.accel.device.wide8 import wide8_traverse, packet_wide8
from warp_rt.rendering.device.types import WideMesh
tri = int(sys.argv[1]); side = int(sys.argv[2]); reps = int(sys.argv[3]); inside = len(sys.argv) > 4
points, tris = bumpy_sphere(tri)
if inside:
    sys.path.insert(0, "/work/wt/wide8/tools")
    from bench_wide_traversal import inside_rays
    o, d = inside_rays(points, side * side)
else:
    o, d = harness.pinhole_rays(side, side, 3.0, 30.0)
pm = make_padded_mesh(points, tris, "cpu")
t0 = time.perf_counter(); w4 = build_wide_bvh(points, tris, padded=pm, width=4); b4 = time.perf_counter() - t0
t0 = time.perf_counter(); w8 = build_wide_bvh(points, tris, padded=pm, width=8); b8 = time.perf_counter() - t0
def nbytes(w): return sum(a.capacity for a in (w.boxes, w.children, w.tri_points, w.tri_face, w.tri_soa))
print(f"build 4-wide {b4:.3f} s, {w4.nodes} nodes, depth {w4.depth}, {nbytes(w4)/1e6:.1f} MB; 8-wide {b8:.3f} s, {w8.nodes} nodes, depth {w8.depth}, {nbytes(w8)/1e6:.1f} MB")
ch4 = w4.children.numpy().reshape(-1, 4); ch8 = w8.children.numpy().reshape(-1, 8)
print(f"slots used: 4-wide {(ch4 != -1).sum(1).mean():.2f}/4, 8-wide {(ch8 != -1).sum(1).mean():.2f}/8")
m4, m8 = wide_struct(w4), wide_struct(w8)
n = len(o)
oa, da = wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3)
q4 = make_native_query(False, True)

@wp.kernel(enable_backward=False, module="unique")
def k4(m: WideMesh, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t: wp.array(dtype=float), f: wp.array(dtype=int)):
    i = wp.tid()
    h = q4(m, o[i], d[i], 1.0e30)
    t[i] = wp.where(h.result, h.t, -1.0)
    f[i] = h.face

@wp.kernel(enable_backward=False, module="unique")
def k8(m: WideMesh, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t: wp.array(dtype=float), f: wp.array(dtype=int)):
    i = wp.tid()
    r = wide8_traverse(m.boxes, m.children, m.tri_face, m.tri_soa, o[i], d[i], 1.0e30, 0)
    j = int(r[3])
    t[i] = wp.where(j >= 0, r[0], -1.0)
    f[i] = wp.where(j >= 0, m.tri_face[wp.max(j, 0)], -1)

@wp.kernel(enable_backward=False, module="unique")
def kp8(m: WideMesh, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t: wp.array(dtype=float), f: wp.array(dtype=int)):
    p = wp.tid()
    n = o.shape[0]
    i0 = wp.min(4 * p, n - 1)
    i1 = wp.min(4 * p + 1, n - 1)
    i2 = wp.min(4 * p + 2, n - 1)
    i3 = wp.min(4 * p + 3, n - 1)
    r = packet_wide8(m.boxes, m.children, m.tri_points, m.tri_face, m.tri_soa, o[i0], d[i0], o[i1], d[i1], o[i2], d[i2], o[i3], d[i3], wp.vec4(1.0e30))
    for k in range(4):
        if 4 * p + k < n:
            j = int(r[k, 3])
            t[4 * p + k] = wp.where(j >= 0, r[k, 0], -1.0)
            f[4 * p + k] = wp.where(j >= 0, m.tri_face[wp.max(j, 0)], -1)

outs = {k: (wp.zeros(n, dtype=float), wp.zeros(n, dtype=int)) for k in ["4-wide single", "8-wide single", "4-wide packet16", "8-wide packet32"]}
v = {"4-wide single": lambda: wp.launch(k4, dim=n, inputs=[m4, oa, da, *outs["4-wide single"]]),
     "8-wide single": lambda: wp.launch(k8, dim=n, inputs=[m8, oa, da, *outs["8-wide single"]]),
     "4-wide packet16": lambda: wp.launch(packet16_rays_kernel, dim=(n + 3) // 4, inputs=[m4, oa, da, *outs["4-wide packet16"]]),
     "8-wide packet32": lambda: wp.launch(kp8, dim=(n + 3) // 4, inputs=[m8, oa, da, *outs["8-wide packet32"]])}
try:
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, points, tris)
    scene.run(o[:1], d[:1])
    v["embree"] = lambda: scene.run(o, d, output=1)
except ImportError:
    pass
r = harness.interleaved(v, reps, warmup=1, clock=time.process_time, sync=wp.synchronize)
for name, x in r.items():
    print(f"{name:24s} {x.median / n * 1e9:7.1f} ns/ray (min {x.min / n * 1e9:7.1f})")
tr, fr = (a.numpy() for a in outs["4-wide single"])
for k, (t, f) in outs.items():
    t, f = t.numpy(), f.numpy()
    print(f"  {k}: t same bits {(t.view(np.uint32) == tr.view(np.uint32)).mean():.6f}, face same {(f == fr).mean():.6f}")
