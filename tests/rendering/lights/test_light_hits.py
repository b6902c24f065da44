"""The lights a ray meets, found through the lights' BVH (warp_rt.rendering.lights.hits), equal the loop over every light.

Random rays through a scene of 60 lights of every kind with random transforms (delta lights,
wide DistantLights, flat rects/disks, spheres, cylinders): ``lights_met`` (BVH + unbounded
list) against the sum of ``light_le`` over all lights, per ray, with and without t limits; and the
same for lights moving over the shutter, at each ray's time (their boxes sweep their motion).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from scene_builders import make_scene
from warp_rt.rendering.device_scene import build_device_scene
from warp_rt.rendering.motion.device import light_at
from warp_rt.rendering.device.types import LightData, SceneData
from warp_rt.rendering.features import Features
from warp_rt.rendering.lights.hits import light_world_box, make_lights_met
from warp_rt.rendering.lights.registry import dispatch_for
from warp_rt.core.scene import Light, LightKind

FEATURES = Features(integrator="path", lights=True)
lights_met = make_lights_met(FEATURES)
light_le = dispatch_for(FEATURES).le


@wp.kernel(enable_backward=False)
def compare_kernel(scene: SceneData, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
                   t_max: wp.array(dtype=float), bvh_out: wp.array(dtype=wp.vec3), loop_out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    bvh_out[i] = lights_met(scene, o[i], d[i], t_max[i], o[i], 0.0, -1, 0.0)
    total = wp.vec3(0.0, 0.0, 0.0)
    for k in range(scene.light.num_lights):
        total = total + light_le(scene, k, o[i], d[i], t_max[i], 0.0).le
    loop_out[i] = total


def random_frame(rng, scale_range=(0.5, 2.0)) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    m = np.eye(4)
    m[:3, :3] = q * rng.uniform(*scale_range, 3)
    m[:3, 3] = rng.uniform(-3, 3, 3)
    return m


def mixed_lights(rng, n=60) -> list[Light]:
    kinds = [LightKind.SPHERE, LightKind.RECT, LightKind.DISK, LightKind.CYLINDER, LightKind.POINT, LightKind.DISTANT]
    out = []
    for i in range(n):
        kind = kinds[i % len(kinds)]
        m = random_frame(rng, (1.0, 1.0) if kind == LightKind.SPHERE else (0.5, 2.0))
        rad = tuple(rng.uniform(0.5, 2.0, 3))
        out.append(Light(f"/L{i}", kind, m, rad, radius=rng.uniform(0.1, 0.6), width=rng.uniform(0.2, 1.5),
                         height=rng.uniform(0.2, 1.5), length=rng.uniform(0.3, 2.0),
                         angle=[0.0, 30.0, 120.0][(i // 6) % 3] if kind == LightKind.DISTANT else 0.0))
    return out


def test_bvh_lights_met_equals_loop_over_all_lights():
    rng = np.random.default_rng(5)
    lights = mixed_lights(rng)
    dev = build_device_scene(make_scene(lights=lights), "cpu")
    assert dev.data.light.num_bounded_lights == 40 and dev.data.light.num_unbounded_lights == 6
    n = 4000
    o = rng.uniform(-4, 4, (n, 3))
    # half the rays aim at a light's centre (so many hit), half are random
    target = np.array([l.object_to_world[:3, 3] for l in lights])[rng.integers(0, len(lights), n)]
    d = np.where(np.arange(n)[:, None] % 2 == 0, target - o, rng.normal(size=(n, 3)))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t_max = np.where(np.arange(n) % 3 == 0, rng.uniform(0.5, 6.0, n), 1.0e30)
    args = [wp.array(o.astype(np.float32), dtype=wp.vec3), wp.array(d.astype(np.float32), dtype=wp.vec3),
            wp.array(t_max.astype(np.float32), dtype=float)]
    bvh_out, loop_out = wp.zeros(n, wp.vec3), wp.zeros(n, wp.vec3)
    wp.launch(compare_kernel, dim=n, inputs=[dev.data] + args + [bvh_out, loop_out])
    a, b = bvh_out.numpy(), loop_out.numpy()
    hits = (b.max(axis=1) > 0).sum()
    assert hits > n // 4  # the comparison sees many light hits
    np.testing.assert_allclose(a, b, rtol=1e-6, atol=0.0)


def test_world_boxes_contain_the_light_surface():
    rng = np.random.default_rng(8)
    for light in mixed_lights(rng, 24):
        box = light_world_box(light)
        if light.kind in (LightKind.POINT, LightKind.DISTANT):
            assert box is None
            continue
        m = light.object_to_world
        u = rng.uniform(-1, 1, (500, 3))
        if light.kind == LightKind.SPHERE:
            local = u / np.linalg.norm(u, axis=1, keepdims=True) * light.radius
        elif light.kind == LightKind.RECT:
            local = u * [0.5 * light.width, 0.5 * light.height, 0.0]
        elif light.kind == LightKind.DISK:
            local = u * [light.radius, light.radius, 0.0] / np.sqrt(2)
        else:
            ang = u[:, 1] * np.pi
            local = np.column_stack([u[:, 0] * 0.5 * light.length, light.radius * np.cos(ang),
                                     light.radius * np.sin(ang)])
        world = local @ m[:3, :3].T + m[:3, 3]
        assert np.all(world >= box[0]) and np.all(world <= box[1])


MOVING = Features(integrator="path", lights=True, timed=True, moving_lights=True)
moving_lights_met = make_lights_met(MOVING)
moving_le = dispatch_for(MOVING).le


@wp.kernel(enable_backward=False)
def moving_compare_kernel(scene: SceneData, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
                          t_max: wp.array(dtype=float), time: wp.array(dtype=float), bvh_out: wp.array(dtype=wp.vec3),
                          loop_out: wp.array(dtype=wp.vec3), still_out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    bvh_out[i] = moving_lights_met(scene, o[i], d[i], t_max[i], o[i], 0.0, -1, time[i])
    total = wp.vec3(0.0, 0.0, 0.0)
    still = wp.vec3(0.0, 0.0, 0.0)
    for k in range(scene.light.num_lights):
        total = total + moving_le(scene, k, o[i], d[i], t_max[i], time[i]).le
        still = still + light_le(scene, k, o[i], d[i], t_max[i], time[i]).le  # compiled without moving lights
    loop_out[i] = total
    still_out[i] = still


def test_moving_lights_met_through_swept_boxes_equals_loop_at_the_ray_time():
    """Lights moving over the shutter (translations of several of their sizes, turns up to 150 degrees):
    at each ray's time the BVH over their swept boxes finds every light the loop over all lights
    (posed at that time, device.motion.light_at) finds; the lights' render-time poses would differ."""
    from warp_rt.core.motion_keys import SceneMotion, make_keys
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(11)
    lights = mixed_lights(rng)
    keys = {}
    for light in lights[::2]:  # half of them move, the rest stay
        m0 = np.asarray(light.object_to_world, np.float64)
        mats = []
        for t in (-1.0, 0.0, 1.0):
            turn = np.eye(4)
            turn[:3, :3] = Rotation.from_rotvec(np.radians(150.0 * t) * np.array([0.3, 0.9, 0.3])).as_matrix()
            shift = np.eye(4)
            shift[:3, 3] = 2.5 * t * np.array([1.0, -0.5, 0.25])
            mats.append(shift @ m0 @ turn if t != 0.0 else m0)
        keys[light.path] = make_keys([-1.0, 0.0, 1.0], mats)
    scene = make_scene(lights=lights)
    scene = scene.replace(motion=SceneMotion(lights=keys, interval=(-1.0, 1.0)))
    dev = build_device_scene(scene, "cpu")
    rows = dev.data.light.lights.numpy()
    assert sum(int(r["key_first"]) >= 0 for r in rows[: len(lights)]) == len(keys)
    n = 6000
    o = rng.uniform(-5, 5, (n, 3))
    target = np.array([l.object_to_world[:3, 3] for l in lights])[rng.integers(0, len(lights), n)]
    target += rng.uniform(-2.5, 2.5, (n, 3))  # near where moving lights pass
    d = np.where(np.arange(n)[:, None] % 2 == 0, target - o, rng.normal(size=(n, 3)))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t_max = np.where(np.arange(n) % 3 == 0, rng.uniform(0.5, 8.0, n), 1.0e30)
    time = rng.uniform(-1.0, 1.0, n)
    args = [wp.array(a.astype(np.float32), dtype=t) for a, t in
            ((o, wp.vec3), (d, wp.vec3), (t_max, float), (time, float))]
    outs = [wp.zeros(n, wp.vec3) for _ in range(3)]
    wp.launch(moving_compare_kernel, dim=n, inputs=[dev.data] + args + outs)
    a, b, still = (x.numpy() for x in outs)
    assert (b.max(axis=1) > 0).sum() > n // 5  # many light hits
    np.testing.assert_allclose(a, b, rtol=1e-6, atol=0.0)
    moved = np.abs(b - still).max(axis=1) > 1e-6
    assert moved.sum() > n // 20, moved.sum()  # the motion changes what the rays meet


