"""Ray-traced FMCW radar on USD stages: SBR + physical optics, Doppler from motion, FMCW signal chain, CFAR.

API::

    scene = warp_rt.load_stage("street.usda", time=0.0, default_light=False)
    dets = warp_rt.sensors.radar.scan(scene, "/World/Radar", RadarSettings(preset="continental_ars408", time=0.0))
    write_ply("detections.ply", dets)

``dets`` is a numpy structured array (:data:`DETECTION_DTYPE`): ``x y z`` [m] and ``range`` [m],
``azimuth`` / ``elevation`` [rad] in the sensor frame (ROS REP 103: +X forward, +Y left, +Z up, azimuth
counter-clockwise about +Z, as the lidar), ``radial_velocity`` [m/s] (d(range)/dt, negative when
approaching), ``rcs_dbsm`` (from the detection's power by the radar equation), ``snr_db`` (over the
thermal noise of a range-Doppler cell), ``instance_id`` / ``semantic_id`` (of the strongest echo in the
cell, as the renderer's AOVs) and ``bounces`` (1: direct echo; 2, 3: dihedral / trihedral paths and
multipath ghosts).  Elevation (and z) comes from a virtual array with rows in z (``ti_awr1843``: TX2 half a
wavelength up); an azimuth-only array (``continental_ars408``) reports elevation 0 and z 0.

Physics: ``sbr.py`` (ray tubes, PO returns, Fresnel / conductor surfaces, path rates), ``signal.py``
(radar equation, beat signal per virtual antenna, FFTs, CA-CFAR), ``settings.py`` (presets).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...core.errors import SettingsError
from .settings import RadarSettings, RadarSpec, builtin_presets, load_preset
from .signal import DETECTION_DTYPE

__all__ = ["DETECTION_DTYPE", "RadarResult", "RadarSettings", "RadarSpec", "builtin_presets", "load_preset", "scan",
           "scan_frame", "scan_posed", "write_ply"]


@dataclass(frozen=True, eq=False)
class RadarResult:
    """One frame.

    Attributes:
        detections: [D] DETECTION_DTYPE.
        range_doppler: [loops, samples] float32 power summed over the virtual antennas, in units of the
            expected thermal noise of a cell (row loops/2 = 0 m/s; column k = k range bins).
        cube: [M, loops, samples] complex64 ADC samples [sqrt W] (M = tx * rx).
        echoes: the merged scatterers (signal.Echoes) that made the cube.
        spec: the radar.  time: the scan's time code (NaN: the default time).
        sensor_to_world: [4, 4] the sensor's pose (column convention, scene units; rigid).
    """

    detections: np.ndarray
    range_doppler: np.ndarray
    cube: np.ndarray
    echoes: object
    spec: RadarSpec
    time: float
    sensor_to_world: np.ndarray | None = None


#: Fraction of each half extent of the ray grid over which the launched tubes fade out (raised cosine): a
#: hard edge of the illuminated area would radiate like a physical edge (a PO artefact on large surfaces).
FOV_TAPER = 0.1


def _taper(angle: np.ndarray, half: float) -> np.ndarray:
    """1 inside (1 - FOV_TAPER) * half, a raised-cosine fade to 0 at ``half`` [rad]."""
    inner = (1.0 - FOV_TAPER) * half
    x = np.clip((np.abs(angle) - inner) / max(half - inner, 1e-12), 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * x))


def ray_grid(spec: RadarSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(dirs [N, 3], corner_dirs [N, 4, 3], weight [N]) of the launched tubes in the sensor frame: an
    azimuth x elevation grid of tube_spacing_deg cells over the preset's field of view (corner rays at the
    cells' corners, shared by neighbours), each tube's field weighted by the field-of-view taper
    (:data:`FOV_TAPER`)."""
    step = math.radians(spec.tube_spacing_deg)
    half_az, half_el = spec.ray_extent_deg()
    na = max(1, round(2.0 * half_az / spec.tube_spacing_deg))
    ne = max(1, round(2.0 * half_el / spec.tube_spacing_deg))
    az = (np.arange(na) - 0.5 * (na - 1)) * step
    el = (np.arange(ne) - 0.5 * (ne - 1)) * step
    a, e = np.meshgrid(az, el, indexing="ij")
    a, e = a.reshape(-1), e.reshape(-1)

    def direction(aa, ee):
        return np.stack([np.cos(ee) * np.cos(aa), np.cos(ee) * np.sin(aa), np.sin(ee)], axis=-1)

    h = 0.5 * step
    corners = np.stack([direction(a - h, e - h), direction(a + h, e - h), direction(a + h, e + h),
                        direction(a - h, e + h)], axis=1)
    weight = _taper(a, na * 0.5 * step) * _taper(e, ne * 0.5 * step)
    return direction(a, e), corners, weight


