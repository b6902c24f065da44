import sys, time
sys.path.insert(0, "/work/wt/wide8/tools")
import numpy as np, warp as wp
import harness
from harness import bumpy_sphere
wp.config.quiet = True
wp.init()
from warp_rt.rendering.raycast_api import build_mesh
from warp_rt.rendering.accel.device.wide_packet import packet16_rays_kernel
from warp_rt.rendering.accel.device.wide_packet8 import packet8_rays_kernel
tri = int(sys.argv[1]); side = int(sys.argv[2]); reps = int(sys.argv[3])
points, tris = bumpy_sphere(tri)
o, d = harness.pinhole_rays(side, side, 3.0, 30.0)
h = build_mesh(points, tris, "cpu")
n = len(o)
m = h.data.geom.wide
oa, da = wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3)
tmax = wp.array(np.full(n, 1e30, np.float32), dtype=float)
t2, f2 = wp.zeros(n, dtype=float), wp.zeros(n, dtype=int)
out8 = wp.zeros(n, dtype=wp.vec4)
v = {"p16 4 rays": lambda: wp.launch(packet16_rays_kernel, dim=n // 4, inputs=[m, oa, da, t2, f2]),
     "p8 8 rays": lambda: wp.launch(packet8_rays_kernel, dim=(n + 7) // 8, inputs=[m, oa, da, tmax, out8])}
r = harness.interleaved(v, reps, warmup=1, clock=time.process_time, sync=wp.synchronize)
for name, x in r.items():
    print(f"{name:24s} {x.median / n * 1e9:7.1f} ns/ray (min {x.min / n * 1e9:7.1f})")
o8 = out8.numpy()
face = m.tri_face.numpy()
f8 = np.where(o8[:, 3] >= 0, face[np.maximum(o8[:, 3].astype(int), 0)], -1)
print("t same bits", (o8[:, 0].view(np.uint32) == t2.numpy().view(np.uint32)).mean(), "face same", (f8 == f2.numpy()).mean())
