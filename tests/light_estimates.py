"""Device helper shared by the light tests: the one-sample NEE estimate of unshadowed irradiance."""

from __future__ import annotations

import warp as wp

from warp_rt.rendering.lights.sampler import LightLiSample


@wp.func
def nee_weight(s: LightLiSample, n: wp.vec3) -> float:
    """cos / (pdf * choice) of a light sample at a surface of normal n (delta lights: cos / choice), 0 if none."""
    c = wp.max(wp.dot(s.wi, n), 0.0)
    w = float(0.0)
    if s.found != 0 and s.choice > 0.0:
        if s.delta != 0:
            w = c / s.choice
        elif s.pdf > 0.0:
            w = c / (s.pdf * s.choice)
    return w
