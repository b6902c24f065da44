"""Returns: a beam's sub-ray hits grouped into echoes by range, and the echoes a sensor reports.

Host code after the hit buffers (numpy, vectorised over beams).  A beam's sub-rays are sorted by range;
a gap larger than the minimum echo separation starts a new echo.  An echo's range is the power-weighted
mean of its sub-rays' ranges (so a beam on one flat surface reports its centre ray's range: the sub-ray
pattern is point-symmetric) and its power is their sum.  What is reported (``--returns``):

* ``first``: the nearest echo;  ``last``: the farthest;  ``strongest``: the one with most power;
* ``dual``: the strongest and the last, and when they are the same echo the strongest and the second
  strongest (Velodyne's dual-return mode, VLP-16 User Manual "Dual Return Mode").

A beam whose footprint straddles an edge or a cut-out, with the near and far parts further apart than
the separation, thus yields two echoes, as a real sensor does.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ...core.errors import SettingsError

RETURN_MODES = ("first", "last", "strongest", "dual")


@dataclass(frozen=True, eq=False)
class Echoes:
    """The reported returns (M rows), in beam order, nearer echo first within a beam.

    Attributes:
        beam: [M] int64 beam index.
        range_m: [M] float64 power-weighted mean range [m].
        power: [M] float64 summed received power of the echo's sub-rays.
        echo: [M] uint8 index of the echo among the beam's echoes by range (0: nearest).
        instance_id, semantic_id: [M] uint32 of the echo's strongest sub-ray.
    """

    beam: np.ndarray
    range_m: np.ndarray
    power: np.ndarray
    echo: np.ndarray
    instance_id: np.ndarray
    semantic_id: np.ndarray

    def __len__(self) -> int:
        return int(self.beam.shape[0])

    def take(self, keep: np.ndarray) -> "Echoes":
        return Echoes(self.beam[keep], self.range_m[keep], self.power[keep], self.echo[keep],
                      self.instance_id[keep], self.semantic_id[keep])


def check_mode(mode: str) -> str:
    if mode not in RETURN_MODES:
        raise SettingsError(f"--returns {mode}: expected one of {', '.join(RETURN_MODES)}")
    return mode


def group_returns(range_m: np.ndarray, power: np.ndarray, instance_id: np.ndarray, semantic_id: np.ndarray,
                  min_range_m: float, max_range_m: float, min_separation_m: float, mode: str) -> Echoes:
    """Group [N, S] sub-ray hits into echoes and select the reported ones (see the module docstring).

    Sub-rays outside [min_range_m, max_range_m], misses (+inf) and hits with zero power (a black
    surface) give nothing.
    """
    check_mode(mode)
    n, s = range_m.shape
    if s == 1:  # one ray per beam: each hit is the beam's only echo, whatever the mode
        r = np.asarray(range_m, np.float64)
        p = np.asarray(power, np.float64)
        valid = np.isfinite(r) & (r >= min_range_m) & (r <= max_range_m) & (p > 0.0)
        beam = np.nonzero(valid[:, 0])[0]
        return Echoes(beam.astype(np.int64), r[beam, 0], p[beam, 0], np.zeros(len(beam), np.uint8),
                      np.asarray(instance_id)[beam, 0], np.asarray(semantic_id)[beam, 0])
    psum, prsum, ids_inst, ids_sem, count, strongest, second = _echo_sums(
        range_m, power, instance_id, semantic_id, min_range_m, max_range_m, min_separation_m)
    has = count > 0
    beams = np.arange(n)
    if mode == "first":
        chosen = [(has, np.zeros(n, np.int64))]
    elif mode == "last":
        chosen = [(has, np.maximum(count - 1, 0))]
    elif mode == "strongest":
        chosen = [(has, strongest)]
    else:
        last = np.maximum(count - 1, 0)
        other = np.where(last != strongest, last, second)
        chosen = [(has, strongest), (has & (count > 1), other)]
    parts_beam, parts_echo = [], []
    for ok, echo in chosen:
        parts_beam.append(beams[ok])
        parts_echo.append(echo[ok])
    beam = np.concatenate(parts_beam)
    echo = np.concatenate(parts_echo)
    if len(chosen) > 1:  # one echo per beam: already in beam order
        order = np.lexsort((echo, beam))
        beam, echo = beam[order], echo[order]
    k = beam * s + echo
    pw = psum.reshape(-1)[k]
    return Echoes(beam.astype(np.int64), prsum.reshape(-1)[k] / pw, pw, echo.astype(np.uint8),
                  ids_inst.reshape(-1)[k], ids_sem.reshape(-1)[k])


@functools.cache
def _echo_kernel():
    """The per-beam grouping kernel (compiled once, on first use; float64 sums as numpy's)."""
    import warp as wp

    @wp.kernel(enable_backward=False, module="unique")
    def echo_sums(s: int, rng: wp.array(dtype=wp.float64), pw: wp.array(dtype=wp.float64),
                  pr: wp.array(dtype=wp.float64), inst: wp.array(dtype=wp.uint32), sem: wp.array(dtype=wp.uint32),
                  min_r: wp.float64, max_r: wp.float64, sep: wp.float64, order: wp.array(dtype=int),
                  psum: wp.array(dtype=wp.float64), prsum: wp.array(dtype=wp.float64),
                  out_inst: wp.array(dtype=wp.uint32), out_sem: wp.array(dtype=wp.uint32),
                  count: wp.array(dtype=int), strongest: wp.array(dtype=int), second: wp.array(dtype=int)):
        """dim = beams; arrays [beams x s], row beam x s + sub-ray.  A beam's valid sub-rays (finite, in
        [min_r, max_r], power > 0) stable-sorted by range (insertion: equal ranges keep their sub-ray order), cut
        into echoes where the gap to the previous exceeds ``sep``; each echo's power and power x range (``pr``)
        summed in float64 in that order, and the ids of its first most powerful sub-ray, at row beam x s + echo
        (the rows past the beam's last echo are 0); per beam its echo count, its first most powerful echo and the
        first most powerful of the others (0 where there is none), as numpy's argmax over the power sums."""
        i = wp.tid()
        base = i * s
        m = int(0)
        for j in range(s):
            r = rng[base + j]
            p = pw[base + j]
            if r - r == wp.float64(0.0) and r >= min_r and r <= max_r and p > wp.float64(0.0):
                k = m
                while k > 0 and rng[base + order[base + k - 1]] > r:
                    order[base + k] = order[base + k - 1]
                    k -= 1
                order[base + k] = j
                m += 1
        c = int(0)  # echoes written
        prev = wp.float64(0.0)
        acc_p = wp.float64(0.0)
        acc_pr = wp.float64(0.0)
        best = wp.float64(0.0)
        best_i = wp.uint32(0)
        best_s = wp.uint32(0)
        for q in range(m):
            j = order[base + q]
            r = rng[base + j]
            p = pw[base + j]
            if q > 0 and r - prev > sep:  # the echo so far ends here: written; the next one starts from 0
                psum[base + c] = acc_p
                prsum[base + c] = acc_pr
                out_inst[base + c] = best_i
                out_sem[base + c] = best_s
                c += 1
                acc_p = wp.float64(0.0)
                acc_pr = wp.float64(0.0)
                best = wp.float64(0.0)
            if p > best:
                best = p
                best_i = inst[base + j]
                best_s = sem[base + j]
            prev = r
            acc_p = acc_p + p
            acc_pr = acc_pr + pr[base + j]  # the product made on the host: never fused into an FMA
        if m > 0:
            psum[base + c] = acc_p
            prsum[base + c] = acc_pr
            out_inst[base + c] = best_i
            out_sem[base + c] = best_s
            c += 1
        for q in range(c, s):
            psum[base + q] = wp.float64(0.0)
            prsum[base + q] = wp.float64(0.0)
            out_inst[base + q] = wp.uint32(0)
            out_sem[base + q] = wp.uint32(0)
        top = int(0)
        for q in range(1, c):
            if psum[base + q] > psum[base + top]:
                top = q
        runner = int(0)
        if top == 0 and c > 1:
            runner = 1
        for q in range(c):
            if q != top and psum[base + q] > psum[base + runner]:
                runner = q
        count[i] = c
        strongest[i] = top
        second[i] = runner

    return echo_sums


def _echo_sums(range_m: np.ndarray, power: np.ndarray, instance_id: np.ndarray, semantic_id: np.ndarray,
               min_range_m: float, max_range_m: float, min_separation_m: float) -> tuple:
    """[N, S] per-beam echoes of sub-ray hits, on the CPU (the hits are host arrays): (power sum float64, power x
    range sum float64, instance id uint32, semantic id uint32), echo e of beam b at [b, e], nearest echo first;
    then [N] int64 each beam's echo count, its strongest echo and the strongest of the others.

    One Warp kernel thread per beam (a beam's S sub-rays sorted in place): the numbers of sorting every beam's
    sub-rays with numpy and scattering them with ``np.add.at``, bit for bit (the same float64 operations in the
    same order; tests/sensors/lidar/test_returns.py checks it against a per-beam reference), without that
    path's sorts and scatters of N x S rows (12 ms of a VLP-16 scan's ~40 on the CPU, docs/live.md).
    """
    import warp as wp

    from ...rendering.device import init_warp

    init_warp()
    n, s = range_m.shape
    r64 = np.ascontiguousarray(range_m, np.float64).reshape(-1)
    p64 = np.ascontiguousarray(power, np.float64).reshape(-1)
    with np.errstate(invalid="ignore"):  # inf x 0 on a miss: never read (not a valid sub-ray)
        pr = r64 * p64
    ids = [np.ascontiguousarray(a, np.uint32).reshape(-1) for a in (instance_id, semantic_id)]
    out = [np.empty(n * s, np.float64), np.empty(n * s, np.float64), np.empty(n * s, np.uint32),
           np.empty(n * s, np.uint32)]
    per_beam = [np.zeros(n, np.int32) for _ in range(3)]
    if n:
        def view(a):  # a Warp array over the numpy buffer (CPU: no copy)
            dtype = {np.dtype(np.float64): wp.float64, np.dtype(np.uint32): wp.uint32, np.dtype(np.int32): int}[a.dtype]
            return wp.array(a, dtype=dtype, device="cpu", copy=False)

        order = wp.empty(n * s, dtype=int, device="cpu")
        wp.launch(_echo_kernel(), dim=n, inputs=[s, view(r64), view(p64), view(pr), view(ids[0]), view(ids[1]),
                                                 float(min_range_m), float(max_range_m), float(min_separation_m),
                                                 order, *(view(a) for a in out), *(view(a) for a in per_beam)],
                  device="cpu")
    return (*(a.reshape(n, s) for a in out), *(a.astype(np.int64) for a in per_beam))
