"""Error of a render against a reference: beauty (RMSE, relative RMSE, FLIP) and geometry AOVs.

Definitions (all on linear RGB, alpha ignored):

* ``rmse``: sqrt(mean over pixels and R, G, B of (test - ref)^2), in radiance units.
* ``rel_rmse``: sqrt(mean over pixels of (Y - Y_ref)^2) / mean(Y_ref), Y the Rec. 709
  luminance: the same normalisation as the path integrator's ``--target-error``
  estimate (warp_rt.rendering.progressive.relative_error), so the two can be compared.
* ``flip``: mean HDR-FLIP (NVIDIA, Andersson et al. 2021, package ``flip-evaluator``):
  an error after tone mapping at several exposures, in [0, 1], 0 = identical.
* ``depth_rmse``: RMSE of ``distance_to_camera`` [scene units] over pixels that hit
  geometry in both images; ``coverage_err``: fraction of pixels hit in one and not the other.
* ``normal_err_deg``: mean angle [deg] between the ``normals`` AOVs over those pixels.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.errors import WarpRtError
from ..rendering.progressive import luminance

__all__ = ["all_errors", "flip", "geometry_errors", "luminance", "rel_rmse", "require", "rmse", "rmse_luminance"]

#: The optional packages of ``pip install warp_rt[cost]``: module -> package to install.
COST_PACKAGES = {"flip_evaluator": "flip-evaluator", "matplotlib": "matplotlib"}


def require(module: str) -> object:
    """Import an optional dependency of the cost study or say which package to install."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        package = COST_PACKAGES.get(module, module)
        raise WarpRtError(
            f"the cost study needs the Python package {package}: pip install 'warp_rt[cost]' (or pip install {package})"
        ) from None


def _rgb(image: np.ndarray) -> np.ndarray:
    """[H, W, >=3] -> [H, W, 3] float64 with NaN/Inf replaced by 0 (a broken pixel counts as black)."""
    rgb = np.asarray(image, np.float64)[..., :3]
    return np.nan_to_num(rgb, nan=0.0, posinf=0.0, neginf=0.0)


def rmse(test: np.ndarray, ref: np.ndarray) -> float:
    """RMSE over pixels and R, G, B ([H, W, >=3] each)."""
    return float(np.sqrt(np.mean((_rgb(test) - _rgb(ref)) ** 2)))


def rmse_luminance(test: np.ndarray, ref: np.ndarray) -> float:
    """RMSE of the Rec. 709 luminance over pixels ([H, W, >=3] each)."""
    return float(np.sqrt(np.mean((luminance(_rgb(test)) - luminance(_rgb(ref))) ** 2)))


def rel_rmse(test: np.ndarray, ref: np.ndarray) -> float:
    """Luminance RMSE over the reference's mean luminance (inf when the reference is black)."""
    y, y_ref = luminance(_rgb(test)), luminance(_rgb(ref))
    mean = float(y_ref.mean())
    if mean <= 0.0:
        return math.inf
    return float(np.sqrt(np.mean((y - y_ref) ** 2))) / mean


def flip(test: np.ndarray, ref: np.ndarray) -> float:
    """Mean HDR-FLIP error of ``test`` against ``ref`` (linear RGB [H, W, >=3])."""
    fl = require("flip_evaluator")
    r = np.ascontiguousarray(np.maximum(_rgb(ref), 0.0), np.float32)
    t = np.ascontiguousarray(np.maximum(_rgb(test), 0.0), np.float32)
    if not np.any(r > 0.0):
        return float(np.any(t > 0.0))  # HDR-FLIP's exposure range is undefined on a black reference
    _, mean_error, _ = fl.evaluate(r, t, "HDR", inputsRGB=False, applyMagma=False, computeMeanError=True)
    return float(mean_error)


def geometry_errors(
    depth: np.ndarray | None, depth_ref: np.ndarray | None, normals: np.ndarray | None, normals_ref: np.ndarray | None
) -> dict[str, float | None]:
    """Depth RMSE, coverage mismatch and mean normal angle (None where an AOV is missing).

    Args:
        depth, depth_ref: [H, W] distance_to_camera (+inf on a miss), or None.
        normals, normals_ref: [H, W, 3] normals AOV, or None.
    """
    out: dict[str, float | None] = {"depth_rmse": None, "coverage_err": None, "normal_err_deg": None}
    if depth is None or depth_ref is None:
        return out
    hit, hit_ref = np.isfinite(depth), np.isfinite(depth_ref)
    both = hit & hit_ref
    out["coverage_err"] = float(np.mean(hit != hit_ref))
    if both.any():
        diff = depth[both].astype(np.float64) - depth_ref[both]
        out["depth_rmse"] = float(np.sqrt(np.mean(diff**2)))
    else:
        out["depth_rmse"] = 0.0
    if normals is not None and normals_ref is not None and both.any():
        a = normals[both].astype(np.float64)
        b = normals_ref[both].astype(np.float64)
        ok = (np.linalg.norm(a, axis=1) > 0.0) & (np.linalg.norm(b, axis=1) > 0.0)
        # atan2(|a x b|, a . b): exact 0 for equal vectors and accurate at small angles (arccos is not)
        angle = np.arctan2(np.linalg.norm(np.cross(a[ok], b[ok]), axis=1), np.einsum("ij,ij->i", a[ok], b[ok]))
        out["normal_err_deg"] = float(np.degrees(angle).mean()) if ok.any() else 0.0
    return out


def all_errors(test_beauty: np.ndarray, test_aovs: dict, ref_beauty: np.ndarray, ref_aovs: dict) -> dict:
    """Every metric of this module as a dict (keys: rmse, rel_rmse, flip, depth_rmse, coverage_err, normal_err_deg)."""
    out = {"rmse": rmse(test_beauty, ref_beauty), "rel_rmse": rel_rmse(test_beauty, ref_beauty),
           "flip": flip(test_beauty, ref_beauty)}
    out.update(geometry_errors(test_aovs.get("distance_to_camera"), ref_aovs.get("distance_to_camera"),
                               test_aovs.get("normals"), ref_aovs.get("normals")))
    return out
