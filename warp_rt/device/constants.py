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

#: Padding of world-space bounds of flat objects (planes, axis-aligned quads) so the
#: top-level BVH slabs test never sees a zero-thickness box, relative to magnitude.
BOUNDS_PAD_RELATIVE = 1.0e-6

#: A ray parameter larger than any scene extent.
T_INFINITY = 1.0e30

#: Relative tolerance at the rims of closed analytic shapes (cylinder side/cap
#: seams): the side accepts |z| <= h/2 (1 + tol) and a cap accepts
#: x^2 + y^2 <= r^2 (1 + tol), so the two pieces overlap by a few ulps instead of
#: leaving a crack that a ray through the rim could slip through (watertightness).
RIM_TOLERANCE = 4.0e-6
