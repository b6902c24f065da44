"""Column packets of a lidar without divergence (sensors.lidar.kernels: four consecutive beams of one ray each
through the scene query's packet_closest, a thread per four beams): every output the one-beam-a-thread kernel's,
bit for bit, for one scene and for interleaved envs, with beam counts that leave a partial group of four."""

from __future__ import annotations

import numpy as np
import pytest

from scene_builders import make_scene
from stability.helpers import box_prototype, uv_sphere_prototype
from warp_rt.sensors.lidar.kernels import make_lidar_kernel as REAL_KERNEL

OUTPUTS = ("range", "power", "instance_id", "semantic_id")


def _scene():
    """A sphere of 1,152 triangles, a subdivided box and a 12-triangle box, placed 9 times (moved, rotated, scaled)."""
    protos = (uv_sphere_prototype(1.0, segments=48, rings=24), box_prototype((-1.0, -0.7, -0.3), (1.3, 0.9, 2.1),
                                                                             subdivisions=4),
              box_prototype((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0), subdivisions=1))
    rng = np.random.default_rng(7)
    placements = []
    for k in range(9):
        q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        m = np.eye(4)
        m[:3, :3] = q * rng.uniform(0.4, 1.2, 3)
        m[:3, 3] = rng.uniform(-5, 5, 2).tolist() + [rng.uniform(-1, 1)]
        placements.append((k % 3, m))
    return make_scene(prototypes=protos, placements=placements), placements


