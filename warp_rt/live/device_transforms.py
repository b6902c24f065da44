"""Transforms given as a ``wp.array`` on the live scene's device: checked and converted by a Warp kernel.

``set_transforms(path, array)`` with a ``wp.array`` of ``wp.transform`` (Newton's ``state.body_q``), ``wp.mat44``
or ``wp.mat44d`` [envs] never reads the array on the host: one kernel converts every env's entry to a float64
column-convention matrix in a staging buffer, with the checks of ``rows.check_matrices`` (NaN/Inf, beyond
float32, not affine, a singular 3x3 part; a zero quaternion) done there too, each env's verdict a code and
their count one flag; the host reads that one int.  Only a valid update is committed (the caller writes the
staged matrices into the env tables), so a failed one changes nothing.

The conversion is the numpy path's, operation for operation in float64 (``rows.quat_to_matrix`` for
``wp.transform``, a cast for ``wp.mat44``), so the staged matrices equal it bit for bit (tests/live); the
singular test's determinant is a cofactor expansion here and LAPACK's there, which can differ in its last
bits, so only a matrix within an ulp of the threshold (|det| = 1e-12 x scale^3) could be judged differently.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..core.errors import SettingsError
from .rows import FLOAT32_MAX, SINGULAR_RELATIVE_DET

OK, NOT_FINITE, BEYOND_FLOAT32, NOT_AFFINE, SINGULAR, ZERO_QUATERNION = range(6)
_REASONS = {NOT_FINITE: "contains NaN or Inf", BEYOND_FLOAT32: f"has entries beyond float32 ({FLOAT32_MAX:.3g})",
            NOT_AFFINE: "is not affine (last column must be 0, 0, 0, 1 in USD's row-vector convention)",
            SINGULAR: "has a singular 3x3 part", ZERO_QUATERNION: "is a wp.transform with a zero quaternion"}
_F32_MAX = wp.constant(wp.float64(FLOAT32_MAX))
_REL_DET = wp.constant(wp.float64(SINGULAR_RELATIVE_DET))


@wp.func
def _finite(x: wp.float64) -> bool:
    return wp.isfinite(x)


@wp.func
def _verdict(m: wp.mat44d) -> int:
    """rows.check_matrices' verdict on one row-convention float64 matrix."""
    for i in range(4):
        for j in range(4):
            if not _finite(m[i, j]):
                return NOT_FINITE
    for i in range(4):
        for j in range(4):
            if wp.abs(m[i, j]) > _F32_MAX:
                return BEYOND_FLOAT32
    if m[0, 3] != wp.float64(0.0) or m[1, 3] != wp.float64(0.0) or m[2, 3] != wp.float64(0.0):
        return NOT_AFFINE
    if m[3, 3] != wp.float64(1.0):
        return NOT_AFFINE
    scale = wp.float64(0.0)
    for j in range(3):  # numpy: norm over axis 1 of the [n, 3, 3] part (each column), the largest
        s = wp.float64(0.0)
        for i in range(3):
            s = s + m[i, j] * m[i, j]
        scale = wp.max(scale, wp.sqrt(s))
    det = (m[0, 0] * (m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1]) - m[0, 1] * (m[1, 0] * m[2, 2] - m[1, 2] * m[2, 0])
           + m[0, 2] * (m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]))
    if not (wp.abs(det) > _REL_DET * scale * scale * scale) or scale == wp.float64(0.0):
        return SINGULAR
    return OK


@wp.func
def _commit(k: int, m: wp.mat44d, code: int, out: wp.array(dtype=wp.mat44d), codes: wp.array(dtype=int),
            bad: wp.array(dtype=int)):
    if code == OK:
        code = _verdict(m)
    codes[k] = code
    if code != OK:
        wp.atomic_add(bad, 0, 1)
    out[k] = wp.transpose(m)  # column convention, as rows.check_matrices returns


