"""The raycast render's lean frame: the primary hit resolved once per pixel for the shading and the AOVs
(shell.SHARED_RESOLVE), a film that is not zeroed (the first pass writes every pixel of every buffer), and the Film
taking the render's own buffers (no copies).  Each is checked against the path it replaced, bit for bit."""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import pytest
from scene_builders import SPHERE, camera, make_scene, point_light, quad_prototype, translate

from warp_rt.core.scene import Material
from warp_rt.core.settings import AOV_CHANNELS, RenderSettings
from warp_rt.rendering.film import upload
from warp_rt.rendering.integrators import shell
from warp_rt.rendering.renderer import render

WIDTH, HEIGHT = 29, 23  # odd sides: tiles across the right and bottom edges
#: Every AOV, the opt-in ones too (occlusion is written on misses as 1, variance is the host's).
EVERY_AOV = tuple(AOV_CHANNELS)
EYE = np.array([0.3, 0.2, 6.0])


def _scene(sphere: bool):
    """Two quads of two materials (one emissive, one with occlusion 0.25) tilted before a point light, covering about
    half the image (the rest misses); with ``sphere`` an analytic sphere too (the one-pixel kernel: no packet path),
    else meshes only (the 2x2-tile kernel)."""
    materials = (Material(diffuse_color=(0.6, 0.5, 0.4), occlusion=0.25),
                 Material(diffuse_color=(0.2, 0.7, 0.3), emissive_color=(0.5, 0.1, 0.0)))
    tilt = np.eye(4)
    tilt[:3, :3] = [[0.96, 0.0, -0.28], [0.0, 1.0, 0.0], [0.28, 0.0, 0.96]]
    protos = [quad_prototype(1.8, 0, "/A"), quad_prototype(1.3, 1, "/B", double_sided=True)]
    shapes = [(SPHERE, translate(0.9, 0.8, -0.5), (0.45,), 1)] if sphere else []
    return make_scene(protos, [(0, translate(-0.55, -0.2, 0.0) @ tilt), (1, translate(0.7, -0.3, 0.4))],
                      shapes=shapes, materials=materials, lights=(point_light((1.0, 2.0, 4.0)),),
                      cameras=(camera(eye=tuple(EYE), target=(0.1, 0.0, 0.0), focal=50.0),),
                      labels=("", "a", "b"), semantic_of_object=[1, 2, 1])


def _settings(integrator: str = "raycast", spp: int = 1) -> RenderSettings:
    return RenderSettings(width=WIDTH, height=HEIGHT, spp=spp, integrator=integrator, seed=7, aovs=EVERY_AOV)


