"""Host -> device: the DomeLights as the environment (constant domes, one textured dome and its sampling CDFs).

The device lookups and the importance sampling are ``warp_rt.rendering.lights.dome``.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..device.types import SceneData
from ...core.scene import LightKind, Scene
from ..arrays import device_array
from ..materials.texture_atlas import env_distribution, env_mean_radiance


def background_radiance(scene: Scene) -> tuple[float, float, float]:
    """The DomeLights' summed radiance (a textured dome counts with its solid-angle mean), else black."""
    total = np.zeros(3)
    for light in scene.lights:
        if light.kind == LightKind.DOME:
            factor = env_mean_radiance(scene.textures[light.texture].pixels) if light.texture >= 0 else 1.0
            total += np.asarray(light.radiance, np.float64) * factor
    return tuple(float(x) for x in total)


def dome_rotation(m: np.ndarray) -> np.ndarray:
    """[3, 3] nearest orthogonal matrix to a DomeLight's linear part (scale and shear removed)."""
    u, _, vt = np.linalg.svd(np.asarray(m, np.float64)[:3, :3])
    return u @ vt


def build_environment(scene: Scene, data: SceneData, device: str, keep: list) -> int:
    """Fill the environment fields of ``data``: the constant domes' summed radiance, the first textured
    dome (texture index, radiance, rotation, marginal and conditional CDFs) and the background; returns
    the CDFs' device bytes."""
    data.env.background = wp.vec3(*background_radiance(scene))
    const = np.zeros(3)
    dome = None
    for light in scene.lights:
        if light.kind != LightKind.DOME:
            continue
        if light.texture >= 0 and dome is None:
            dome = light
        else:
            const += np.asarray(light.radiance, np.float64) * (
                env_mean_radiance(scene.textures[light.texture].pixels) if light.texture >= 0 else 1.0)
    data.env.env_const = wp.vec3(*const)
    data.env.env_texture = -1
    data.env.env_width = data.env.env_height = 0
    marg, cond = np.zeros(1, np.float32), np.zeros(1, np.float32)
    rot = np.eye(3)
    if dome is not None:
        tex = scene.textures[dome.texture]
        rot = dome_rotation(dome.object_to_world)
        data.env.env_texture = int(dome.texture)
        data.env.env_radiance = wp.vec3(*dome.radiance)
        dist = env_distribution(tex.pixels)
        if dist is not None:
            marg, cond = dist[0], dist[1].reshape(-1)
            data.env.env_width, data.env.env_height = tex.width, tex.height
    data.env.env_light_to_world = wp.mat33(*rot.astype(np.float32).reshape(-1))
    data.env.env_world_to_light = wp.mat33(*rot.T.astype(np.float32).reshape(-1))
    data.env.env_marginal_cdf = device_array(marg, float, device, keep)
    data.env.env_conditional_cdf = device_array(cond, float, device, keep)
    return int(marg.nbytes + cond.nbytes)
