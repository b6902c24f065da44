"""Numerical constants of the ray tracer, named in one place with the reason for each.

Float32 has a 24-bit mantissa: a coordinate of magnitude M is only known to about
M * 2**-23 ~ M * 1.2e-7.  A secondary ray starting on a surface must be moved off it
by more than that rounding error, or it re-hits the surface it left (shadow acne);
but by no more than needed, or it skips thin features (light leaks).  So the
offset scales with the magnitude of the hit point's coordinates, as in
"A Fast and Robust Method for Avoiding Self-Intersection" (Wächter & Binder,
Ray Tracing Gems, ch. 6).
"""

#: Relative offset of a secondary-ray origin along the geometric normal, times the
#: larger of the hit point's largest coordinate and the extent of the triangle or shape
#: it lies on (``traverse.hit_extent``): 2**-20, i.e. 8 to 16 ulps of that magnitude.
#: The hit point is computed in the object's frame (``traverse.hit_point``), so its error
#: is ~2 ulps of its own coordinates; the next intersection test works with vertices
#: relative to the new origin, so its error is a few ulps of the triangle's extent; 8 ulps
#: clear both with margin.  Larger is not safer: at 1e6 from the origin (ulp 0.0625) the
#: former 2**-13 moved origins by 122 units, through any occluder closer than that (light
#: leaks, tests/stability/test_self_intersection.py).
RAY_OFFSET_RELATIVE = 1.0 / 1048576.0

#: Absolute floor of the offset [scene units] so hits near the origin still move:
#: a little above float32 denormals and far below any feature size in practice.
RAY_OFFSET_ABSOLUTE = 1.0e-7

#: Padding of world-space bounds of the top-level objects relative to their magnitude (8 ulps:
#: a different float32 bound far from the origin) ...
BOUNDS_PAD_RELATIVE = 1.0e-6
#: ... and relative to the scene's diagonal.  Flat objects meeting at a seam (a tiled floor) have
#: flat boxes sharing a rim, and Warp's float32 slab test (no widening) loses rays through it by
#: rounding of ~2 gamma_3 ~ 2**-21.4 per distance of the origin; camera rays from afar start near
#: the scene's box (traverse.enter_scene), secondary rays inside it, so origins are within ~8
#: diagonals: 2**-17 leaves a factor 2 (a 10 km city pads its objects by 8 cm).
TOP_BVH_PAD_RELATIVE = 1.0 / 131072.0
#: ... with the scene's diagonal counted for at most this many of the object's own diagonals
#: (as MESH_BVH_REACH_CAP): conservative for origins within ~20 x 8 object diagonals.
TOP_BVH_REACH_CAP = 8.0

#: Padding of the triangle boxes a prototype's mesh BVH is built from (warp_rt.rendering.accel.padded_mesh),
#: relative to the larger of the prototype's diagonal and the scene's diagonal in its frame.  A
#: float32 slab test errs by ~3 ulps of the distance from the ray's origin (gamma_3, Ize 2013,
#: "Robust BVH Ray Traversal"), for the entry and the exit: 2 gamma_3 ~ 2**-21.4 per unit of
#: distance.  Origins are within ~9 scene diagonals (far ones start at the scene's box,
#: SCENE_ENTRY_*): 2**-16 leaves a factor 4.  Warp itself padded by 1e-3 before NVIDIA/warp#1530.
MESH_BVH_PAD_RELATIVE = 1.0 / 65536.0
#: The scene's diagonal counts for at most this many of the prototype's own diagonals: a small,
#: dense object in a big scene would otherwise get boxes so padded that its BVH stops culling
#: (tools/bench_watertight.py, 300k triangles, trace rate against the plain BVH: 0.97x at 4
#: diagonals, 0.95x at 8, 0.91x at 16, 0.73x at 64, 0.36x at 256).  Rays from farther than
#: ~40 x 8 of its diagonals are not guaranteed a watertight BVH there.
MESH_BVH_REACH_CAP = 8.0
#: ... and at least this many ulps of the prototype's largest coordinate, so that the padded
#: bound is a different float32 far from the origin (a unit box at 1e5: ulp 0.0078).
MESH_BVH_PAD_ULPS = 4.0

#: Ray origins outside the scene's box grown by SCENE_ENTRY_SHIFT_DIAGONALS of its diagonal on
#: every side (cameras far away; at most ~8 diagonals away inside it) are moved along the ray to
#: just before the box (traverse.enter_scene for camera rays, the ray-cast API's kernel for its
#: rays), once for the whole scene (every object sees the same moved ray: seams between instances
#: stay closed).  The move carries a rounding of ~1 ulp of the coordinates, as
#: large as the ray's own; nearer origins keep theirs, and pay no slab test for it.
SCENE_ENTRY_SHIFT_DIAGONALS = 4.0
#: The moved origin lies this fraction of the scene's diagonal, plus SCENE_ENTRY_BACKOFF_DISTANCE
#: times the distance travelled and the origin's magnitude (they bound the rounding of the entry t
#: and of the moved origin, ~2**-22 each), before the box: before any surface the ray can hit.
SCENE_ENTRY_BACKOFF_SIZE = 1.0 / 1024.0
SCENE_ENTRY_BACKOFF_DISTANCE = 1.0 / 524288.0

#: Ize's widening of a slab test's exit distance, 1 + 2 gamma_3 (gamma_n = n eps / (1 - n eps),
#: eps = 2**-24): with it, a float32 slab test never rejects a box the exact ray touches.
SLAB_EXIT_WIDENING = 1.0 + 2.0 * (3.0 * 2.0**-24) / (1.0 - 3.0 * 2.0**-24)

#: A ray parameter larger than any scene extent.
T_INFINITY = 1.0e30

#: Relative tolerance at the rims of closed analytic shapes (cylinder side/cap
#: seams): the side accepts |z| <= h/2 (1 + tol) and a cap accepts
#: x^2 + y^2 <= r^2 (1 + tol), so the two pieces overlap by a few ulps instead of
#: leaving a crack that a ray through the rim could slip through (watertightness).
RIM_TOLERANCE = 4.0e-6

#: Largest finite float32: padded boxes and corners are clipped to it so they stay finite.
FLOAT32_MAX = 3.4028234663852886e38