@wp.kernel(enable_backward=False)
def light_at_kernel(scene: SceneData, k: int, time: wp.array(dtype=float), out: wp.array(dtype=wp.mat44)):
    from_row = light_at(scene, scene.light.lights[k], time[wp.tid()])
    p, x, y, z = from_row.position, from_row.axis_x, from_row.axis_y, from_row.axis_z
    out[wp.tid()] = wp.mat44(x[0], y[0], z[0], p[0], x[1], y[1], z[1], p[1], x[2], y[2], z[2], p[2],
                             0.0, 0.0, 0.0, 1.0)


def test_light_at_poses_the_row_as_the_host_interpolates_its_keys():
    """device.motion.light_at gives the light row the frame of motion_keys.interpolate at each time,
    clamped outside the keys, and leaves a static light as uploaded."""
    from warp_rt.core.motion_keys import SceneMotion, interpolate, make_keys
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(2)
    lights = mixed_lights(rng, 6)
    m0 = np.asarray(lights[1].object_to_world, np.float64)  # a rect, scaled and turned
    turn = np.eye(4)
    turn[:3, :3] = Rotation.from_euler("xyz", [20, 170, -40], degrees=True).as_matrix()
    shift = np.eye(4)
    shift[:3, 3] = (3.0, -1.0, 0.5)
    k = make_keys([0.0, 0.5, 2.0], [m0, turn @ m0, shift @ m0])
    dev = build_device_scene(make_scene(lights=lights).replace(motion=SceneMotion(lights={lights[1].path: k})), "cpu")
    times = np.array([-1.0, 0.0, 0.25, 0.5, 1.2, 2.0, 3.0], np.float32)
    out = wp.zeros(len(times), wp.mat44)
    wp.launch(light_at_kernel, dim=len(times), inputs=[dev.data, 1, wp.array(times, dtype=float), out])
    for got, t in zip(out.numpy(), times):
        np.testing.assert_allclose(got, interpolate(k, float(t)), atol=2e-5 * max(1.0, np.abs(m0).max()))
    wp.launch(light_at_kernel, dim=len(times), inputs=[dev.data, 0, wp.array(times, dtype=float), out])
    for got in out.numpy():
        np.testing.assert_allclose(got, np.asarray(lights[0].object_to_world), atol=1e-6)


