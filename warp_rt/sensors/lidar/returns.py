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
    r = np.asarray(range_m, np.float64)
    p = np.asarray(power, np.float64)
    valid = np.isfinite(r) & (r >= min_range_m) & (r <= max_range_m) & (p > 0.0)
    if s == 1:  # one ray per beam: each hit is the beam's only echo, whatever the mode
        beam = np.nonzero(valid[:, 0])[0]
        return Echoes(beam.astype(np.int64), r[beam, 0], p[beam, 0], np.zeros(len(beam), np.uint8),
                      np.asarray(instance_id)[beam, 0], np.asarray(semantic_id)[beam, 0])
    r = np.where(valid, r, np.inf)
    order = np.argsort(r, axis=1, kind="stable")
    rs = np.take_along_axis(r, order, axis=1)
    ps = np.take_along_axis(p, order, axis=1)
    vs = np.isfinite(rs)
    ins = np.take_along_axis(np.asarray(instance_id), order, axis=1)
    sem = np.take_along_axis(np.asarray(semantic_id), order, axis=1)
    gap = np.zeros((n, s), bool)
    if s > 1:
        with np.errstate(invalid="ignore"):  # inf - inf after the last valid sub-ray: not a gap that matters
            gap[:, 1:] = (rs[:, 1:] - rs[:, :-1]) > min_separation_m
    cid = np.cumsum(gap, axis=1)  # echo index along the sorted sub-rays (valid ones come first)
    rows, cols = np.nonzero(vs)
    key = rows * s + cid[rows, cols]
    psum = np.zeros(n * s)
    prsum = np.zeros(n * s)
    np.add.at(psum, key, ps[rows, cols])
    np.add.at(prsum, key, ps[rows, cols] * rs[rows, cols])
    # ids of the strongest sub-ray of each echo
    strongest_first = np.lexsort((-ps[rows, cols], key))
    uniq, first_idx = np.unique(key[strongest_first], return_index=True)
    pick = strongest_first[first_idx]
    ids_inst = np.zeros(n * s, np.uint32)
    ids_sem = np.zeros(n * s, np.uint32)
    ids_inst[uniq] = ins[rows[pick], cols[pick]]
    ids_sem[uniq] = sem[rows[pick], cols[pick]]
    psum = psum.reshape(n, s)
    exists = psum > 0.0
    count = exists.sum(axis=1)
    has = count > 0
    beams = np.arange(n)
    if mode == "first":
        chosen = [(has, np.zeros(n, np.int64))]
    elif mode == "last":
        chosen = [(has, np.maximum(count - 1, 0))]
    else:
        strongest = np.argmax(psum, axis=1)
        if mode == "strongest":
            chosen = [(has, strongest)]
        else:
            last = np.maximum(count - 1, 0)
            masked = psum.copy()
            masked[beams, strongest] = -1.0
            second = np.argmax(masked, axis=1)
            other = np.where(last != strongest, last, second)
            other_ok = has & (count > 1)
            chosen = [(has, strongest), (other_ok, other)]
    parts_beam, parts_echo = [], []
    for ok, echo in chosen:
        parts_beam.append(beams[ok])
        parts_echo.append(echo[ok])
    beam = np.concatenate(parts_beam)
    echo = np.concatenate(parts_echo)
    order = np.lexsort((echo, beam))
    beam, echo = beam[order], echo[order]
    k = beam * s + echo
    pw = psum.reshape(-1)[k]
    return Echoes(beam.astype(np.int64), prsum[k] / pw, pw, echo.astype(np.uint8), ids_inst[k], ids_sem[k])