@wp.kernel(enable_backward=False)
def _stage_transforms(src: wp.array(dtype=wp.transformf), out: wp.array(dtype=wp.mat44d),
                      codes: wp.array(dtype=int), bad: wp.array(dtype=int)):
    """rows.quat_to_matrix in float64, operation for operation (numpy's norm: a sequential sum of squares)."""
    k = wp.tid()
    t = src[k]
    p = wp.transform_get_translation(t)
    q = wp.transform_get_rotation(t)
    qx, qy, qz, qw = wp.float64(q[0]), wp.float64(q[1]), wp.float64(q[2]), wp.float64(q[3])
    n = wp.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    code = OK
    finite = _finite(wp.float64(p[0])) and _finite(wp.float64(p[1])) and _finite(wp.float64(p[2]))
    finite = finite and _finite(qx) and _finite(qy) and _finite(qz) and _finite(qw)
    if not finite:
        code = NOT_FINITE
    elif not _finite(n) or n == wp.float64(0.0):
        code = ZERO_QUATERNION
    d = wp.where(n > wp.float64(0.0), n, wp.float64(1.0))
    x, y, z, w = qx / d, qy / d, qz / d, qw / d
    one, two, zero = wp.float64(1.0), wp.float64(2.0), wp.float64(0.0)
    col = wp.mat44d(one - two * (y * y + z * z), two * (x * y - z * w), two * (x * z + y * w), wp.float64(p[0]),
                    two * (x * y + z * w), one - two * (x * x + z * z), two * (y * z - x * w), wp.float64(p[1]),
                    two * (x * z - y * w), two * (y * z + x * w), one - two * (x * x + y * y), wp.float64(p[2]),
                    zero, zero, zero, one)
    _commit(k, wp.transpose(col), code, out, codes, bad)


@wp.kernel(enable_backward=False)
def _stage_mat44(src: wp.array(dtype=wp.mat44), out: wp.array(dtype=wp.mat44d), codes: wp.array(dtype=int),
                 bad: wp.array(dtype=int)):
    k = wp.tid()
    a = src[k]
    m = wp.mat44d()
    for i in range(4):
        for j in range(4):
            m[i, j] = wp.float64(a[i, j])
    _commit(k, m, OK, out, codes, bad)


@wp.kernel(enable_backward=False)
def _stage_mat44d(src: wp.array(dtype=wp.mat44d), out: wp.array(dtype=wp.mat44d), codes: wp.array(dtype=int),
                  bad: wp.array(dtype=int)):
    k = wp.tid()
    _commit(k, src[k], OK, out, codes, bad)


_KERNELS = {wp.transformf: _stage_transforms, wp.mat44: _stage_mat44, wp.mat44d: _stage_mat44d}


def stage_device_transforms(ms: wp.array, path: str, envs: int, device: str) -> np.ndarray:
    """[envs, 4, 4] float64 column-convention matrices of ``ms`` (a wp.array on ``device``), checked on the
    device; SettingsError naming the prim, the env and the reason when any entry is refused.

    The input is never read on the host: the kernel reads it, the host reads one int (and, on a refusal,
    the per-env codes).  The staged matrices come back as a view on the CPU (no copy); on CUDA as one
    download of envs x 128 bytes of checked matrices (the host keeps every env's matrices for the
    top-level boxes, the host Scene and the sensor poses).
    """
    kernel = _KERNELS.get(ms.dtype)
    if kernel is None:
        raise SettingsError(f"live scene: {path}: a wp.array of wp.transform or wp.mat44 is needed, got "
                            f"{getattr(ms.dtype, '__name__', ms.dtype)}")
    if ms.ndim != 1 or ms.shape[0] != envs:
        raise SettingsError(f"live scene: {path}: set_transforms needs one transform per env ({envs}), got an "
                            f"array of shape {ms.shape}")
    from ..rendering.compile_notice import load_kernels

    out = wp.empty(envs, dtype=wp.mat44d, device=device)
    codes = wp.empty(envs, dtype=int, device=device)
    bad = wp.zeros(1, dtype=int, device=device)
    load_kernels([kernel], device, "live transforms")
    wp.launch(kernel, dim=envs, inputs=[ms, out, codes, bad], device=device)
    if int(bad.numpy()[0]):  # the one flag read back
        c = codes.numpy()
        k = int(np.nonzero(c != OK)[0][0])
        raise SettingsError(f"live scene: {path}: transform (env {k}) {_REASONS[int(c[k])]}")
    return out.numpy()
