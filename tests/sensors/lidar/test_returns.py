"""group_returns (sensors.lidar.returns): the per-beam kernel against a plain per-beam reference, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from lidar_returns_reference import differences, random_hits, reference_returns

from warp_rt.sensors.lidar.returns import RETURN_MODES, group_returns


@pytest.mark.parametrize("mode", RETURN_MODES)
@pytest.mark.parametrize("shape", [(2000, 7), (500, 19), (300, 2), (64, 37), (1, 7), (0, 7)])
def test_group_returns_equals_the_per_beam_reference(mode, shape):
    rng = np.random.default_rng(shape[0] * 100 + shape[1])
    r, p, inst, sem = random_hits(rng, *shape)
    got = group_returns(r, p, inst, sem, 0.4, 100.0, 1.0, mode)
    want = reference_returns(r, p, inst, sem, 0.4, 100.0, 1.0, mode)
    assert got.beam.dtype == np.int64 and got.echo.dtype == np.uint8 and got.instance_id.dtype == np.uint32
    assert len(want) == len(got) > (0 if shape[0] > 100 else -1)
    assert differences(got, want) == []  # bit for bit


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
