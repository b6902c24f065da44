"""The camera kernel's 2x2 pixel tiles (integrators.shell.packet_tiles): a tile's four first-sample rays traced as
one packet through the wide BVH give the image, beauty and every AOV, of one pixel per thread, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from scene_builders import camera, make_scene, point_light, translate

from warp_rt.core.scene import Material, MeshPrototype
from warp_rt.core.settings import RenderSettings
from warp_rt.rendering.accel.device import wide_packet
from warp_rt.rendering.integrators import shell
from warp_rt.rendering.renderer import render

#: Odd sides: the last tile column and row stick out of the image.
WIDTH, HEIGHT = 33, 27
#: Focal lengths [mm] on a 20.955 mm aperture: 50 gives 0.7 degree pixels (every tile coherent, traced as a
#: packet); 18 gives a 60 degree view whose 2 degree central pixels make tiles that fail wide_packet.coherent
#: (2.6 degrees: traced pixel by pixel) while its outer ones, seen obliquely, pass.
NARROW_FOCAL, WIDE_FOCAL = 50.0, 18.0


def _bumpy_sheet(n: int = 41) -> tuple[np.ndarray, np.ndarray]:
    """A bumpy grid of 2 (n-1)^2 triangles over [-1.3, 1.1]^2 (off-centre: no pixel ray runs exactly along an edge
    by symmetry)."""
    x, y = np.meshgrid(np.linspace(-1.3, 1.1, n), np.linspace(-1.2, 1.25, n))
    z = 0.15 * np.sin(3.1 * x) * np.cos(2.3 * y)
    pts = np.stack([x.ravel(), y.ravel(), z.ravel()], -1).astype(np.float32)
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    return pts, np.concatenate([np.stack([a, b, c], -1), np.stack([b, d, c], -1)]).astype(np.int32)


def _scene(focal: float, copies: int = 1, shapes=()):
    """The sheet (``copies`` side by side: 2 or more take the flat-mesh fast path), turned and moved off the origin
    (the single-mesh path traces in the mesh's frame), seen from 6.5 units with focal length ``focal``."""
    pts, tris = _bumpy_sheet()
    proto = MeshPrototype("/Sheet", pts, tris, None, np.zeros(len(tris), np.int32), True)
    turn = np.eye(4)
    turn[:3, :3] = [[0.96, -0.28, 0.0], [0.28, 0.96, 0.0], [0.0, 0.0, 1.0]]
    placements = [(0, translate(0.2 + 2.5 * k, -0.1, 0.3) @ turn) for k in range(copies)]
    return make_scene([proto], placements, shapes=shapes, materials=(Material(diffuse_color=(0.6, 0.5, 0.4)),),
                      lights=(point_light((1.0, 2.0, 4.0)),),
                      cameras=(camera(eye=(0.3, 0.2, 6.8), target=(0.2, -0.1, 0.3), focal=focal),))


def _pixel_dirs(focal: float) -> np.ndarray:
    """Camera-space directions through the pixel centres, shape (HEIGHT, WIDTH, 3), unit (square aperture of
    20.955 mm scaled to the image's aspect, as scene_builders.camera and the renderer's fit)."""
    h_ap = 20.955
    v_ap = h_ap * HEIGHT / WIDTH
    px = ((np.arange(WIDTH) + 0.5) / WIDTH - 0.5) * h_ap
    py = (0.5 - (np.arange(HEIGHT) + 0.5) / HEIGHT) * v_ap
    d = np.stack(np.broadcast_arrays(px[None, :], py[:, None], -focal), -1).astype(np.float64)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _coherent_tiles(focal: float) -> float:
    """The fraction of the image's whole 2x2 tiles whose directions pass wide_packet.coherent's angle test."""
    d = _pixel_dirs(focal)[: HEIGHT // 2 * 2, : WIDTH // 2 * 2]
    t = d.reshape(HEIGHT // 2, 2, WIDTH // 2, 2, 3).transpose(0, 2, 1, 3, 4).reshape(-1, 4, 3)
    return float(np.mean(np.einsum("tkc,tc->tk", t, t[:, 0]).min(1) >= wide_packet.PACKET_COS))


def _render(scene, monkeypatch, tiles: bool, threads: int = 1, spp: int = 1):
    monkeypatch.setattr(shell, "PACKET_TILES", tiles)
    return render(scene, RenderSettings(width=WIDTH, height=HEIGHT, spp=spp, integrator="raycast", seed=5,
                                        threads=threads))


def _assert_same(a, b) -> None:
    np.testing.assert_array_equal(np.asarray(a.beauty).view(np.uint32), np.asarray(b.beauty).view(np.uint32))
    assert sorted(a.aovs) == sorted(b.aovs)
    for name in a.aovs:
        x, y = np.asarray(a.aovs[name]), np.asarray(b.aovs[name])
        if x.dtype.kind == "f":  # to the bit (inf on a miss included)
            x, y = x.view(np.uint32), y.view(np.uint32)
        np.testing.assert_array_equal(x, y, err_msg=name)


@pytest.mark.parametrize("copies", [1, 2])
def test_packet_tiles_equal_one_pixel_per_thread(copies, monkeypatch):
    """Odd sides (tiles across the right and bottom edges), a coherent camera: beauty, distances, normals,
    position, albedo and ids as the one-pixel-per-thread kernel's, bit for bit; the sheet fills most of the
    image, and both hit and miss pixels occur."""
    assert _coherent_tiles(NARROW_FOCAL) == 1.0  # every tile goes through the packet traversal
    scene = _scene(NARROW_FOCAL, copies)
    tiled = _render(scene, monkeypatch, True)
    single = _render(scene, monkeypatch, False)
    depth = np.asarray(single.aovs["distance_to_camera"])
    assert 0.3 < np.isfinite(depth).mean() < 1.0
    _assert_same(tiled, single)
    hit = np.isfinite(depth)
    assert (np.asarray(tiled.aovs["instance_id"])[hit] > 0).all()  # ids 1.. of the sheets, 0 on a miss


def test_packet_tiles_wide_view_mixes_packets_and_single_rays(monkeypatch):
    """A 60-degree view: about half its tiles are coherent (packets), the central ones are not (pixel by pixel);
    the image is the one-pixel-per-thread one's either way."""
    share = _coherent_tiles(WIDE_FOCAL)
    assert 0.3 < share < 0.7
    scene = _scene(WIDE_FOCAL)
    _assert_same(_render(scene, monkeypatch, True), _render(scene, monkeypatch, False))


def test_packet_tiles_same_image_for_any_thread_count_and_samples(monkeypatch):
    """Two threads (the pool's row ranges over tile rows) and four jittered samples (the packet traces the first,
    the rest go one ray at a time): the one-thread, one-pixel-per-thread image."""
    scene = _scene(NARROW_FOCAL)
    _assert_same(_render(scene, monkeypatch, True, threads=2, spp=4), _render(scene, monkeypatch, False, spp=4))


def test_packet_tiles_only_for_one_wide_bvh_on_the_cpu():
    """The host check: a scene of one wide BVH on the CPU (whole image); not a band of rendering.tiles."""
    from warp_rt.rendering.device_scene import device_scene_for

    dev = device_scene_for(_scene(NARROW_FOCAL), "cpu")
    assert dev.data.geom.single_mesh == 1 and dev.data.geom.wide_on == 1
    assert shell.packet_tiles([dev], "cpu", 0)
    assert not shell.packet_tiles([dev], "cpu", 8)  # a band
    assert not shell.packet_tiles([dev], "cuda:0", 0)


def _top_level_scene():
    """Two sheets and an analytic sphere (no flat mesh: the batch upload keeps the top level, as warp_rt.live's),
    the sheets' prototype with a wide BVH of its own (its 3,200 triangles)."""
    from warp_rt.core.scene import ShapeKind

    return _scene(NARROW_FOCAL, copies=2, shapes=((ShapeKind.SPHERE, translate(1.4, 0.4, 0.6), (0.45,), 0),))


def test_packet_tiles_through_the_top_level_equal_one_pixel_per_thread(monkeypatch):
    """The tiles of a two-level scene (query.packet_closest: the top level walked once per tile, the sheets traced
    as packets, the sphere ray by ray): beauty and every AOV as one pixel per thread's, bit for bit, the sheets
    and the sphere all in view; the host check takes it, and leaves it with no wide BVH or with cut-outs."""
    import warp as wp

    from warp_rt.rendering.device_scene import build_device_scene

    scene = _top_level_scene()
    dev = build_device_scene(scene, "cpu")
    g = dev.data.geom
    assert g.flat_mesh == 0 and g.single_mesh == 0 and g.proto_wide_on.numpy().tolist() == [1]
    assert shell.packet_tiles([dev], "cpu", 0)
    on = g.proto_wide_on
    g.proto_wide_on = wp.zeros_like(on)
    assert not shell.packet_tiles([dev], "cpu", 0)  # no wide BVH: packets would not pay
    g.proto_wide_on = on
    dev.data.tex.alpha_cutouts = 1
    assert not shell.packet_tiles([dev], "cpu", 0)  # cut-outs: the per-ray path
    tiled = _render(scene, monkeypatch, True)
    single = _render(scene, monkeypatch, False)
    _assert_same(tiled, single)
    ids = np.asarray(single.aovs["instance_id"])
    assert set(np.unique(ids).tolist()) >= {0, 1, 2, 3}  # a miss, both sheets and the sphere
