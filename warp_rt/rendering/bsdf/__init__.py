"""The BSDF of a surface over all its layers, with lobe flags (pbrt's BxDFFlags, Mitsuba's BSDFFlags).

``flags.py``: the lobe flags (a Python IntFlag; the device constants derive from it).
``sample.py``: the structs every sampler / evaluator returns (BSDFSample, BSDFEval, DeltaLobes).
``layered.py``: ``make_bsdf(features)`` -> ``BSDF(sample, eval, pdf, delta, ...)`` over both layers:
the opaque layer (``opaque.py``: diffuse or Oren-Nayar ``oren_nayar.py``, sheen ``sheen.py``,
GGX specular, clearcoat) with weight ``opacity`` and the dielectric layer (``dielectric.py``:
smooth, rough GGX, thin-walled, absorbing) with weight ``1 - opacity``, each lobe compiled
only when the scene's Features call for it.  The building blocks (Fresnel, Snell, GGX) are
in warp_rt.rendering.bsdf.microfacet.  Path, Whitted and reference integrators all use ``make_bsdf``.
"""

from .flags import BSDFFlags

__all__ = ["BSDFFlags"]
