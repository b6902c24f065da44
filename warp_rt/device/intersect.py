"""Closed-form ray intersections with the analytic shapes, in their canonical frames.

Each routine takes an object-space ray (origin ``o``, direction ``d``, NOT
necessarily unit length: the ray parameter ``t`` is then the same as in world
space) and returns ``vec4(t, n)``: the smallest root with ``0 < t < t_max`` and
the outward geometric normal there (unnormalised), or ``t = t_max`` when none.

Numerical care (tested in tests/test_intersect.py against float64):
    * Quadratics use the stable form q = -(b + sign(b) sqrt(disc)) / 2, t0 = q / a,
      t1 = c / q, so no root is computed as a difference of nearly equal numbers.
    * The discriminant is computed from the ray's closest approach to the axis,
      a * (r^2 - |l|^2) with l = o - (o.d / d.d) d, instead of b^2 - 4ac, which
      loses all precision when the ray starts far away (Haines et al., "Precision
      Improvements for Ray/Sphere Intersection", Ray Tracing Gems, ch. 7).
"""

from __future__ import annotations

import warp as wp

from .constants import RIM_TOLERANCE

_RIM = wp.constant(RIM_TOLERANCE)


@wp.func
def _stable_roots(a: float, bh: float, c: float, disc: float) -> wp.vec2:
    """Roots (ascending) of a t^2 - 2 bh t + c = 0 given disc = bh^2 - a c >= 0."""
    s = wp.sqrt(disc)
    q = bh + wp.where(bh >= 0.0, s, -s)
    t0 = float(0.0)
    t1 = float(0.0)
    if q == 0.0:  # bh == 0 and disc == 0: the double root 0
        return wp.vec2(0.0, 0.0)
    t0 = c / q
    t1 = q / a
    return wp.vec2(wp.min(t0, t1), wp.max(t0, t1))


@wp.func
def ray_sphere(o: wp.vec3, d: wp.vec3, radius: float, t_max: float) -> wp.vec4:
    """Sphere of ``radius`` about the origin.  Rays from inside hit the far side."""
    a = wp.dot(d, d)
    bh = -wp.dot(o, d)
    l = o + (bh / a) * d
    r2 = radius * radius
    disc = a * (r2 - wp.dot(l, l))
    if disc < 0.0 or a == 0.0:
        return wp.vec4(t_max, 0.0, 0.0, 0.0)
    c = wp.dot(o, o) - r2
    roots = _stable_roots(a, bh, c, disc)
    t = roots[0]
    if t <= 0.0:
        t = roots[1]
    if t <= 0.0 or t >= t_max:
        return wp.vec4(t_max, 0.0, 0.0, 0.0)
    p = o + t * d
    return wp.vec4(t, p[0], p[1], p[2])


@wp.func
def ray_disk_z(o: wp.vec3, d: wp.vec3, z: float, radius: float, t_max: float) -> float:
    """Parameter where the ray crosses the disk z = const, |xy| <= radius, else t_max."""
    if d[2] == 0.0:
        return t_max
    t = (z - o[2]) / d[2]
    if t <= 0.0 or t >= t_max:
        return t_max
    x = o[0] + t * d[0]
    y = o[1] + t * d[1]
    if x * x + y * y > radius * radius * (1.0 + _RIM):
        return t_max
    return t


@wp.func
def ray_cylinder(o: wp.vec3, d: wp.vec3, radius: float, height: float, t_max: float) -> wp.vec4:
    """Closed cylinder: side x^2 + y^2 = r^2 for |z| <= h/2, plus the two caps."""
    half = 0.5 * height
    best = t_max
    n = wp.vec3(0.0, 0.0, 0.0)
    # --- side: a 2D circle test on the xy projection ----------------------------
    a = d[0] * d[0] + d[1] * d[1]
    if a > 0.0:
        bh = -(o[0] * d[0] + o[1] * d[1])
        lx = o[0] + (bh / a) * d[0]
        ly = o[1] + (bh / a) * d[1]
        r2 = radius * radius
        disc = a * (r2 - (lx * lx + ly * ly))
        if disc >= 0.0:
            c = o[0] * o[0] + o[1] * o[1] - r2
            roots = _stable_roots(a, bh, c, disc)
            for k in range(2):
                t = roots[k]
                if t > 0.0 and t < best:
                    z = o[2] + t * d[2]
                    if wp.abs(z) <= half * (1.0 + _RIM):
                        best = t
                        n = wp.vec3(o[0] + t * d[0], o[1] + t * d[1], 0.0)
    # --- caps ----------------------------------------------------------------
    t_top = ray_disk_z(o, d, half, radius, best)
    if t_top < best:
        best = t_top
        n = wp.vec3(0.0, 0.0, 1.0)
    t_bottom = ray_disk_z(o, d, -half, radius, best)
    if t_bottom < best:
        best = t_bottom
        n = wp.vec3(0.0, 0.0, -1.0)
    return wp.vec4(best, n[0], n[1], n[2])


@wp.func
def ray_plane(o: wp.vec3, d: wp.vec3, width: float, length: float, t_max: float) -> wp.vec4:
    """Rectangle z = 0, |x| <= width/2, |y| <= length/2, normal +Z.  Parallel rays miss."""
    if d[2] == 0.0:
        return wp.vec4(t_max, 0.0, 0.0, 0.0)
    t = -o[2] / d[2]
    if t <= 0.0 or t >= t_max:
        return wp.vec4(t_max, 0.0, 0.0, 0.0)
    x = o[0] + t * d[0]
    y = o[1] + t * d[1]
    if wp.abs(x) > 0.5 * width or wp.abs(y) > 0.5 * length:
        return wp.vec4(t_max, 0.0, 0.0, 0.0)
    return wp.vec4(t, 0.0, 0.0, 1.0)


@wp.func
def ray_shape(kind: int, o: wp.vec3, d: wp.vec3, params: wp.vec4, t_max: float) -> wp.vec4:
    """Dispatch on the shape tag (warp_rt.scene.ShapeKind values)."""
    if kind == 1:
        return ray_sphere(o, d, params[0], t_max)
    if kind == 2:
        return ray_cylinder(o, d, params[0], params[1], t_max)
    return ray_plane(o, d, params[0], params[1], t_max)
