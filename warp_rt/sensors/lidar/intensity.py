"""Intensity: the lidar equation's received power, raw and as a calibrated reflectivity.

Per sub-ray the kernel (``kernels.py``) computes ``w * rho * cos(theta) / r^2 * exp(-2 alpha r)``: footprint
weight w (the sub-ray weights sum to 1), reflectance rho at the laser wavelength, incidence angle theta
between the beam and the surface normal, range r [m] and atmospheric extinction alpha [1/m] (two ways).
rho is ``primvars:warp_rt:lidarReflectance`` (a float in [0, 1] on the gprim, an ancestor, or per
instance on a PointInstancer) when authored, else the luminance of the material's diffuse colour
(albedo luminance, Rec. 709 weights).  An echo's raw intensity is the sum over its sub-rays, so a
surface of rho = 1 filling the footprint at normal incidence 1 m away reads 1.

The calibrated reflectivity undoes range and atmosphere: ``raw * r^2 * exp(2 alpha r)`` = the
footprint-weighted rho cos(theta) of the echo, in [0, 1] for diffuse surfaces (what Ouster's
"reflectivity" channel and Velodyne's calibrated reflectivity approximate).
"""

from __future__ import annotations

import numpy as np

#: The primvar that gives a surface's reflectance at the laser wavelength (documented in docs/lidar.md).
REFLECTANCE_PRIMVAR = "primvars:warp_rt:lidarReflectance"


def reflectivity(raw: np.ndarray, range_m: np.ndarray, attenuation_per_m: float) -> np.ndarray:
    """Calibrated reflectivity of echoes: raw power with the 1/r^2 and two-way extinction undone."""
    r = np.asarray(range_m, np.float64)
    return np.asarray(raw, np.float64) * r * r * np.exp(2.0 * attenuation_per_m * r)


def expected_raw(rho: float, cos_incidence: np.ndarray, range_m: np.ndarray, attenuation_per_m: float = 0.0):
    """The model's raw intensity of a surface filling the footprint (for tests and calibration)."""
    r = np.asarray(range_m, np.float64)
    return rho * np.asarray(cos_incidence, np.float64) / (r * r) * np.exp(-2.0 * attenuation_per_m * r)
