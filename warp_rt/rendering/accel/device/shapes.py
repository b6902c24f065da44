"""Closed-form ray intersections with the analytic shapes, in their canonical frames.

Each routine takes an object-space ray (origin ``o``, direction ``d``, NOT
necessarily unit length: the ray parameter ``t`` is then the same as in world
space) and returns ``vec4(t, n)``: the smallest root with ``0 < t < t_max`` and
the outward geometric normal there (unit length), or ``t = t_max`` when none.

Numerical care (tested in tests/rendering/accel/test_intersect.py against float64):
    * Quadratics use the stable form q = -(b + sign(b) sqrt(disc)) / 2, t0 = q / a,
      t1 = c / q, so no root is computed as a difference of nearly equal numbers.
    * The discriminant is computed from the ray's closest approach to the axis,
      a * (r^2 - |l|^2) with l = o - (o.d / d.d) d, instead of b^2 - 4ac, which
      loses all precision when the ray starts far away (Haines et al., "Precision
      Improvements for Ray/Sphere Intersection", Ray Tracing Gems, ch. 7).
    * Sphere and cylinder are solved for o / s and r / s with a unit direction, s the
      larger of the origin's largest coordinate and the shape's size, and t scaled back:
      float32 squares overflow past 1.8e19 and underflow below 1e-19, which made a
      sphere of radius 1e19 report its far side and one of 1e20 vanish.
"""

from __future__ import annotations

import warp as wp

from ...device.constants import RIM_TOLERANCE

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
def _unit_and_length(d: wp.vec3) -> wp.vec4:
    """(unit direction, |d|) of d, without squaring d's components (no overflow or underflow).

    Returns (0, 0, 0, 0) for d = 0.
    """
    m = wp.max(wp.max(wp.abs(d[0]), wp.abs(d[1])), wp.abs(d[2]))
    if m == 0.0:
        return wp.vec4(0.0, 0.0, 0.0, 0.0)
    e = d / m
    le = wp.length(e)  # in [1, sqrt(3)]
    u = e / le
    return wp.vec4(u[0], u[1], u[2], m * le)


@wp.func
def _length_scale(o: wp.vec3, size: float) -> float:
    """A length scale of a ray/shape problem: the origin's largest coordinate or the shape's size.

    The quadratics are solved for o / scale and size / scale (all O(1)), so squares
    neither overflow (|o| or r > 1.8e19 in float32) nor underflow (< 1e-19).
    """
    s = wp.max(wp.max(wp.abs(o[0]), wp.abs(o[1])), wp.max(wp.abs(o[2]), size))
    if s > 0.0:
        return s
    return 1.0


@wp.func
def ray_sphere(o: wp.vec3, d: wp.vec3, radius: float, t_max: float) -> wp.vec4:
    """Sphere of ``radius`` about the origin.  Rays from inside hit the far side.

    Solved in units of the problem's length scale with a unit direction; the returned
    normal has unit length.
    """
    u = _unit_and_length(d)
    if u[3] == 0.0 or radius <= 0.0:
        return wp.vec4(t_max, 0.0, 0.0, 0.0)
    dn = wp.vec3(u[0], u[1], u[2])
    s = _length_scale(o, radius)
    os = o / s
    rs = radius / s
    bh = -wp.dot(os, dn)
    l = os + bh * dn
    r2 = rs * rs
    disc = r2 - wp.dot(l, l)
    if disc < 0.0:
        return wp.vec4(t_max, 0.0, 0.0, 0.0)
    c = wp.dot(os, os) - r2
    roots = _stable_roots(1.0, bh, c, disc)
    ts = roots[0]
    side = float(-1.0)  # the near root is bh - sqrt(disc)
    if ts <= 0.0:
        ts = roots[1]
        side = 1.0
    t = ts * (s / u[3])
    if ts <= 0.0 or t >= t_max:
        return wp.vec4(t_max, 0.0, 0.0, 0.0)
    # the hit relative to the centre as l +- sqrt(disc) dn: os + ts dn would cancel to nothing for
    # an origin far away (|os| ~ 1 against rs ~ 1e-7: a zero normal, fuzz/hypothesis finding)
    n = wp.normalize(l + (side * wp.sqrt(disc)) * dn)
    return wp.vec4(t, n[0], n[1], n[2])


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
    """Closed cylinder: side x^2 + y^2 = r^2 for |z| <= h/2, plus the two caps.

    Solved in units of the problem's length scale with a unit direction (see ray_sphere);
    the side's normal has unit length.
    """
    u = _unit_and_length(d)
    if u[3] == 0.0:
        return wp.vec4(t_max, 0.0, 0.0, 0.0)
    dn = wp.vec3(u[0], u[1], u[2])
    s = _length_scale(o, wp.max(radius, 0.5 * height))
    to_t = s / u[3]  # scaled parameter -> ray parameter
    os = o / s
    rs = radius / s
    half = 0.5 * height / s
    limit = t_max / to_t  # t_max in scaled units (inf when to_t underflows: compares correctly)
    best = limit
    n = wp.vec3(0.0, 0.0, 0.0)
    # --- side: a 2D circle test on the xy projection ----------------------------
    a = dn[0] * dn[0] + dn[1] * dn[1]
    if a > 0.0:
        bh = -(os[0] * dn[0] + os[1] * dn[1])
        lx = os[0] + (bh / a) * dn[0]
        ly = os[1] + (bh / a) * dn[1]
        r2 = rs * rs
        disc = a * (r2 - (lx * lx + ly * ly))
        if disc >= 0.0:
            c = os[0] * os[0] + os[1] * os[1] - r2
            roots = _stable_roots(a, bh, c, disc)
            for k in range(2):
                t = roots[k]
                if t > 0.0 and t < best:
                    z = os[2] + t * dn[2]
                    if wp.abs(z) <= half * (1.0 + _RIM):
                        best = t
                        n = wp.normalize(wp.vec3(os[0] + t * dn[0], os[1] + t * dn[1], 0.0))
    # --- caps ----------------------------------------------------------------
    t_top = ray_disk_z(os, dn, half, rs, best)
    if t_top < best:
        best = t_top
        n = wp.vec3(0.0, 0.0, 1.0)
    t_bottom = ray_disk_z(os, dn, -half, rs, best)
    if t_bottom < best:
        best = t_bottom
        n = wp.vec3(0.0, 0.0, -1.0)
    if best >= limit:
        return wp.vec4(t_max, 0.0, 0.0, 0.0)
    t = wp.min(best * to_t, t_max)
    if t >= t_max:
        return wp.vec4(t_max, 0.0, 0.0, 0.0)
    return wp.vec4(t, n[0], n[1], n[2])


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
    """Dispatch on the shape tag (warp_rt.core.scene.ShapeKind values)."""
    if kind == 1:
        return ray_sphere(o, d, params[0], t_max)
    if kind == 2:
        return ray_cylinder(o, d, params[0], params[1], t_max)
    return ray_plane(o, d, params[0], params[1], t_max)
