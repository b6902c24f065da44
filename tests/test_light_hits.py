"""The lights a ray meets, found through the lights' BVH (warp_rt.lights.hits), equal the loop over every light.

Random rays through a scene of 60 lights of every kind with random transforms (delta lights,
wide DistantLights, flat rects/disks, spheres, cylinders): ``lights_met`` (BVH + unbounded
list) against the sum of ``light_le`` over all lights, per ray, with and without t limits.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from scene_builders import make_scene
from warp_rt.upload import build_device_scene
from warp_rt.device.types import SceneData
from warp_rt.features import Features
from warp_rt.lights.hits import light_world_box, make_lights_met
from warp_rt.lights.registry import dispatch_for
from warp_rt.scene import Light, LightKind

FEATURES = Features(integrator="path", lights=True)
lights_met = make_lights_met(FEATURES)
light_le = dispatch_for(FEATURES).le


@wp.kernel(enable_backward=False)
def compare_kernel(scene: SceneData, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
                   t_max: wp.array(dtype=float), bvh_out: wp.array(dtype=wp.vec3), loop_out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    bvh_out[i] = lights_met(scene, o[i], d[i], t_max[i], o[i], 0.0, -1)
    total = wp.vec3(0.0, 0.0, 0.0)
    for k in range(scene.light.num_lights):
        total = total + light_le(scene, k, o[i], d[i], t_max[i]).le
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
