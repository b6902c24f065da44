"""The renderer's film memory pool (film.upload.empty_host): a dropped Film's buffers are written by the next render of
their size, which gives the fresh film's image bit for bit; memory a Film or any view of it still holds is never
reused; the pool keeps at most FILM_POOL_BYTES."""

from __future__ import annotations

import gc
import threading

import numpy as np
import pytest
from scene_builders import camera, make_scene, point_light, quad_prototype, translate

from warp_rt.core.scene import Material
from warp_rt.core.settings import AOV_NAMES, RenderSettings
from warp_rt.rendering.film import upload
from warp_rt.rendering.renderer import render

WIDTH, HEIGHT = 33, 21
SETTINGS = RenderSettings(width=WIDTH, height=HEIGHT, spp=1, integrator="raycast", seed=5, aovs=AOV_NAMES)


def _scene(x: float = 0.0):
    """Two quads (one emissive) before a point light, the camera moved by ``x`` (another image)."""
    materials = (Material(diffuse_color=(0.6, 0.5, 0.4)), Material(diffuse_color=(0.2, 0.7, 0.3),
                                                                   emissive_color=(0.5, 0.1, 0.0)))
    protos = [quad_prototype(1.8, 0, "/A"), quad_prototype(1.3, 1, "/B", double_sided=True)]
    return make_scene(protos, [(0, translate(-0.5, -0.2, 0.0)), (1, translate(0.7, -0.3, 0.4))], materials=materials,
                      lights=(point_light((1.0, 2.0, 4.0)),),
                      cameras=(camera(eye=(0.3 + x, 0.2, 6.0), target=(0.1 + x, 0.0, 0.0), focal=50.0),),
                      labels=("", "a", "b"), semantic_of_object=[1, 2])


def _arrays(film) -> dict[str, np.ndarray]:
    return {"beauty": film.beauty, **film.aovs}


def _address(a: np.ndarray) -> int:
    return a.__array_interface__["data"][0]


def _bits(a: np.ndarray) -> np.ndarray:
    return a.view(np.uint32) if a.dtype == np.float32 else a


@pytest.fixture
def pooled(monkeypatch):
    """Every full-size buffer pooled (the tests' images are small), an empty pool before and after."""
    monkeypatch.setattr(upload, "FILM_POOL_MIN_BYTES", 0)
    upload.clear_film_pool()
    yield
    upload.clear_film_pool()


def test_dropped_film_memory_is_reused_and_gives_the_fresh_image(pooled, monkeypatch):
    """Another image rendered, its arrays filled with garbage (NaN bits, 0xFFFFFFFF ids) and dropped: the next
    render writes into that memory (the same addresses) and its beauty and every AOV are the pool-less render's bit
    for bit."""
    monkeypatch.setattr(upload, "FILM_POOL_BYTES", 0)
    fresh = {k: np.array(v) for k, v in _arrays(render(_scene(), SETTINGS)).items()}
    assert upload._POOL.pooled_bytes == 0  # pool off: nothing kept
    monkeypatch.setattr(upload, "FILM_POOL_BYTES", 1 << 30)
    other = render(_scene(0.4), SETTINGS)
    before = {k: _address(v) for k, v in _arrays(other).items()}
    for v in _arrays(other).values():
        v.view(np.uint8)[...] = 0xFF
    del other, v
    gc.collect()
    assert upload._POOL.pooled_bytes > 0
    again = render(_scene(), SETTINGS)
    got = _arrays(again)
    assert {_address(v) for v in got.values()} & set(before.values())  # the dropped film's memory, reused
    assert sorted(got) == sorted(fresh)
    for name, arr in got.items():
        np.testing.assert_array_equal(_bits(arr), _bits(fresh[name]), err_msg=name)
    hit = np.isfinite(got["distance_to_camera"])
    assert 0.2 < hit.mean() < 0.9  # hits and misses (inf, zeros) both written over the garbage


def test_held_memory_is_never_reused(pooled):
    """A kept Film, or one array of a dropped Film (a numpy view: its base holds the buffer), keeps its memory: the
    next renders write elsewhere and leave it as it was."""
    first = render(_scene(0.3), SETTINGS)
    depth = first.aovs["distance_to_camera"]
    kept_depth = np.array(depth)
    del first
    gc.collect()
    second = render(_scene(), SETTINGS)
    kept = {k: np.array(v) for k, v in _arrays(second).items()}
    third = render(_scene(0.6), SETTINGS.replace(seed=9))
    for name, arr in _arrays(third).items():
        assert not np.shares_memory(arr, depth), name
        assert not np.shares_memory(arr, _arrays(second)[name]), name
    np.testing.assert_array_equal(_bits(depth), _bits(kept_depth))
    for name, arr in _arrays(second).items():
        np.testing.assert_array_equal(_bits(arr), _bits(kept[name]), err_msg=name)


def test_pool_keeps_at_most_its_bytes(pooled, monkeypatch):
    """Released blocks beyond FILM_POOL_BYTES are freed, not kept; clear_film_pool empties it."""
    one = WIDTH * HEIGHT * 4  # a float buffer's bytes
    monkeypatch.setattr(upload, "FILM_POOL_BYTES", 3 * one)
    blocks = [upload.empty_host((HEIGHT, WIDTH), float, "cpu") for _ in range(5)]
    del blocks
    gc.collect()
    assert upload._POOL.pooled_bytes == 3 * one
    assert upload.clear_film_pool() == 3 * one and upload._POOL.pooled_bytes == 0


def test_threads_rendering_at_once_get_their_own_memory(pooled):
    """Renders in four threads at once, each Film dropped and rendered again: every image is the one rendered alone
    (no two renders given the same block)."""
    scenes = [_scene(0.2 * k) for k in range(4)]
    alone = [{k: np.array(v) for k, v in _arrays(render(s, SETTINGS)).items()} for s in scenes]
    gc.collect()
    results: list = [None] * 4
    errors: list = []

    def work(k: int) -> None:
        try:
            for _ in range(3):
                film = render(scenes[k], SETTINGS)
                results[k] = {n: np.array(v) for n, v in _arrays(film).items()}
                del film
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for k in range(4):
        for name, arr in results[k].items():
            np.testing.assert_array_equal(_bits(arr), _bits(alone[k][name]), err_msg=f"{k} {name}")
