"""The lidar kernel: beams and their divergence sub-rays traced through the whole stage.

The same scene query as the renderer (``warp_rt.rendering.accel.device.query``, static: top-level BVH
over instances and analytic shapes, Warp mesh BVHs, cut-outs), so a lidar sees what the camera sees.
The kernel only records, per sub-ray, the range, the received power and the ids of what it hit; the
sensor physics that follows (grouping into returns, noise, dropout) is host code in ``returns.py`` /
``noise.py``, after the hit buffers.

Compiled per :class:`LidarFeatures` (``make_lidar_kernel``), like the renderer's kernels: the sub-ray
loop only when the beam has divergence, the surface/material lookup of the intensity model only when
intensity is asked for, texture reads only when a material has textures.  Kernels are cached by the
frozen Features value.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ...rendering.materials.device.materials import make_surface_material
from ...rendering.accel.device.query import LANE_OFF, STATIC_QUERY, packet_closest, packet_scene
from ...rendering.accel.device.traverse import normal_to_world, scene_entry
from ...rendering.accel.device.wide_packet import coherent
from ...rendering.device.types import OBJ_MESH, Hit, SceneData
from ...rendering.parallel import launch_ranges

#: Beams per launch in the CPU thread pool (warp_rt.rendering.parallel.launch_ranges): between
#: MIN_BEAMS_PER_CHUNK and BEAMS_PER_CHUNK.
BEAMS_PER_CHUNK = 32768
MIN_BEAMS_PER_CHUNK = 2048
#: Smallest range [m] in the 1/r^2 law (a hit at the emitter would divide by zero).
MIN_POWER_RANGE_M = 1.0e-3
#: |cross(up, d)| below this: the beam is (anti)parallel to the sensor's up axis; use another axis.
_PARALLEL = wp.constant(1.0e-6)
_MIN_POWER_RANGE = wp.constant(MIN_POWER_RANGE_M)
#: Rec. 709 luminance weights (albedo luminance as the reflectance at the laser wavelength).
_LUMA = wp.constant(wp.vec3(0.2126, 0.7152, 0.0722))
#: Whether rays are traced four at a time as packets (accel.device.query.packet_closest) on the CPU where
#: accel.wide_bvh.packet_host says they pay (LidarFeatures.packets: that kernel, ~2.7 s more to compile cold, is
#: built only for those scenes): a beam's divergence sub-rays, or, for beams of one ray (no divergence: the Isaac
#: presets), four consecutive beams of the firing order (a column's channels, a grid's row); off: one at a time
#: (the tests compare the two).
PACKETS = True
#: Beams are traced in the scene at the scan's slice time (moving objects: sensors.lidar.motion's slices).
_intersect = STATIC_QUERY.intersect
_resolve = STATIC_QUERY.resolve


@dataclass(frozen=True)
class LidarFeatures:
    """Switches of the lidar kernel (frozen: the kernel cache key)."""

    sub_rays: bool = False  # divergence sampled by several sub-rays per beam
    intensity: bool = True  # received power from the lidar equation (else: footprint weight only)
    textures: bool = False  # material inputs may come from textures (albedo lookups read them)
    packets: bool = False  # four rays at a time through the scene query's packet entry: sub-rays, else beams
    #                         (trace_beams decides; with one ray a beam it launches a thread per four beams)


@functools.cache
def make_lidar_kernel(features: LidarFeatures) -> wp.Kernel:
    """The lidar kernel compiled for ``features`` (cached)."""
    sub_rays = bool(features.sub_rays)
    intensity = bool(features.intensity)
    textured = bool(features.textures)
    packets = bool(features.packets) and sub_rays
    columns = bool(features.packets) and not sub_rays  # one ray a beam: four consecutive beams (a column) at once
    surface_material = make_surface_material(features.textures)

    @wp.func
    def record(scenes: wp.array(dtype=SceneData), e: int, row: int, hit: Hit, t0: float, o: wp.vec3, dd: wp.vec3,
               w: float, meters_per_unit: float, reflectance: wp.array(dtype=float), attenuation: float,
               out_range: wp.array(dtype=float), out_power: wp.array(dtype=float),
               out_instance: wp.array(dtype=wp.uint32), out_semantic: wp.array(dtype=wp.uint32)):
        """Output row ``row``: sub-ray (o + t0 dd, dd)'s hit (footprint weight w) as range, power and ids."""
        if hit.obj < 0 or t0 < 0.0:
            out_range[row] = float(wp.inf)
            out_power[row] = 0.0
            out_instance[row] = wp.uint32(0)
            out_semantic[row] = wp.uint32(0)
            return
        r = (hit.t + t0) * meters_per_unit
        out_range[row] = r
        out_instance[row] = scenes[e].geom.obj_instance_id[hit.obj]
        out_semantic[row] = scenes[e].geom.obj_semantic_id[hit.obj]
        p = w
        if wp.static(intensity):
            rho = float(-1.0)
            iid = int(scenes[e].geom.obj_instance_id[hit.obj])
            if iid < reflectance.shape[0]:
                rho = reflectance[iid]
            cos_inc = float(0.0)
            if wp.static(textured):  # the full surface (uv) for textured albedo
                surf = _resolve(scenes[e], hit, o + t0 * dd, dd, 0.0)
                cos_inc = surf.cos_view
                if rho < 0.0:
                    rho = wp.clamp(wp.dot(surface_material(scenes[e], surf).diffuse, _LUMA), 0.0, 1.0)
            else:  # constants only: the geometric normal and the material row are enough
                ng = normal_to_world(scenes[e].geom.obj_world_to_object[hit.obj], hit.n_obj)
                cos_inc = wp.abs(wp.dot(dd, ng))
                if rho < 0.0:
                    mat = scenes[e].geom.obj_material[hit.obj]
                    if scenes[e].geom.obj_kind[hit.obj] == OBJ_MESH:
                        mat = scenes[e].geom.tri_material[scenes[e].geom.proto_tri_offset[scenes[e].geom.obj_proto[hit.obj]] + hit.face]
                    rho = wp.clamp(wp.dot(scenes[e].mat.materials[mat].diffuse, _LUMA), 0.0, 1.0)
            rr = wp.max(r, _MIN_POWER_RANGE)
            p = w * rho * cos_inc / (rr * rr) * wp.exp(-2.0 * attenuation * r)
        out_power[row] = p

    @wp.func
    def ray_alone(scenes: wp.array(dtype=SceneData), e: int, row: int, o: wp.vec3, d: wp.vec3, w: float, t_max: float,
                  meters_per_unit: float, reflectance: wp.array(dtype=float), attenuation: float,
                  out_range: wp.array(dtype=float), out_power: wp.array(dtype=float),
                  out_instance: wp.array(dtype=wp.uint32), out_semantic: wp.array(dtype=wp.uint32)):
        """One ray (o, d) of footprint weight w through the scene query, recorded at output row ``row``."""
        t0 = wp.max(scene_entry(scenes[e].geom.box, o, d, t_max), 0.0)
        hit = _intersect(scenes[e], o + t0 * d, d, t_max - t0, 0.0)
        record(scenes, e, row, hit, t0, o, d, w, meters_per_unit, reflectance, attenuation, out_range, out_power,
               out_instance, out_semantic)

    @wp.func
    def rays_as_packet(scenes: wp.array(dtype=SceneData), e: int, row: int, m: int, o0: wp.vec3, d0: wp.vec3,
                       o1: wp.vec3, d1: wp.vec3, o2: wp.vec3, d2: wp.vec3, o3: wp.vec3, d3: wp.vec3, w: wp.vec4,
                       t_max: float, meters_per_unit: float, reflectance: wp.array(dtype=float), attenuation: float,
                       out_range: wp.array(dtype=float), out_power: wp.array(dtype=float),
                       out_instance: wp.array(dtype=wp.uint32), out_semantic: wp.array(dtype=wp.uint32)) -> bool:
        """The first ``m`` (2 to 4) of four rays (weights w) as one packet through the scene query's packet_closest,
        recorded at output rows row .. row + m - 1; lanes from m on repeat a ray and are off.  False (nothing
        recorded) when the rays are not coherent enough to share a traversal: the caller traces them one by one."""
        box = scenes[e].geom.box
        if not coherent(box.size, o0, d0, o1, d1, o2, d2, o3, d3):
            return False
        t00 = wp.max(scene_entry(box, o0, d0, t_max), 0.0)
        t01 = wp.max(scene_entry(box, o1, d1, t_max), 0.0)
        t02 = wp.max(scene_entry(box, o2, d2, t_max), 0.0)
        t03 = wp.max(scene_entry(box, o3, d3, t_max), 0.0)
        # lanes past the last ray: off (a t_max no ray is ever in)
        tm = wp.vec4(t_max - t00, t_max - t01, wp.where(m > 2, t_max - t02, LANE_OFF),
                     wp.where(m > 3, t_max - t03, LANE_OFF))
        q = packet_closest(scenes[e], o0 + t00 * d0, d0, o1 + t01 * d1, d1, o2 + t02 * d2, d2, o3 + t03 * d3, d3, tm)
        record(scenes, e, row, q.h0, t00, o0, d0, w[0], meters_per_unit, reflectance, attenuation, out_range,
               out_power, out_instance, out_semantic)
        record(scenes, e, row + 1, q.h1, t01, o1, d1, w[1], meters_per_unit, reflectance, attenuation, out_range,
               out_power, out_instance, out_semantic)
        if m > 2:
            record(scenes, e, row + 2, q.h2, t02, o2, d2, w[2], meters_per_unit, reflectance, attenuation, out_range,
                   out_power, out_instance, out_semantic)
        if m > 3:
            record(scenes, e, row + 3, q.h3, t03, o3, d3, w[3], meters_per_unit, reflectance, attenuation, out_range,
                   out_power, out_instance, out_semantic)
        return True

    @wp.func
    def column_of_four(scenes: wp.array(dtype=SceneData), k: int, num_envs: int, origins: wp.array(dtype=wp.vec3),
                       dirs: wp.array(dtype=wp.vec3), t_max: float, meters_per_unit: float,
                       reflectance: wp.array(dtype=float), attenuation: float, out_range: wp.array(dtype=float),
                       out_power: wp.array(dtype=float), out_instance: wp.array(dtype=wp.uint32),
                       out_semantic: wp.array(dtype=wp.uint32)):
        """Beams 4 b .. 4 b + 3 of env e (k = b * num_envs + e; fewer at the end of the env's beams) as one packet
        where the scene allows it and they are coherent, else one by one: the same hits either way.  Beam j of
        env e is input row j * num_envs + e and output row e * N / num_envs + j (one ray a beam), as in
        lidar_kernel."""
        e = k % num_envs
        per_env = origins.shape[0] // num_envs
        b = (k // num_envs) * 4
        m = wp.min(4, per_env - b)  # beams in this group
        row = e * per_env + b
        traced = False
        if m > 1 and packet_scene(scenes[e]):  # lanes past the last beam: the last again
            i0 = b * num_envs + e
            i1 = (b + 1) * num_envs + e
            i2 = (b + wp.min(2, m - 1)) * num_envs + e
            i3 = (b + wp.min(3, m - 1)) * num_envs + e
            traced = rays_as_packet(scenes, e, row, m, origins[i0], dirs[i0], origins[i1], dirs[i1], origins[i2],
                                    dirs[i2], origins[i3], dirs[i3], wp.vec4(1.0), t_max, meters_per_unit,
                                    reflectance, attenuation, out_range, out_power, out_instance, out_semantic)
        if not traced:
            for j in range(m):
                i = (b + j) * num_envs + e
                ray_alone(scenes, e, row + j, origins[i], dirs[i], 1.0, t_max, meters_per_unit, reflectance,
                          attenuation, out_range, out_power, out_instance, out_semantic)

    @wp.kernel(enable_backward=False, module="unique")
    def lidar_kernel(
        scenes: wp.array(dtype=SceneData),
        start: int,
        num_envs: int,
        origins: wp.array(dtype=wp.vec3),
        dirs: wp.array(dtype=wp.vec3),
        ups: wp.array(dtype=wp.vec3),
        sub_offsets: wp.array(dtype=wp.vec3),
        num_sub: int,
        t_max: float,
        meters_per_unit: float,
        reflectance: wp.array(dtype=float),
        attenuation: float,
        out_range: wp.array(dtype=float),
        out_power: wp.array(dtype=float),
        out_instance: wp.array(dtype=wp.uint32),
        out_semantic: wp.array(dtype=wp.uint32),
    ):
        """Launch with dim=(beams in the chunk,); beam = tid + start.

        Inputs: world-space beam origins, unit directions and the sensor's up axis [N]; sub-ray offsets
        [S] (tan of the horizontal and vertical angle off the beam axis, footprint weight, sum 1);
        t_max in scene units; the reflectance per instance id (< 0: the material's albedo luminance).  With
        ``features.packets`` a beam's sub-rays go four at a time as one packet (the scene query's packet_closest)
        where the scene allows it and they are coherent: the same hits as one at a time.
        Outputs [N * S]: range [m] (+inf on a miss), received power, instance id, semantic id.  The scene is
        an array passed on as ``scenes[e]`` (by reference: no 3 KB struct copy per beam, device.cast.cast_kernel);
        beam i belongs to env e = i mod num_envs (warp_rt.live: the envs' beams interleaved, beam b of env e at
        b * num_envs + e, so the same beam of each env runs next while the shared prototype BVHs are in cache;
        one launch; a single scene: num_envs = 1, e = 0), and its outputs go env-major, to rows
        (e * N / num_envs + b) * S + s: each env's hits one contiguous block (beam * S + s for one scene).
        """
        if wp.static(columns):  # a thread per four beams (trace_beams launches that many)
            column_of_four(scenes, wp.tid() + start, num_envs, origins, dirs, t_max, meters_per_unit, reflectance,
                           attenuation, out_range, out_power, out_instance, out_semantic)
            return
        i = wp.tid() + start
        e = i % num_envs
        out0 = (e * (origins.shape[0] // num_envs) + i // num_envs) * num_sub  # this beam's first output row
        o = origins[i]
        d = dirs[i]
        h = wp.vec3(0.0)
        v = wp.vec3(0.0)
        n = int(1)
        if wp.static(sub_rays):
            n = num_sub
            h = wp.cross(ups[i], d)
            if wp.length(h) < _PARALLEL:
                h = wp.cross(wp.vec3(1.0, 0.0, 0.0), d)
            if wp.length(h) < _PARALLEL:
                h = wp.cross(wp.vec3(0.0, 1.0, 0.0), d)
            h = wp.normalize(h)
            v = wp.cross(d, h)
        grouped = False
        if wp.static(packets):
            grouped = n > 1 and packet_scene(scenes[e])
        s = int(0)
        while s < n:
            if wp.static(packets):
                if grouped and n - s > 1:  # sub-rays s .. s + 3 (past the last: the last again) as one packet
                    s2 = wp.min(s + 2, n - 1)
                    s3 = wp.min(s + 3, n - 1)
                    if rays_as_packet(scenes, e, out0 + s, wp.min(4, n - s), o, _sub_dir(d, h, v, sub_offsets[s]), o,
                                      _sub_dir(d, h, v, sub_offsets[s + 1]), o, _sub_dir(d, h, v, sub_offsets[s2]), o,
                                      _sub_dir(d, h, v, sub_offsets[s3]),
                                      wp.vec4(sub_offsets[s][2], sub_offsets[s + 1][2], sub_offsets[s2][2],
                                              sub_offsets[s3][2]),
                                      t_max, meters_per_unit, reflectance, attenuation, out_range, out_power,
                                      out_instance, out_semantic):
                        s += 4
                        continue
            dd = d
            w = float(1.0)
            if wp.static(sub_rays):
                dd = _sub_dir(d, h, v, sub_offsets[s])
                w = sub_offsets[s][2]
            ray_alone(scenes, e, out0 + s, o, dd, w, t_max, meters_per_unit, reflectance, attenuation, out_range,
                      out_power, out_instance, out_semantic)
            s += 1

    return lidar_kernel


@wp.func
def _sub_dir(d: wp.vec3, h: wp.vec3, v: wp.vec3, off: wp.vec3) -> wp.vec3:
    """A sub-ray's unit direction: the beam's d turned by the offset's tangents along h and v."""
    return wp.normalize(d + off[0] * h + off[1] * v)


def sub_ray_offsets(divergence_h_rad: float, divergence_v_rad: float, rings: int) -> np.ndarray:
    """[S, 3] float32 sub-rays over an elliptical Gaussian beam footprint: (tan h, tan v, weight).

    A centre ray and ``rings`` rings of 6, 12, ... rays at radii i / rings of the 1/e^2 half-angles, one
    sample per (roughly) equal area, weighted by the Gaussian irradiance exp(-2 rho^2) (rho = 1 at the
    1/e^2 edge) and normalised to sum 1.  The pattern is point-symmetric, so on one flat surface the
    power-weighted mean range equals the centre ray's to second order in the divergence.
    """
    hh, hv = 0.5 * divergence_h_rad, 0.5 * divergence_v_rad
    rows = [(0.0, 0.0, 1.0)]
    for i in range(1, rings + 1):
        rho = i / rings
        count = 6 * i
        for j in range(count):
            phi = 2.0 * math.pi * j / count
            rows.append((math.tan(rho * hh * math.cos(phi)), math.tan(rho * hv * math.sin(phi)),
                         math.exp(-2.0 * rho * rho)))
    out = np.array(rows, np.float64)
    out[:, 2] /= out[:, 2].sum()
    return out.astype(np.float32)


def trace_beams(dev, origins: np.ndarray, dirs: np.ndarray, ups: np.ndarray, offsets: np.ndarray | None,
                max_range_scene: float, meters_per_unit: float, reflectance: np.ndarray, attenuation_per_m: float,
                features: LidarFeatures, threads: int | None = None) -> dict[str, np.ndarray]:
    """Trace N beams (world origins/directions [N, 3], scene units) with S sub-rays each.

    ``dev``: a DeviceScene, or a list of E of them on one device (warp_rt.live's envs): the beams are then
    interleaved, beam b of env e at input row ``b * E + e``, traced in ``dev[e]``, all in one launch, and their
    results are returned env-major: env e's beam b at output row ``e * N / E + b`` (each env's hits one
    contiguous block).

    Returns range [N, S] float32 metres (+inf: no hit within max range), power [N, S] float32,
    instance_id / semantic_id [N, S] uint32.  Same result for any thread count (no randomness here).
    """
    devs = list(dev) if isinstance(dev, (list, tuple)) else [dev]
    device = devs[0].device
    n = int(origins.shape[0])
    offs = offsets if features.sub_rays and offsets is not None else np.array([[0.0, 0.0, 1.0]], np.float32)
    s = int(offs.shape[0])
    host = str(device).startswith("cpu")

    def upload(a: np.ndarray, dtype):  # float32 copies made here: on the CPU the kernel reads them in place
        return wp.array(np.ascontiguousarray(a, np.float32), dtype=dtype, device=device, copy=not host)

    from ...rendering.accel.wide_bvh import packet_host

    if PACKETS and host and all(packet_host(x.data) for x in devs):  # a kernel of its own: compiled
        features = dataclasses.replace(features, packets=True)  # only where packets pay
    threads_n = n  # one thread a beam; four beams a thread for column packets (one ray a beam)
    if features.packets and s == 1:
        threads_n = len(devs) * (-(-(n // len(devs)) // 4))
    o, d, u, off = (upload(a, wp.vec3) for a in (origins, dirs, ups, offs))
    refl = upload(np.asarray(reflectance).reshape(-1) if len(reflectance) else np.full(1, -1.0), float)
    # every output row is written by the kernel (a miss too): no zeroing
    rng = wp.empty(n * s, dtype=float, device=device)
    pw = wp.empty(n * s, dtype=float, device=device)
    inst = wp.empty(n * s, dtype=wp.uint32, device=device)
    sem = wp.empty(n * s, dtype=wp.uint32, device=device)
    kernel = make_lidar_kernel(features)

    from ...rendering.arrays import struct_array

    scenes = struct_array([x.data for x in devs], SceneData, device)

    def args(start: int) -> list:
        return [scenes, start, len(devs), o, d, u, off, s, float(max_range_scene), float(meters_per_unit), refl,
                float(attenuation_per_m), rng, pw, inst, sem]

    launch_ranges(kernel, threads_n, args, device, threads, MIN_BEAMS_PER_CHUNK, BEAMS_PER_CHUNK)
    return {"range": rng.numpy().reshape(n, s), "power": pw.numpy().reshape(n, s),
            "instance_id": inst.numpy().reshape(n, s), "semantic_id": sem.numpy().reshape(n, s)}
