"""group_returns (sensors.lidar.returns): the per-beam kernel against a plain per-beam reference, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from warp_rt.sensors.lidar.returns import RETURN_MODES, group_returns


def reference(range_m, power, inst, sem, min_r, max_r, sep, mode):
    """The module docstring's rules, one beam at a time in Python floats (float64): the valid sub-rays sorted by
    range (stable), cut where the gap exceeds ``sep``, each echo's power and power x range summed in that order,
    its ids those of its first most powerful sub-ray; then the mode's echoes, in (beam, echo) order."""
    rows = []
    for b in range(range_m.shape[0]):
        subs = [(float(range_m[b, j]), float(power[b, j]), int(inst[b, j]), int(sem[b, j]))
                for j in range(range_m.shape[1])]
        subs = [x for x in subs if np.isfinite(x[0]) and min_r <= x[0] <= max_r and x[1] > 0.0]
        subs.sort(key=lambda x: x[0])  # stable
        echoes = []
        for q, (r, p, i, s) in enumerate(subs):
            if q == 0 or r - subs[q - 1][0] > sep:
                echoes.append([0.0, 0.0, 0.0, 0, 0])  # power sum, power x range sum, best power, ids
            e = echoes[-1]
            e[0] += p
            e[1] += p * r
            if p > e[2]:
                e[2], e[3], e[4] = p, i, s
        if not echoes:
            continue
        power_sums = [e[0] for e in echoes]
        strongest = int(np.argmax(power_sums))
        if mode == "first":
            picks = [0]
        elif mode == "last":
            picks = [len(echoes) - 1]
        elif mode == "strongest":
            picks = [strongest]
        else:
            picks = [strongest]
            if len(echoes) > 1:
                last = len(echoes) - 1
                if last != strongest:
                    picks.append(last)
                else:
                    masked = list(power_sums)
                    masked[strongest] = -1.0
                    picks.append(int(np.argmax(masked)))
        for k in sorted(picks):
            e = echoes[k]
            rows.append((b, e[1] / e[0], e[0], k, e[3], e[4]))
    return rows


def _hits(rng, n, s):
    """[n, s] sub-ray hits with what separates the rules: misses, out-of-range and zero-power sub-rays, NaN,
    equal ranges (the stable order), equal powers (the first strongest), gaps near the separation."""
    base = rng.uniform(0.0, 130.0, n)
    spread = np.where(rng.random(n) < 0.5, rng.uniform(0.0, 3.0, n), 0.0)
    r = (base[:, None] + spread[:, None] * rng.standard_normal((n, s))).astype(np.float32)
    r[rng.random((n, s)) < 0.2] = np.inf
    r[rng.random((n, s)) < 0.02] = np.nan
    p = rng.random((n, s)).astype(np.float32)
    p[rng.random((n, s)) < 0.1] = 0.0
    if s > 3:
        r[::3, 2] = r[::3, 1]
        p[::2, 3] = p[::2, 1]
        r[1::4, 3] = r[1::4, 2] + np.float32(1.0)  # a gap of about the separation (1 m)
    inst = rng.integers(0, 50, (n, s)).astype(np.uint32)
    return r, p, inst, (inst * 7 + 3).astype(np.uint32)


@pytest.mark.parametrize("mode", RETURN_MODES)
@pytest.mark.parametrize("shape", [(2000, 7), (500, 19), (300, 2), (64, 37), (1, 7), (0, 7)])
def test_group_returns_equals_the_per_beam_reference(mode, shape):
    rng = np.random.default_rng(shape[0] * 100 + shape[1])
    r, p, inst, sem = _hits(rng, *shape)
    got = group_returns(r, p, inst, sem, 0.4, 100.0, 1.0, mode)
    want = reference(r, p, inst, sem, 0.4, 100.0, 1.0, mode)
    assert len(got) == len(want)
    assert got.beam.dtype == np.int64 and got.echo.dtype == np.uint8 and got.instance_id.dtype == np.uint32
    for name, col in zip(("beam", "range_m", "power", "echo", "instance_id", "semantic_id"), zip(*want) if want
                         else [()] * 6):
        assert np.array_equal(getattr(got, name), np.array(col, getattr(got, name).dtype)), name  # bit for bit


def test_one_flat_surface_is_one_echo_at_the_power_weighted_range():
    """Seven sub-rays within the separation: one echo, power their sum, range sum(p r) / sum(p), ids of the
    strongest (the first of two equal ones)."""
    r = np.array([[10.0, 10.2, 9.9, 10.1, 10.0, 9.8, 10.3]], np.float32)
    p = np.array([[0.1, 0.3, 0.2, 0.3, 0.05, 0.02, 0.03]], np.float32)
    inst = np.arange(7, dtype=np.uint32)[None] + 1
    e = group_returns(r, p, inst, inst, 0.4, 100.0, 1.0, "dual")
    assert len(e) == 1 and e.echo[0] == 0
    p64, r64 = p[0].astype(np.float64), r[0].astype(np.float64)
    order = np.argsort(r64, kind="stable")
    assert e.power[0] == pytest.approx(p64.sum(), rel=1e-15)
    assert e.range_m[0] == pytest.approx((p64[order] * r64[order]).sum() / p64.sum(), rel=1e-15)
    # sub-rays 1 (10.2 m) and 3 (10.1 m) tie at 0.3: the first in range order, sub-ray 3 (instance 4), wins
    assert e.instance_id[0] == 4
