"""Host -> device: everything that emits except the dome (``warp_rt.rendering.lights.environment``).

``build_emitters`` is the one place the emitter fields of SceneData are packed: the light
table (UsdLux lights, their shaping and IES rows), the BVH over the lights' world boxes
(lights a ray meets, ``warp_rt.rendering.lights.hits``) and the emissive triangles with their
selection CDF by power.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from ..device.types import EmitterData, LightData, SceneData
from .hits import light_hit_tables
from .linking import link_tables
from .shaping import ies_table, shaping_row_values
from ...core.scene import LightKind, Scene
from ..arrays import device_array


def posed_row(kind: LightKind, object_to_world) -> LightData:
    """A LightData row of ``kind`` at the pose ``object_to_world`` [4, 4] (position, local axes), linked to
    nothing (link_row, shadow_row -1: set by build_emitters, warp_rt.rendering.lights.linking), without IES
    profile and motion keys (key_first -1: set by build_emitters for a moving light)."""
    m = np.asarray(object_to_world, np.float64)
    row = LightData()
    row.kind = int(kind)
    row.position = wp.vec3(*m[:3, 3])
    row.axis_x = wp.vec3(*m[:3, 0])
    row.axis_y = wp.vec3(*m[:3, 1])
    row.axis_z = wp.vec3(*m[:3, 2])
    row.ies_first = -1
    row.link_row = -1
    row.shadow_row = -1
    row.key_first = -1
    row.key_count = 0
    return row


def light_rows(scene: Scene) -> list:
    """Light table (all lights except the DomeLight, which becomes the background)."""
    rows = []
    for light in scene.lights:
        if light.kind == LightKind.DOME:
            continue
        row = posed_row(light.kind, light.object_to_world)
        row.radiance = wp.vec3(*light.radiance)
        row.radius = float(light.radius)
        row.width = float(light.width)
        row.height = float(light.height)
        row.length = float(light.length)
        row.angle = math.radians(float(light.angle))
        row.texture = int(light.texture)
        for name, value in shaping_row_values(light.shaping).items():
            setattr(row, name, wp.vec3(*value) if name == "focus_tint" else value)
        rows.append(row)
    return rows


def portal_rows(lights) -> list:
    """The PortalLights of the first DomeLight that has any, as RECT LightData rows (``dome.py`` samples them).

    They are stored after the lights in ``SceneData.light.lights`` (rows num_lights .. num_lights +
    num_portals - 1), outside every loop over lights; they keep their pose at the render time.
    """
    rows = []
    dome = next((l for l in lights if l.kind == LightKind.DOME and l.portals), None)
    for m, width, height in (dome.portals if dome is not None else ()):
        row = posed_row(LightKind.RECT, m)
        row.radiance = wp.vec3(1.0, 1.0, 1.0)
        row.width = float(width)
        row.height = float(height)
        row.texture = -1
        rows.append(row)
    return rows


def emissive_ranks(scene: Scene) -> list[np.ndarray]:
    """Per prototype: [T] int32 rank of each triangle among its emissive triangles, -1 if not emissive."""
    emissive = np.array([m.is_emissive for m in scene.materials], dtype=bool)
    ranks = []
    for proto in scene.prototypes:
        is_em = emissive[np.asarray(proto.triangle_materials, np.int64)] if proto.num_triangles else np.zeros(0, bool)
        rank = np.full(proto.num_triangles, -1, np.int32)
        rank[is_em] = np.arange(int(is_em.sum()), dtype=np.int32)
        ranks.append(rank)
    return ranks


def emitter_rows(scene: Scene, inst_rows: np.ndarray, ranks: list[np.ndarray]) -> tuple[list, np.ndarray, np.ndarray]:
    """Emissive triangles of every drawn placement, in world space, and their selection CDF by power.

    Rows are laid out per placement in triangle order, so the emitter row of a hit is
    ``obj_emitter_base[obj] + tri_emitter_rank[triangle]``.  Only emissive triangles
    are copied (a light fixture is small next to the scene).  Degenerate triangles keep
    their row with zero power, so they are never chosen.

    Returns:
        rows (EmitterData list), cdf [E] float32, obj_emitter_base [len(inst_rows)] int32 (-1: none).
    """
    rows, power = [], []
    base = np.full(len(inst_rows), -1, np.int32)
    for j, i in enumerate(inst_rows):
        p = int(scene.instances.prototype[i])
        proto, rank = scene.prototypes[p], ranks[p]
        sel = np.nonzero(rank >= 0)[0]
        if len(sel) == 0:
            continue
        base[j] = len(rows)
        m = scene.instances.object_to_world[i]
        pts = proto.points.astype(np.float64) @ m[:3, :3].T + m[:3, 3]
        for t in sel:
            a, b, c = pts[proto.triangles[t]]
            cross = np.cross(b - a, c - a)
            area = 0.5 * np.linalg.norm(cross)
            mat = scene.materials[int(proto.triangle_materials[t])]
            row = EmitterData()
            row.v0, row.e1, row.e2 = wp.vec3(*a), wp.vec3(*(b - a)), wp.vec3(*(c - a))
            row.normal = wp.vec3(*(cross / (2.0 * area))) if area > 0.0 else wp.vec3(0.0, 0.0, 1.0)
            row.area = float(area)
            row.radiance = wp.vec3(*mat.emissive_color)
            row.double_sided = int(proto.double_sided)
            row.obj = j
            rows.append(row)
            power.append(area * np.mean(mat.emissive_color) * (2.0 if proto.double_sided else 1.0))
    cdf = np.cumsum(power, dtype=np.float64)
    if len(cdf) and cdf[-1] > 0.0:
        cdf /= cdf[-1]
    return rows, cdf.astype(np.float32), base


def build_emitters(scene: Scene, data: SceneData, inst_rows: np.ndarray, n_shape: int, device: str,
                   keep: list, light_keys: dict | None = None) -> None:
    """Fill the light and emitter fields of ``data``.

    Args:
        inst_rows: [n_mesh] the drawn instance rows (object rows 0..n_mesh-1, upload.geometry).
        n_shape: analytic shapes after them in the object table (they never emit).
        light_keys: light path -> (first, count) rows of the motion key table (upload.motion.motion_rows)
            for the lights moving over the shutter.
    """
    lights = light_rows(scene)
    bounded = [l for l in scene.lights if l.kind != LightKind.DOME]
    table, ies_firsts = ies_table(bounded)
    for row, first in zip(lights, ies_firsts):
        row.ies_first = first
    instance_ids = np.concatenate([scene.instances.instance_id[inst_rows], scene.shapes.instance_id])
    # light/shadow-link bitsets after the IES profiles (one float table: SceneData is passed by value,
    # every new array field slows each device call; a cornell path render was 14% slower with two)
    link_bits, link_rows, shadow_rows = link_tables(bounded, int(np.max(instance_ids, initial=0)) + 1, len(table))
    for row, lr, sr in zip(lights, link_rows, shadow_rows):
        row.link_row, row.shadow_row = lr, sr
    for row, light in zip(lights, bounded):
        row.key_first, row.key_count = (light_keys or {}).get(light.path, (-1, 0))
    data.light.ies_table = device_array(np.concatenate([table, link_bits]), float, device, keep)
    portals = portal_rows(scene.lights)  # after the lights: lights[num_lights:]
    data.light.num_portals = len(portals)
    # the boxes sweep the keys just uploaded for the device (light_keys: the moving lights' paths)
    lo, hi, rows, unbounded = light_hit_tables(bounded, {p: scene.motion.lights[p] for p in (light_keys or {})})
    data.light.num_bounded_lights = len(rows)
    data.light.light_bvh_rows = device_array(rows, int, device, keep)
    data.light.num_unbounded_lights = len(unbounded)
    data.light.unbounded_lights = device_array(unbounded, int, device, keep)
    data.light.light_bvh = wp.uint64(0)
    if len(rows):
        light_bvh = wp.Bvh(device_array(lo, wp.vec3, device, keep), device_array(hi, wp.vec3, device, keep))
        keep.append(light_bvh)
        data.light.light_bvh = light_bvh.id
    data.light.num_lights = len(lights)
    data.light.lights = wp.array(lights + portals or [LightData()], dtype=LightData, device=device)

    ranks = emissive_ranks(scene)
    emitters, cdf, emitter_base = emitter_rows(scene, inst_rows, ranks)
    data.light.obj_emitter_base = device_array(np.concatenate([emitter_base, np.full(n_shape, -1, np.int32)]), int,
                                         device, keep)
    data.light.tri_emitter_rank = device_array(np.concatenate(ranks) if ranks else np.zeros(1, np.int32), int, device, keep)
    data.light.num_emitters = len(emitters)
    data.light.emitters = wp.array(emitters or [EmitterData()], dtype=EmitterData, device=device)
    data.light.emitter_cdf = device_array(cdf, float, device, keep)
    keep += [data.light.lights, data.light.emitters]
