"""Shooting and bouncing rays (Ling, Chou and Lee 1989) with a physical-optics return at every bounce.

A dense grid of ray tubes leaves the antenna (``point`` launch: a fan of directions, tube width
growing with the unfolded path length) or a plane (``plane`` launch: parallel rays, an incident plane
wave, for RCS against closed forms).  Each tube is traced through up to ``max_bounces`` specular
reflections.  At every hit the physical-optics field that the tube's footprint radiates back to the
receiver is recorded as one scatterer (scalar PO, Kirchhoff obliquity):

    sqrt_rcs = sqrt(4 pi) / lambda * Gamma_1 ... Gamma_b * (1 + (n.s) / (n.(-d))) / 2
               * w_u w_v * sinc(q_u w_u / 2) * sinc(q_v w_v / 2)

with ``w_u x w_v`` the tube's cross-section [m] (perpendicular to the ray), ``q`` the phase gradient of
the round trip across it (the exact integral of a linear phase over the tube's footprint, so a flat
plate gives its sinc lobe at any tube size), ``s`` the unit vector back to the receiver, and the
path length ``L`` [m] (launch -> hits -> receiver) for the carrier phase ``exp(-j 2 pi L / lambda)``
(applied on the host).  Normal incidence on a plate of area A gives sqrt_rcs = sqrt(4 pi) A / lambda,
sigma = 4 pi A^2 / lambda^2.  The return path is tested for occlusion (shadowing).

Surfaces: perfect conductors (Gamma = -1) or dielectrics of relative permittivity eps_r (lossless;
Gamma = the mean of the TE and TM Fresnel coefficients, both -> -1 as eps_r -> inf); transmitted
power is dropped.  Per instance id: eps_r from ``primvars:warp_rt:radarPermittivity``; none authored:
the material class (metallic >= 0.5: conductor; opacity < 1: glass 6.31; else concrete 5.24; ITU-R
P.2040-1 Table 3).  Tube divergence after curved reflectors is not tracked (exact for planar facets).

Doppler: every instance has a rigid velocity field v(x) = V x + v0 [scene units / s] (host side, from
the prim's transforms around the scan time); the kernel returns dL/dt [m/s] of each scatterer's path,
the sensor's own velocity included.  radial_velocity = (dL/dt) / 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ...device.types import Hit, SceneData, Surface
from ...parallel import launch_ranges

TUBES_PER_CHUNK = 16384
MIN_TUBES_PER_CHUNK = 1024
#: Permittivity sentinel of the table: < 0 = perfect conductor; 0 = none authored (material class default).
PEC = -1.0
EPS_GLASS = 6.31  # ITU-R P.2040-1 Table 3, glass (0.1-100 GHz)
EPS_CONCRETE = 5.24  # ITU-R P.2040-1 Table 3, concrete (1-100 GHz)
_EPS_GLASS = wp.constant(EPS_GLASS)
_EPS_CONCRETE = wp.constant(EPS_CONCRETE)
_SQRT_4PI = wp.constant(3.5449077018110318)


@dataclass(frozen=True)
class SbrFeatures:
    """Kernel switches (frozen: the cache key)."""

    timed: bool = False  # the scene has motion keys: trace with objects posed at ``time``


def make_radar_traversal(features: SbrFeatures):
    """(intersect, occluded, surface) @wp.funcs: the one place the radar calls the scene traversal.

    Each takes ``(scene, o, d, t_max, time)`` (surface: ``(scene, hit, o, d, time)``).
    """
    from ...device.motion import make_timed_traversal, resolve_surface_at
    from ...device.traverse import resolve_surface

    intersect, occluded = make_timed_traversal(features)
    timed = bool(features.timed)

    @wp.func
    def surface(scene: wp.ref[SceneData], hit: Hit, o: wp.vec3, d: wp.vec3, time: float) -> Surface:
        if wp.static(timed):
            return resolve_surface_at(scene, hit, o, d, time)
        return resolve_surface(scene, hit, o, d)

    return intersect, occluded, surface


@wp.func
def _sinc(x: float) -> float:
    if wp.abs(x) < 1.0e-4:
        return 1.0 - x * x / 6.0
    return wp.sin(x) / x


@wp.func
def fresnel_gamma(cos_i: float, eps: float) -> float:
    """Mean of the TE and TM amplitude reflection coefficients (TM with the sign that -> -1 for a conductor)."""
    if eps < 0.0:
        return -1.0
    c = wp.clamp(cos_i, 0.0, 1.0)
    s2 = 1.0 - c * c
    root = wp.sqrt(wp.max(eps - s2, 0.0))
    r_te = (c - root) / (c + root)
    r_tm = (root - eps * c) / (root + eps * c)
    return 0.5 * (r_te + r_tm)


_KERNELS: dict = {}


def make_sbr_kernel(features: SbrFeatures):
    """The SBR kernel for ``features`` (cached)."""
    if features in _KERNELS:
        return _KERNELS[features]
    intersect, occluded, surface = make_radar_traversal(features)

    @wp.kernel(enable_backward=False, module="unique")
    def sbr_kernel(
        scenes: wp.array(dtype=SceneData),
        start: int,
        origins: wp.array(dtype=wp.vec3),
        dirs: wp.array(dtype=wp.vec3),
        axis_u: wp.array(dtype=wp.vec3),
        width_rate: wp.array(dtype=wp.vec2),
        width0: float,
        plane: int,
        receiver: wp.vec3,
        receiver_velocity: wp.vec3,
        max_bounces: int,
        t_max: float,
        time: float,
        mpu: float,
        wavenumber: float,
        permittivity: wp.array(dtype=float),
        vel_matrix: wp.array(dtype=wp.mat33),
        vel_offset: wp.array(dtype=wp.vec3),
        out_amp: wp.array(dtype=float),
        out_path: wp.array(dtype=float),
        out_dldt: wp.array(dtype=float),
        out_point: wp.array(dtype=wp.vec3),
        out_tx_dir: wp.array(dtype=wp.vec3),
        out_rx_dir: wp.array(dtype=wp.vec3),
        out_instance: wp.array(dtype=wp.uint32),
        out_semantic: wp.array(dtype=wp.uint32),
    ):
        """dim = (tubes in the chunk,); tube = tid + start; outputs [tubes * max_bounces], row tube * B + b.

        plane = 1: parallel tubes of width width0 [m], the receiver far along -dirs (plane wave back to the
        launch plane; ``receiver`` is unused).  plane = 0: tubes from the antenna ``receiver``; width =
        width0 + width_rate * (unfolded path [m]).  A row with out_amp 0 and out_path 0 is no scatterer.
        """
        i = wp.tid() + start
        o = origins[i]
        d = dirs[i]
        eu = axis_u[i]
        ev = wp.cross(d, eu)
        d0 = d
        o0 = o
        path = float(0.0)  # unfolded launch -> current hit [m]
        gam = float(1.0)
        acc = float(0.0)  # sum over earlier bounces of v_j . (d_in - d_out) [m/s]
        rate = width_rate[i]
        for b in range(max_bounces):
            row = i * max_bounces + b
            out_amp[row] = 0.0
            out_path[row] = 0.0
        for b in range(max_bounces):
            hit = intersect(scenes[0], o, d, t_max, time)
            if hit.obj < 0:
                break
            surf = surface(scenes[0], hit, o, d, time)
            x = surf.p
            path = path + hit.t * mpu
            n = surf.ng
            if wp.dot(n, d) > 0.0:
                n = -n
            cos_i = -wp.dot(n, d)
            iid = int(surf.instance_id)
            eps = float(0.0)
            if iid < permittivity.shape[0]:
                eps = permittivity[iid]
            if eps == 0.0:
                mat = scenes[0].mat.materials[surf.material]
                eps = _EPS_CONCRETE
                if mat.metallic >= 0.5:
                    eps = -1.0
                elif mat.opacity < 1.0:
                    eps = _EPS_GLASS
            g = fresnel_gamma(cos_i, eps)
            v = wp.vec3(0.0)
            if iid < vel_matrix.shape[0]:
                v = (vel_matrix[iid] * x + vel_offset[iid]) * mpu
            # ---- the PO return of this footprint toward the receiver -----------------------------------
            s = -d0
            back = wp.dot(x - o0, d0) * mpu
            if plane == 0:
                s = receiver - x
                back = wp.length(s) * mpu
                s = wp.normalize(s)
            ns = wp.dot(n, s)
            xo = x + surf.offset * n
            row = i * max_bounces + b
            if ns > 0.0 and cos_i > 1.0e-6 and not occluded(scenes[0], xo, s, back / mpu - surf.offset, time):
                wu = width0 + rate[0] * path
                wv = width0 + rate[1] * path
                a = 1.0 - wp.dot(s, d)
                qu = wavenumber * (wp.dot(n, eu) / cos_i * a - wp.dot(s, eu))
                qv = wavenumber * (wp.dot(n, ev) / cos_i * a - wp.dot(s, ev))
                oblique = 0.5 * (1.0 + ns / cos_i)
                amp = _SQRT_4PI * wavenumber / (2.0 * wp.pi) * gam * g * oblique * wu * wv
                amp = amp * _sinc(0.5 * qu * wu) * _sinc(0.5 * qv * wv)
                out_amp[row] = amp
                out_path[row] = path + back
                dl = acc + wp.dot(v, d - s)
                if plane == 0:
                    dl = dl + wp.dot(receiver_velocity, s - d0)
                out_dldt[row] = dl
                out_point[row] = x
                out_tx_dir[row] = d0
                out_rx_dir[row] = -s
                out_instance[row] = surf.instance_id
                out_semantic[row] = surf.semantic_id
            # ---- specular bounce ---------------------------------------------------------------------
            gam = gam * g
            r = d - 2.0 * wp.dot(d, n) * n
            acc = acc + wp.dot(v, d - r)
            eu = eu - 2.0 * wp.dot(eu, n) * n
            ev = ev - 2.0 * wp.dot(ev, n) * n
            d = wp.normalize(r)
            o = xo

    _KERNELS[features] = sbr_kernel
    return sbr_kernel


@dataclass(frozen=True, eq=False)
class Scatterers:
    """The PO returns of one trace, one row per (tube, bounce) that reached the receiver.

    Attributes:
        sqrt_rcs: [K] float64 real amplitude [m] (sign = the reflection coefficients' product); the
            complex return is sqrt_rcs * exp(-j 2 pi path / lambda).
        path_m: [K] float64 launch -> hits -> receiver [m] (point launch: 2 x range for a direct echo).
        out_path_m: [K] launch -> last hit [m]; back_m = path_m - out_path_m.
        dldt_mps: [K] d(path)/dt [m/s] (2 x radial velocity for a direct echo).
        point: [K, 3] last hit (world, scene units); tx_dir / rx_dir: [K, 3] unit directions of the
            first leg (leaving the antenna) and of the antenna -> last hit leg.
        bounces: [K] uint8, 1 = direct echo.  instance_id, semantic_id: [K] uint32.
    """

    sqrt_rcs: np.ndarray
    path_m: np.ndarray
    dldt_mps: np.ndarray
    point: np.ndarray
    tx_dir: np.ndarray
    rx_dir: np.ndarray
    bounces: np.ndarray
    instance_id: np.ndarray
    semantic_id: np.ndarray

    def complex_rcs(self, wavelength_m: float) -> complex:
        """sum sqrt_rcs exp(-j 2 pi path / lambda): the coherent sqrt of the RCS [m] (plane launch)."""
        return complex(np.sum(self.sqrt_rcs * np.exp(-2j * np.pi * self.path_m / wavelength_m)))


def trace_tubes(dev, origins: np.ndarray, dirs: np.ndarray, axis_u: np.ndarray, width_rate: np.ndarray,
                width0_m: float, plane: bool, receiver: np.ndarray, receiver_velocity: np.ndarray,
                max_bounces: int, t_max: float, mpu: float, wavelength_m: float, permittivity: np.ndarray,
                vel_matrix: np.ndarray, vel_offset: np.ndarray, features: SbrFeatures, time: float = 0.0,
                threads: int | None = None) -> Scatterers:
    """Trace N tubes (world origins / unit directions [N, 3], scene units) and gather their returns.

    Args:
        axis_u: [N, 3] a unit vector perpendicular to each direction (the tube's first cross axis).
        width_rate: [N, 2] tube widths per metre of path along axis_u and d x axis_u [m/m] (point launch).
        width0_m: tube width at the launch [m] (plane launch), 0 for a point launch.
        permittivity: [I] per instance id (see module docstring); vel_matrix [I, 3, 3], vel_offset [I, 3].
    Same result for any thread count (no randomness; each tube writes its own rows).
    """
    device = dev.device
    n = int(origins.shape[0])
    nb = int(max_bounces)

    def arr(a, dtype, shape_last=3):
        return wp.array(np.ascontiguousarray(a, np.float32), dtype=dtype, device=device)

    o, d, u = arr(origins, wp.vec3), arr(dirs, wp.vec3), arr(axis_u, wp.vec3)
    wr = arr(width_rate, wp.vec2)
    perm = arr(permittivity if len(permittivity) else np.zeros(1), float)
    vm = arr(vel_matrix if len(vel_matrix) else np.zeros((1, 3, 3)), wp.mat33)
    vo = arr(vel_offset if len(vel_offset) else np.zeros((1, 3)), wp.vec3)
    m = n * nb
    outs = [wp.zeros(m, dtype=float, device=device) for _ in range(3)]
    outs += [wp.zeros(m, dtype=wp.vec3, device=device) for _ in range(3)]
    outs += [wp.zeros(m, dtype=wp.uint32, device=device) for _ in range(2)]
    kernel = make_sbr_kernel(features)
    scenes = dev.data_array()
    rx = wp.vec3(*np.asarray(receiver, np.float32).tolist())
    rv = wp.vec3(*np.asarray(receiver_velocity, np.float32).tolist())

    def args(start: int) -> list:
        return [scenes, start, o, d, u, wr, float(width0_m), int(bool(plane)), rx, rv, nb, float(t_max), float(time),
                float(mpu), float(2.0 * np.pi / wavelength_m), perm, vm, vo, *outs]

    if n:
        launch_ranges(kernel, n, args, device, threads, MIN_TUBES_PER_CHUNK, TUBES_PER_CHUNK)
    amp, path, dldt, point, txd, rxd, inst, sem = (a.numpy() for a in outs)
    keep = np.nonzero(path > 0.0)[0]
    bounce = (keep % nb + 1).astype(np.uint8)
    return Scatterers(amp[keep].astype(np.float64), path[keep].astype(np.float64), dldt[keep].astype(np.float64),
                      point[keep].astype(np.float64), txd[keep].astype(np.float64), rxd[keep].astype(np.float64),
                      bounce, inst[keep], sem[keep])


def orthonormal_axis(dirs: np.ndarray, up: np.ndarray) -> np.ndarray:
    """[N, 3] unit vectors perpendicular to dirs, horizontal w.r.t. ``up`` where possible."""
    u = np.cross(up[None, :], dirs)
    bad = np.linalg.norm(u, axis=1) < 1e-6
    if np.any(bad):
        u[bad] = np.cross(np.array([1.0, 0.0, 0.0]), dirs[bad])
        bad2 = np.linalg.norm(u, axis=1) < 1e-6
        u[bad2] = np.cross(np.array([0.0, 1.0, 0.0]), dirs[bad2])
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def plane_wave_tubes(direction, center, extent_m: float, spacing_m: float) -> tuple[np.ndarray, np.ndarray,
                                                                                     np.ndarray]:
    """A square grid of parallel tubes covering ``extent_m`` x ``extent_m`` around the line through
    ``center`` along ``direction``, starting ``extent_m`` before it: (origins, dirs, axis_u), each [N, 3]."""
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    u = orthonormal_axis(d[None], np.array([0.0, 0.0, 1.0]))[0]
    v = np.cross(d, u)
    k = max(1, int(np.ceil(extent_m / spacing_m)))
    c = (np.arange(k) - 0.5 * (k - 1)) * spacing_m
    gu, gv = np.meshgrid(c, c, indexing="ij")
    start = np.asarray(center, np.float64) - extent_m * d
    origins = start + gu.reshape(-1, 1) * u + gv.reshape(-1, 1) * v
    return origins, np.broadcast_to(d, origins.shape).copy(), np.broadcast_to(u, origins.shape).copy()
