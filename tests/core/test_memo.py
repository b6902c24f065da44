"""core/memo.per_object: one result per (object, key), released with the object."""

from __future__ import annotations

import gc
import weakref

from warp_rt.core.memo import per_object


class _Obj:
    pass


def test_one_call_per_object_and_key_and_released_with_the_object():
    calls = []

    @per_object
    def build(obj, key):
        calls.append((id(obj), key))
        return [key]  # a fresh object per call: identity shows the cache

    a, b = _Obj(), _Obj()
    first = build(a, "cpu")
    assert build(a, "cpu") is first and calls == [(id(a), "cpu")]
    assert build(a, "cuda") is not first and build(b, "cpu") is not first
    assert len(calls) == 3
    assert set(build.cache[a]) == {"cpu", "cuda"} and build.__name__ == "build"
    ref = weakref.ref(a)
    del a, first
    gc.collect()
    assert ref() is None and len(build.cache) == 1  # the cache does not keep the object alive


def test_device_scene_cache_is_the_decorators():
    from warp_rt.rendering import device_scene

    assert device_scene._DEVICE_SCENES is device_scene.device_scene_for.cache
