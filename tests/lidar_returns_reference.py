"""An independent per-beam implementation of the lidar's return grouping (sensors.lidar.returns' module docstring),
for tests/sensors/lidar/test_returns.py and tools/fuzz_stages.py (check_lidar), and random sub-ray hits that
separate its rules."""

from __future__ import annotations

import numpy as np

FIELDS = ("beam", "range_m", "power", "echo", "instance_id", "semantic_id")


def reference_returns(range_m, power, inst, sem, min_r, max_r, sep, mode) -> list:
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


def random_hits(rng, n: int, s: int) -> tuple:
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


def differences(echoes, want: list) -> list[str]:
    """The fields in which ``echoes`` (sensors.lidar.returns.Echoes) differ from reference rows, bit for bit."""
    if len(echoes) != len(want):
        return [f"{len(echoes)} echoes, the reference {len(want)}"]
    cols = list(zip(*want)) if want else [()] * len(FIELDS)
    return [name for name, col in zip(FIELDS, cols)
            if not np.array_equal(getattr(echoes, name), np.array(col, getattr(echoes, name).dtype))]
