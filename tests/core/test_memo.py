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


def test_key_function_and_the_default_light_rig_once_per_camera_pose():
    from scene_builders import camera, make_scene

    from warp_rt.core.default_light import with_default_light
    from warp_rt.core.scene import LightKind

    calls = []

    @per_object(key=lambda pair: pair[0])  # only the first item counts
    def first(obj, pair):
        calls.append(pair)
        return pair

    o = _Obj()
    assert first(o, (1, "a")) is first(o, (1, "b")) and first(o, (2, "a")) == (2, "a") and len(calls) == 2

    scene = make_scene().replace(default_light=True)
    a, b = camera(eye=(0, 0, 5)), camera(eye=(0, 0, 5), path="/Other")  # same pose, another prim
    lit = with_default_light(scene, a)
    assert with_default_light(scene, b) is lit  # one Scene (and so one device scene) per pose
    assert with_default_light(scene, camera(eye=(1, 0, 5))) is not lit
    assert [l.kind for l in lit.lights] == [LightKind.DISTANT, LightKind.DOME] and not lit.default_light
    assert with_default_light(lit, a) is lit  # already lit: unchanged