def _bits(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    return a.view(np.uint32) if a.dtype == np.float32 else a


def _assert_same(a, b) -> None:
    np.testing.assert_array_equal(_bits(a.beauty), _bits(b.beauty))
    assert sorted(a.aovs) == sorted(b.aovs)
    for name in a.aovs:
        np.testing.assert_array_equal(_bits(a.aovs[name]), _bits(b.aovs[name]), err_msg=name)


def _render_shared(scene, settings, monkeypatch, shared: bool):
    """The render with kernels built with SHARED_RESOLVE ``shared`` (a fresh kernel cache: the flag is read when a
    kernel is built)."""
    monkeypatch.setattr(shell, "SHARED_RESOLVE", shared)
    monkeypatch.setattr(shell, "_KERNELS", OrderedDict())
    return render(scene, settings)


@pytest.mark.parametrize("sphere", [False, True], ids=["tiles", "one-pixel"])
def test_one_resolve_is_the_two_resolves_image(sphere, monkeypatch):
    """raycast at 1 spp (its one sample is the AOVs' pixel-centre ray): with the hit resolved once for the shading
    and the AOVs, the beauty and every AOV are those of the kernel that resolves it twice, bit for bit, through the
    2x2-tile kernel and the one-pixel kernel.  The AOVs also hold what they mean: distance_to_camera is
    |position - eye| (numpy), hits carry their instance and semantic ids, albedo and occlusion their material's,
    and misses inf, occlusion 1 and zeros."""
    scene = _scene(sphere)
    once = _render_shared(scene, _settings(), monkeypatch, True)
    twice = _render_shared(scene, _settings(), monkeypatch, False)
    _assert_same(once, twice)
    depth = np.asarray(once.aovs["distance_to_camera"])
    hit = np.isfinite(depth)
    assert 0.25 < hit.mean() < 0.85
    np.testing.assert_allclose(depth[hit], np.linalg.norm(once.aovs["position"][hit] - EYE, axis=-1), rtol=2e-6)
    ids = np.asarray(once.aovs["instance_id"])
    assert set(np.unique(ids[hit])) == ({1, 2, 3} if sphere else {1, 2})
    albedo, occlusion = np.asarray(once.aovs["albedo"]), np.asarray(once.aovs["occlusion"])
    a = hit & (ids == 1)
    np.testing.assert_array_equal(albedo[a], np.broadcast_to(np.float32([0.6, 0.5, 0.4]), albedo[a].shape))
    assert (occlusion[a] == np.float32(0.25)).all() and (occlusion[hit & (ids == 2)] == 1.0).all()
    assert (occlusion[~hit] == 1.0).all() and (np.asarray(once.beauty)[~hit, 3] == 0.0).all()
    for name in ("normals", "albedo", "position", "instance_id", "semantic_id"):
        assert (np.asarray(once.aovs[name])[~hit] == 0).all(), name
    assert (np.asarray(once.aovs["semantic_id"])[hit & (ids == 2)] == 2).all()
    assert (np.asarray(once.beauty)[hit, :3].sum(-1) > 0.0).all()  # lit or emissive


def _garbage_film(monkeypatch):
    """allocate_film returning films whose every full-size buffer holds garbage (NaN bits, 0xFF.. ids): what an
    uninitialised film may hold, or a film reused from another frame."""
    real = upload.allocate_film

    def allocate(width, height, *args, **kw):
        buf = real(width, height, *args, **kw)
        for name in ("beauty", *upload._DTYPES, *upload._GUIDES):
            arr = getattr(buf, name)
            if arr.shape == (height, width):
                arr.numpy().view(np.uint8)[...] = 0xFF  # 0xFFFFFFFF: a NaN as float, the largest uint32
        return buf

    monkeypatch.setattr(upload, "allocate_film", allocate)


@pytest.mark.parametrize(("integrator", "spp"), [("raycast", 1), ("raycast", 3), ("path", 2)])
def test_unzeroed_film_gives_the_zeroed_films_image(integrator, spp, monkeypatch):
    """The renderer does not zero its film: the pass of sample 0 writes the sums and every enabled AOV's pixel
    (misses included) instead of adding to them.  A film full of garbage gives the zeroed film's image, beauty and
    every AOV, bit for bit: at 1 spp (the AOVs from the shading's hit), 3 spp (a second pass adds to the first;
    the AOVs from the pixel-centre ray) and for the path integrator (jittered: its own AOV ray)."""
    scene = _scene(False)
    settings = _settings(integrator, spp)
    zeroed = render(scene, settings)
    _garbage_film(monkeypatch)
    dirty = render(scene, settings)
    _assert_same(dirty, zeroed)
    assert np.isfinite(np.asarray(dirty.beauty)).all()
    assert not np.isfinite(np.asarray(dirty.aovs["distance_to_camera"])).all()  # misses: inf, not garbage NaN


def test_film_arrays_are_the_renders_own():
    """The Film's arrays are the render's buffers, not copies: C-contiguous numpy arrays of the documented dtypes and
    shapes, shared with no other render's (a second render leaves the first Film as it was)."""
    scene = _scene(False)
    first = render(scene, _settings())
    kept = {"beauty": np.array(first.beauty), **{k: np.array(v) for k, v in first.aovs.items()}}
    second = render(scene, _settings().replace(seed=8, spp=2))
    arrays = {"beauty": first.beauty, **first.aovs}
    for name, arr in arrays.items():
        assert arr.flags.c_contiguous and arr.flags.writeable, name
        assert arr.shape[:2] == (HEIGHT, WIDTH), name
        dtype = np.float32 if name == "beauty" else np.dtype(AOV_CHANNELS[name][1])
        assert arr.dtype == dtype, name
        other = second.beauty if name == "beauty" else second.aovs[name]
        assert not np.shares_memory(arr, other), name
        np.testing.assert_array_equal(_bits(arr), _bits(kept[name]), err_msg=name)
    assert not np.array_equal(first.beauty, second.beauty)  # the second render is another image
