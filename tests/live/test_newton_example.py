"""examples/newton_falling_boxes.py: Newton physics drives the live scene; the sensors see the boxes fall."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("newton")

ROOT = Path(__file__).resolve().parents[2]


def test_falling_boxes_few_steps_on_cpu(tmp_path):
    spec = importlib.util.spec_from_file_location("falling", ROOT / "examples" / "newton_falling_boxes.py")
    ex = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ex)
    out = tmp_path / "boxes.npz"
    r = ex.run(steps=4, out=str(out), substeps=4, fps=10.0, threads=2)
    z = r["body_q"][:, :, 2]
    assert np.all(z[-1] < z[0])  # falling under gravity
    # free fall over the first frame, 4 substeps of dt = 0.025 s of symplectic Euler: z0 - g dt^2 n (n + 1) / 2
    start = np.array([s[2] for s in ex.STARTS])
    np.testing.assert_allclose(z[0], start - 9.81 * 0.025**2 * 4 * 5 / 2, atol=2e-4)
    # the lidar sees each box where Newton has it: points with the box's instance id lie within its extent
    live_ids = {}
    cloud = r["clouds"][-1]
    import warp_rt

    scene = warp_rt.load_stage(str(next(Path(p) for p in [ex.write_stage(tmp_path / "s.usda")])))
    for iid, (path, _) in scene.instance_paths.items():
        live_ids[path] = iid
    seen = 0
    for i in range(len(ex.STARTS)):
        pts = cloud[cloud["instance_id"] == live_ids[f"/World/Box{i}"]]
        if len(pts) == 0:
            continue
        seen += 1
        xyz = np.stack([pts["x"], pts["y"], pts["z"] + 0.8], -1)  # sensor at z = 0.8, unrotated
        centre = r["body_q"][-1, i, :3]
        assert np.abs(xyz - centre).max() <= np.sqrt(3) * ex.HALF + 1e-3
    assert seen >= 2
    d = r["depth"][-1]
    assert d.shape == (120, 160) and np.isfinite(d).all() and (d > 0).mean() > 0.5
    with np.load(out) as f:
        assert f["depth"].shape == (4, 120, 160) and "cloud_0003" in f