def _irradiance_row_hash() -> bytes:
    """The module hash of a kernel calling the dispatch's irradiance chain, made afresh."""
    from warp_rt.rendering.lights import registry

    irradiance_row = registry.make_light_dispatch.__wrapped__(registry.ALL_KINDS).irradiance_row

    @wp.kernel(enable_backward=False, module="unique")
    def kernel(light: LightData, out: wp.array(dtype=wp.vec3)):
        out[0] = irradiance_row(light, wp.vec3(0.0, 0.0, 0.0), wp.vec3(0.0, 0.0, 1.0))

    return kernel.module.get_module_hash(1)


@wp.func
def _edited_planar_irradiance(light: LightData, p: wp.vec3, n: wp.vec3, area: float) -> wp.vec3:
    """Stands in for an edit of common.planar_irradiance (another body)."""
    return wp.vec3(area, 0.0, 0.0)


def test_the_kinds_code_is_in_the_kernel_cache_hash(monkeypatch):
    """The kernel-cache key covers the code each kind runs, down to the shared functions it calls: an edited
    kind function once kept loading the stale kernel from ~/.cache/warp (found when capping
    common.planar_irradiance), when the dispatch called the kinds through loop statics that Warp evaluates only
    at code generation.  The chain's links name each kind's function by closure, so Warp's own transitive hash
    sees them: an edited callee two calls below the chain is another module hash, and the original code gives
    the original hash back."""
    from warp_rt.rendering.lights import rect

    before = _irradiance_row_hash()
    assert _irradiance_row_hash() == before  # the same code, made again: the same key
    monkeypatch.setattr(rect, "planar_irradiance", _edited_planar_irradiance)
    assert _irradiance_row_hash() != before
    monkeypatch.undo()
    assert _irradiance_row_hash() == before
