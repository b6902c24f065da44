"""Shooting and bouncing rays (Ling, Chou and Lee 1989) with a physical-optics return at every bounce.

A dense grid of ray tubes leaves the antenna (``point`` launch: a fan of directions) or a plane
(``plane`` launch: parallel rays, an incident plane wave, for RCS against closed forms).  A tube is its
centre ray and four corner rays; adjacent tubes share their corner rays.  Each tube is traced through up
to ``max_bounces`` specular reflections (the corner rays mirrored in the tangent plane at the centre
ray's hit).  At every hit the physical-optics field that the tube's footprint radiates back to the
receiver is recorded as one scatterer (scalar PO, Kirchhoff obliquity):

    sqrt_rcs = sqrt(4 pi) / lambda * Gamma_1 ... Gamma_b * (n.(-d) + n.s) / 2 * int_footprint exp(j q.x') dA

with the footprint the quadrilateral where the corner rays meet the tangent plane, ``q`` the in-plane
phase gradient k (d - s) of the round trip (the integral is exact for that linear phase, by the
divergence theorem; and since neighbours share corners, the footprints tile a plane exactly: a flat
plate gives its sinc lobe and a large flat wall at grazing incidence no spurious return), ``s`` the unit
vector back to the receiver, and the path length ``L`` [m] (launch -> hits -> receiver) for the carrier
phase ``exp(-j 2 pi L / lambda)`` (applied on the host).  Normal incidence on a plate of area A gives
sqrt_rcs = sqrt(4 pi) A / lambda, sigma = 4 pi A^2 / lambda^2.  The return path is tested for occlusion.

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

from ...rendering.device.types import SceneData
from ...rendering.parallel import launch_ranges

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
    """(intersect, occluded, surface) @wp.funcs of the one scene query (rendering.accel.device.query), posed at
    ``time`` when the scene moves.  intersect: ``(scene, o, d, t_max, time)``; occluded: ``(scene, o, d, t_max,
    time, light)`` (light -1: no light's shadow link); surface: ``(scene, hit, o, d, time)``.
    """
    from ...rendering.accel.device.query import make_scene_query

    query = make_scene_query(timed=bool(features.timed))
    return query.intersect, query.occluded, query.resolve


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


@wp.func
def plane_hit(o: wp.vec3, d: wp.vec3, x: wp.vec3, n: wp.vec3) -> wp.vec4:
    """Where the ray o + t d meets the plane through x with normal n: (point, 1) or (o, 0) when it does not
    (parallel, or behind the origin)."""
    dn = wp.dot(d, n)
    if wp.abs(dn) < 1.0e-9:
        return wp.vec4(o[0], o[1], o[2], 0.0)
    t = wp.dot(x - o, n) / dn
    if t < 0.0:
        return wp.vec4(o[0], o[1], o[2], 0.0)
    p = o + t * d
    return wp.vec4(p[0], p[1], p[2], 1.0)


@wp.func
def _edge_term(a: wp.vec2, b: wp.vec2, q: wp.vec2, sgn: float) -> wp.vec2:
    """(q . n_out) |e| exp(j q . midpoint) sinc(q . e / 2) of the polygon edge a -> b (complex as vec2)."""
    e = b - a
    nn = sgn * wp.vec2(e[1], -e[0])
    ph = wp.dot(q, 0.5 * (a + b))
    w = wp.dot(q, nn) * _sinc(0.5 * wp.dot(q, e))
    return wp.vec2(w * wp.cos(ph), w * wp.sin(ph))


@wp.func
def quad_integral(p0: wp.vec3, p1: wp.vec3, p2: wp.vec3, p3: wp.vec3, x: wp.vec3, n: wp.vec3,
                  g: wp.vec3) -> wp.vec2:
    """int over the planar quadrilateral p0 p1 p2 p3 of exp(j g . (x' - x)) dA [m^2] (complex as vec2).

    Exact for a linear phase (divergence theorem: the sum over the edges of (q . n_out) |e| exp(j q . m)
    sinc(q . e / 2), times -j / |q|^2, with q the in-plane part of g); area x exp(j q . centroid) when
    |q| times the size is below 1e-2.
    """
    e1 = p1 - p0 - wp.dot(p1 - p0, n) * n
    if wp.length(e1) < 1.0e-20:
        e1 = p2 - p0 - wp.dot(p2 - p0, n) * n
    e1 = wp.normalize(e1)
    e2 = wp.cross(n, e1)
    a0 = wp.vec2(wp.dot(p0 - x, e1), wp.dot(p0 - x, e2))
    a1 = wp.vec2(wp.dot(p1 - x, e1), wp.dot(p1 - x, e2))
    a2 = wp.vec2(wp.dot(p2 - x, e1), wp.dot(p2 - x, e2))
    a3 = wp.vec2(wp.dot(p3 - x, e1), wp.dot(p3 - x, e2))
    q = wp.vec2(wp.dot(g, e1), wp.dot(g, e2))
    area2 = (a0[0] * a1[1] - a1[0] * a0[1]) + (a1[0] * a2[1] - a2[0] * a1[1]) \
        + (a2[0] * a3[1] - a3[0] * a2[1]) + (a3[0] * a0[1] - a0[0] * a3[1])
    sgn = wp.where(area2 < 0.0, -1.0, 1.0)
    size = wp.max(wp.max(wp.length(a2 - a0), wp.length(a3 - a1)), 1.0e-30)
    qq = wp.dot(q, q)
    if wp.sqrt(qq) * size < 1.0e-2:
        c = 0.25 * (a0 + a1 + a2 + a3)
        ph = wp.dot(q, c)
        return 0.5 * wp.abs(area2) * wp.vec2(wp.cos(ph), wp.sin(ph))
    f = _edge_term(a0, a1, q, sgn) + _edge_term(a1, a2, q, sgn) + _edge_term(a2, a3, q, sgn) \
        + _edge_term(a3, a0, q, sgn)
    return wp.vec2(f[1], -f[0]) / qq  # -j f / |q|^2


@wp.func
def _reflect_point(o: wp.vec3, x: wp.vec3, n: wp.vec3) -> wp.vec3:
    return o - 2.0 * wp.dot(o - x, n) * n


@wp.func
def _reflect_dir(d: wp.vec3, n: wp.vec3) -> wp.vec3:
    return d - 2.0 * wp.dot(d, n) * n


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
        corner_o: wp.array(dtype=wp.vec3),
        corner_d: wp.array(dtype=wp.vec3),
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
        out_amp: wp.array(dtype=wp.vec2),
        out_path: wp.array(dtype=float),
        out_dldt: wp.array(dtype=float),
        out_point: wp.array(dtype=wp.vec3),
        out_tx_dir: wp.array(dtype=wp.vec3),
        out_rx_dir: wp.array(dtype=wp.vec3),
        out_instance: wp.array(dtype=wp.uint32),
        out_semantic: wp.array(dtype=wp.uint32),
    ):
        """dim = (tubes in the chunk,); tube = tid + start; outputs [tubes * max_bounces], row tube * B + b.

        A tube is its centre ray (origins, dirs) and its four corner rays (corner_o / corner_d, rows 4 i ..
        4 i + 3, in order around the tube), all in scene units.  plane = 1: the receiver is far along -dirs
        (a plane wave back to the launch plane; ``receiver`` unused); plane = 0: at ``receiver``.  A row with
        out_path 0 is no scatterer.
        """
        i = wp.tid() + start
        o = origins[i]
        d = dirs[i]
        co0 = corner_o[4 * i]
        co1 = corner_o[4 * i + 1]
        co2 = corner_o[4 * i + 2]
        co3 = corner_o[4 * i + 3]
        cd0 = corner_d[4 * i]
        cd1 = corner_d[4 * i + 1]
        cd2 = corner_d[4 * i + 2]
        cd3 = corner_d[4 * i + 3]
        d0 = d
        o0 = o
        path = float(0.0)  # unfolded launch -> current hit [m]
        gam = float(1.0)
        acc = float(0.0)  # sum over earlier bounces of v_j . (d_in - d_out) [m/s]
        for b in range(max_bounces):
            row = i * max_bounces + b
            out_amp[row] = wp.vec2(0.0)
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
            # the tube's footprint on the tangent plane: where its corner rays meet it
            h0 = plane_hit(co0, cd0, x, n)
            h1 = plane_hit(co1, cd1, x, n)
            h2 = plane_hit(co2, cd2, x, n)
            h3 = plane_hit(co3, cd3, x, n)
            p0 = wp.vec3(h0[0], h0[1], h0[2])
            p1 = wp.vec3(h1[0], h1[1], h1[2])
            p2 = wp.vec3(h2[0], h2[1], h2[2])
            p3 = wp.vec3(h3[0], h3[1], h3[2])
            whole = h0[3] * h1[3] * h2[3] * h3[3] > 0.5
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
            if whole and ns > 0.0 and cos_i > 1.0e-6 and not occluded(scenes[0], xo, s, back / mpu - surf.offset,
                                                                      time, -1):
                f = quad_integral(p0, p1, p2, p3, x, n, (wavenumber * mpu) * (d - s))  # [scene units^2]
                scale = _SQRT_4PI * wavenumber / (2.0 * wp.pi) * gam * g * 0.5 * (cos_i + ns) * mpu * mpu
                out_amp[row] = scale * f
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
            # ---- specular bounce: the centre and corner rays mirrored in the tangent plane --------------
            gam = gam * g
            r = _reflect_dir(d, n)
            acc = acc + wp.dot(v, d - r)
            d = wp.normalize(r)
            o = xo
            co0 = wp.where(h0[3] > 0.5, p0, _reflect_point(co0, x, n))
            co1 = wp.where(h1[3] > 0.5, p1, _reflect_point(co1, x, n))
            co2 = wp.where(h2[3] > 0.5, p2, _reflect_point(co2, x, n))
            co3 = wp.where(h3[3] > 0.5, p3, _reflect_point(co3, x, n))
            cd0 = _reflect_dir(cd0, n)
            cd1 = _reflect_dir(cd1, n)
            cd2 = _reflect_dir(cd2, n)
            cd3 = _reflect_dir(cd3, n)

    _KERNELS[features] = sbr_kernel
    return sbr_kernel


@dataclass(frozen=True, eq=False)
class Scatterers:
    """The PO returns of one trace, one row per (tube, bounce) that reached the receiver.

    Attributes:
        sqrt_rcs: [K] complex128 amplitude [m] (the reflection coefficients and the footprint integral); the
            complex return is sqrt_rcs * exp(-j 2 pi path / lambda).
        path_m: [K] float64 launch -> hits -> receiver [m] (point launch: 2 x range for a direct echo).
        out_path_m: [K] launch -> last hit [m]; back_m = path_m - out_path_m.
        dldt_mps: [K] d(path)/dt [m/s] (2 x radial velocity for a direct echo).
        point: [K, 3] last hit (world, scene units); tx_dir / rx_dir: [K, 3] unit directions of the
            first leg (leaving the antenna) and of the antenna -> last hit leg.
        bounces: [K] uint8, 1 = direct echo.  instance_id, semantic_id: [K] uint32.
        tube: [K] int64 the launched tube each row came from.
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
    tube: np.ndarray

    def complex_rcs(self, wavelength_m: float) -> complex:
        """sum sqrt_rcs exp(-j 2 pi path / lambda): the coherent sqrt of the RCS [m] (plane launch)."""
        return complex(np.sum(self.sqrt_rcs * np.exp(-2j * np.pi * self.path_m / wavelength_m)))


def trace_tubes(dev, origins: np.ndarray, dirs: np.ndarray, corner_o: np.ndarray, corner_d: np.ndarray,
                plane: bool, receiver: np.ndarray, receiver_velocity: np.ndarray, max_bounces: int, t_max: float,
                mpu: float, wavelength_m: float, permittivity: np.ndarray, vel_matrix: np.ndarray,
                vel_offset: np.ndarray, features: SbrFeatures, time: float = 0.0,
                threads: int | None = None) -> Scatterers:
    """Trace N tubes (world origins / unit directions [N, 3], scene units) and gather their returns.

    Args:
        corner_o, corner_d: [N, 4, 3] origins and directions of each tube's four corner rays, in order
            around the tube (adjacent tubes share corner rays, so their footprints tile a plane exactly).
        plane: True for a plane-wave launch (receiver far along -dirs), False for rays from ``receiver``.
        permittivity: [I] per instance id (see module docstring); vel_matrix [I, 3, 3], vel_offset [I, 3].
    Same result for any thread count (no randomness; each tube writes its own rows).
    """
    device = dev.device
    n = int(origins.shape[0])
    nb = int(max_bounces)

    def arr(a, dtype):
        return wp.array(np.ascontiguousarray(a, np.float32), dtype=dtype, device=device)

    o, d = arr(origins, wp.vec3), arr(dirs, wp.vec3)
    co, cd = arr(np.reshape(corner_o, (-1, 3)), wp.vec3), arr(np.reshape(corner_d, (-1, 3)), wp.vec3)
    perm = arr(permittivity if len(permittivity) else np.zeros(1), float)
    vm = arr(vel_matrix if len(vel_matrix) else np.zeros((1, 3, 3)), wp.mat33)
    vo = arr(vel_offset if len(vel_offset) else np.zeros((1, 3)), wp.vec3)
    m = n * nb
    outs = [wp.zeros(m, dtype=wp.vec2, device=device)] + [wp.zeros(m, dtype=float, device=device) for _ in range(2)]
    outs += [wp.zeros(m, dtype=wp.vec3, device=device) for _ in range(3)]
    outs += [wp.zeros(m, dtype=wp.uint32, device=device) for _ in range(2)]
    kernel = make_sbr_kernel(features)
    scenes = dev.data_array()
    rx = wp.vec3(*np.asarray(receiver, np.float32).tolist())
    rv = wp.vec3(*np.asarray(receiver_velocity, np.float32).tolist())

    def args(start: int) -> list:
        return [scenes, start, o, d, co, cd, int(bool(plane)), rx, rv, nb, float(t_max), float(time), float(mpu),
                float(2.0 * np.pi / wavelength_m), perm, vm, vo, *outs]

    if n:
        launch_ranges(kernel, n, args, device, threads, MIN_TUBES_PER_CHUNK, TUBES_PER_CHUNK)
    amp, path, dldt, point, txd, rxd, inst, sem = (a.numpy() for a in outs)
    keep = np.nonzero(path > 0.0)[0]
    bounce = (keep % nb + 1).astype(np.uint8)
    amp = amp[keep].astype(np.float64)
    return Scatterers(amp[:, 0] + 1j * amp[:, 1], path[keep].astype(np.float64), dldt[keep].astype(np.float64),
                      point[keep].astype(np.float64), txd[keep].astype(np.float64), rxd[keep].astype(np.float64),
                      bounce, inst[keep], sem[keep], (keep // nb).astype(np.int64))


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
                                                                                     np.ndarray, np.ndarray]:
    """A square grid of parallel tubes of width ``spacing_m`` covering ``extent_m`` x ``extent_m`` around the
    line through ``center`` along ``direction``, starting ``extent_m`` before it: (origins [N, 3], dirs [N, 3],
    corner_o [N, 4, 3], corner_d [N, 4, 3])."""
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    u = orthonormal_axis(d[None], np.array([0.0, 0.0, 1.0]))[0]
    v = np.cross(d, u)
    k = max(1, int(np.ceil(extent_m / spacing_m)))
    c = (np.arange(k) - 0.5 * (k - 1)) * spacing_m
    gu, gv = np.meshgrid(c, c, indexing="ij")
    start = np.asarray(center, np.float64) - extent_m * d
    origins = start + gu.reshape(-1, 1) * u + gv.reshape(-1, 1) * v
    h = 0.5 * spacing_m
    offsets = np.array([-h * u - h * v, h * u - h * v, h * u + h * v, -h * u + h * v])  # around the tube
    corner_o = origins[:, None, :] + offsets[None, :, :]
    dirs = np.broadcast_to(d, origins.shape).copy()
    return origins, dirs, corner_o, np.broadcast_to(d, corner_o.shape).copy()