class _Sensor:
    """The radar's pose and velocity: a prim of the scene's stage, or a fixed 4x4 sensor-to-world matrix."""

    def __init__(self, scene, sensor, settings: RadarSettings, time: float | None):
        from ..lidar.motion import rigid

        self.stage = None
        if isinstance(sensor, str):
            from ...usd.radar_sensor import RadarSensorStage

            self.stage = RadarSensorStage(scene.source, sensor)
            self.name = sensor
            self.matrix = rigid(self.stage.pose(time, settings.axes))
            self.velocity = self.stage.sensor_velocity(time)
        else:
            m = np.asarray(sensor, np.float64)
            if m.shape != (4, 4) or not np.all(np.isfinite(m)):
                raise SettingsError("radar scan: sensor must be a prim path or a finite 4x4 sensor-to-world matrix")
            self.name = "<pose>"
            self.matrix = rigid(m)
            self.velocity = np.zeros(3)

    def tables(self, scene, time):
        """(permittivity [I], V [I, 3, 3], v0 [I, 3]) per instance id (see sbr.py)."""
        if self.stage is None:
            from .rcs import scene_tables

            return scene_tables(scene, time)
        st = self.stage
        return (st.permittivity_table(scene.instance_paths, time), *st.velocity_tables(scene.instance_paths, time))


def _scan_time(scene, settings: RadarSettings) -> float | None:
    t = settings.time if settings.time is not None else scene.time
    return None if t is None or not math.isfinite(t) else float(t)


def scan_frame(scene, sensor, settings: RadarSettings | None = None, frame: int = 0) -> RadarResult:
    """Scan one frame of the radar in ``scene``.

    Args:
        scene: a :class:`warp_rt.core.scene.Scene`, loaded at the scan time (objects where they are then; their
            velocities are read from the stage around that time).
        sensor: a prim path of the scene's stage (any Xformable; REP 103 axes unless settings.axes is
            "camera"), or a 4x4 sensor-to-world matrix (scene units; a static sensor).
        settings: :class:`RadarSettings`.  frame: the frame index (a different noise draw per frame).

    Raises:
        SettingsError: unknown preset, bad option values.  StageError: missing sensor prim, bad primvars.
    """
    from ...core.scene import Scene

    settings = (settings or RadarSettings()).validate()
    if not isinstance(scene, Scene):
        raise SettingsError(f"radar scan() needs a warp_rt Scene, got {type(scene).__name__}")
    time = _scan_time(scene, settings)
    where = _Sensor(scene, sensor, settings, time)
    attrs = where.stage.omni_radar_attributes(time) if where.stage is not None else {}
    spec = settings.resolve_spec(attrs, where.name)
    return scan_posed(scene, where.matrix, where.velocity, spec, settings, where.tables(scene, time), frame, time)


def scan_posed(scene, matrix: np.ndarray, velocity: np.ndarray, spec: RadarSpec, settings: RadarSettings,
               tables: tuple, frame: int = 0, time: float | None = None) -> RadarResult:
    """One frame of a radar at a given pose (the live scene's entry point; :func:`scan_frame` reads these
    from the stage).

    Args:
        matrix: [4, 4] sensor-to-world (column convention, rigid, scene units).  velocity: [3] the sensor's
            [scene units / s].  spec: the resolved radar.  settings: validated RadarSettings (noise, seed,
            threads, device).  tables: (permittivity [I], V [I, 3, 3], v0 [I, 3]) per instance id (sbr.py).
        time: the scan's time code, None for the default time (reported in RadarResult.time).
    """
    from ...rendering.device import init_warp
    from ...rendering.device_scene import device_scene_for
    from ...rendering.resources import check_device
    from . import signal
    from .sbr import SbrFeatures, trace_tubes

    mpu = float(scene.metrics.meters_per_unit) or 1.0
    dirs_s, corners_s, weight = ray_grid(spec)
    rot, pos = matrix[:3, :3], matrix[:3, 3]
    dirs_w, corners_w = dirs_s @ rot.T, corners_s @ rot.T
    perm, vm, vo = tables
    init_warp()
    check_device(settings.device)
    t_max = min(spec.max_beat_range_m, 2.0 * spec.max_range_m) / mpu
    sc = trace_tubes(device_scene_for(scene, settings.device), np.broadcast_to(pos, dirs_w.shape), dirs_w,
                     np.broadcast_to(pos, corners_w.shape), corners_w, False, pos, velocity, spec.max_bounces,
                     t_max, mpu, spec.wavelength_m, perm, vm, vo, SbrFeatures(), threads=settings.threads)
    back = np.linalg.norm(sc.point - pos[None, :], axis=1) * mpu
    echoes = signal.echoes_from_rcs(spec, sc.sqrt_rcs * weight[sc.tube], sc.path_m, back, sc.dldt_mps, sc.tx_dir @ rot,
                                    sc.rx_dir @ rot, sc.instance_id, sc.semantic_id, sc.bounces)
    echoes = signal.merge_echoes(spec, echoes)
    rng = np.random.default_rng([settings.seed, frame])
    cube = signal.synthesize(spec, echoes, settings.noise, rng)
    dets, rd_map = signal.detect(spec, signal.range_doppler(spec, cube), settings.noise, echoes)
    return RadarResult(dets, rd_map.astype(np.float32), cube, echoes, spec, float("nan") if time is None else time,
                       np.array(matrix, np.float64))


def scan(scene, sensor, settings: RadarSettings | None = None, frame: int = 0) -> np.ndarray:
    """The detections of one frame (:data:`DETECTION_DTYPE`); see :func:`scan_frame`."""
    return scan_frame(scene, sensor, settings, frame).detections


def write_ply(path, detections: np.ndarray, binary: bool = True, comments: tuple[str, ...] = ()) -> None:
    """Write detections as a PLY vertex element, atomically (the lidar's writer)."""
    from ..lidar.output import write_ply as _write

    _write(path, detections, binary=binary, comments=comments)