def _beams(n_columns: int, channels: int, origin, rng) -> tuple[np.ndarray, np.ndarray]:
    """A spinning lidar's beams in the order of sensors.lidar.patterns (ring by ring: one channel's columns
    consecutive, 2 degrees between channels), then a third as many aimed at random directions (incoherent groups:
    one beam at a time)."""
    az = np.tile(np.linspace(0.0, 2 * np.pi, n_columns, endpoint=False), channels)
    el = np.repeat(np.radians(np.linspace(-15.0, 15.0, channels)), n_columns)
    d = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], 1)
    d = np.concatenate([d, rng.normal(size=(len(d) // 3, 3))])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.broadcast_to(np.asarray(origin, np.float64), d.shape).copy(), d


def _trace(devs, o, d, monkeypatch, packets: bool):
    import warp_rt.sensors.lidar.kernels as lk

    flags = []
    monkeypatch.setattr(lk, "PACKETS", packets)
    monkeypatch.setattr(lk, "make_lidar_kernel", lambda f: flags.append(f.packets) or REAL_KERNEL(f))
    out = lk.trace_beams(devs, o.astype(np.float32), d.astype(np.float32), np.tile([0.0, 0.0, 1.0], (len(o), 1)),
                         None, 1.0e4, 1.0, np.full(1, -1.0), 0.0, lk.LidarFeatures(), threads=2)
    return out, flags


@pytest.mark.parametrize("flat", [True, False])
def test_column_packets_equal_one_beam_a_thread(monkeypatch, flat):
    """One scene: a flattened mesh (its wide BVH) or the two-level traversal (every prototype's own wide BVH);
    a spinning lidar's 1,801 columns (0.2 degrees apart) of 4 channels and a third as many incoherent beams, cut
    to 4k + 2 in all: the last group of four holds two."""
    import warp_rt.rendering.accel.wide_bvh as wb
    from warp_rt.rendering.device_scene import build_device_scene

    if not wb.WIDE_BVH:
        pytest.skip("WARP_RT_WIDE_BVH=0")
    monkeypatch.setattr(wb, "WIDE_OBJECT_MIN_TRIANGLES", 1)
    scene, _ = _scene()
    dev = build_device_scene(scene, "cpu", flat=flat)
    o, d = _beams(1801, 4, (0.3, -0.2, 0.1), np.random.default_rng(3))
    o, d = o[: len(o) - len(o) % 4 - 2], d[: len(d) - len(d) % 4 - 2]
    assert len(o) % 4 == 2
    packed, flags = _trace(dev, o, d, monkeypatch, True)
    single, flags_single = _trace(dev, o, d, monkeypatch, False)
    assert flags == [True] and flags_single == [False]
    hit = np.isfinite(single["range"])
    assert 0.3 < hit.mean() < 0.99 and len(np.unique(single["instance_id"][hit])) >= 5
    for name in OUTPUTS:
        assert packed[name].tobytes() == single[name].tobytes(), name


def test_column_packets_of_interleaved_envs(monkeypatch):
    """Three envs (warp_rt.live's layout: beam b of env e at row b * 3 + e), each its own placements, 4k + 1 beams
    per env: every env's block of outputs equals one beam a thread's, and env 1's equals its scan alone."""
    import warp_rt.rendering.accel.wide_bvh as wb
    from warp_rt.rendering.device_scene import build_device_scene

    if not wb.WIDE_BVH:
        pytest.skip("WARP_RT_WIDE_BVH=0")
    monkeypatch.setattr(wb, "WIDE_OBJECT_MIN_TRIANGLES", 1)
    scene, placements = _scene()
    devs = []
    for e in range(3):
        shift = np.eye(4)
        shift[:3, 3] = (0.4 * e, -0.3 * e, 0.0)
        moved = make_scene(prototypes=scene.prototypes, placements=[(p, shift @ m) for p, m in placements])
        devs.append(build_device_scene(moved, "cpu", flat=False))
    o, d = _beams(901, 2, (0.0, 0.0, 0.2), np.random.default_rng(5))
    o, d = o[: len(o) - len(o) % 4 + 1 - 4], d[: len(d) - len(d) % 4 + 1 - 4]
    per_env = len(o)
    assert per_env % 4 == 1
    oi, di = np.repeat(o, 3, axis=0), np.repeat(d, 3, axis=0)  # row b * 3 + e
    packed, _ = _trace(devs, oi, di, monkeypatch, True)
    single, _ = _trace(devs, oi, di, monkeypatch, False)
    alone, _ = _trace(devs[1], o, d, monkeypatch, True)
    for name in OUTPUTS:
        assert packed[name].tobytes() == single[name].tobytes(), name
        assert packed[name][per_env:2 * per_env].tobytes() == alone[name].tobytes(), name
    assert not np.array_equal(packed["range"][:per_env], packed["range"][per_env:2 * per_env])  # the envs differ


@pytest.mark.parametrize("offset", [0.0, 1.0e4])
def test_column_packets_through_shared_vertices_and_edges(monkeypatch, offset):
    """Hard cases: consecutive beams aimed exactly at a triangulated grid's shared vertices and edge midpoints
    (ties between neighbouring triangles), near and 1e4 from the origin: one beam a thread's outputs."""
    from warp_rt.core.scene import MeshPrototype
    from warp_rt.rendering.device_scene import build_device_scene

    n = 24
    xs = np.linspace(-3.0, 3.0, n + 1)
    gx, gy = np.meshgrid(xs, xs)
    pts = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], 1) + offset
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    tris = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    proto = MeshPrototype("/Grid", pts.astype(np.float32), tris.astype(np.int32), None,
                          np.zeros(len(tris), np.int32), False)
    dev = build_device_scene(make_scene(prototypes=[proto], placements=[(0, np.eye(4))]), "cpu")
    eye = np.array([offset + 0.1, offset - 0.2, 30.0])  # neighbouring aims ~0.5 degrees apart: packets
    mids = (pts[a] + pts[b]) / 2.0
    aims = np.concatenate([pts, mids, (pts[a] + pts[c]) / 2.0])  # vertices, edges, diagonals (row by row)
    d = aims - eye
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.broadcast_to(eye, d.shape).copy()
    packed, flags = _trace(dev, o, d, monkeypatch, True)
    single, _ = _trace(dev, o, d, monkeypatch, False)
    assert flags == [True]
    inner = np.all(np.abs(aims[:, :2] - offset) < 2.999, axis=1)  # the grid's outer edges may be missed
    assert np.isfinite(single["range"][inner]).all()  # watertight: no interior vertex or edge lets a beam through
    for name in OUTPUTS:
        assert packed[name].tobytes() == single[name].tobytes(), name
