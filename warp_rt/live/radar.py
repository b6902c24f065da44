"""The radar of a live scene: ``live.radar(prim, RadarSettings(...))`` -> :class:`LiveRadar`.

A scan reads the env's registered Scene (LiveScene.env_scene, its device tables: no upload) through the batch
radar (``warp_rt.sensors.radar.scan_posed``), so a live scan is the batch scan of the stage with those poses
authored.  Doppler comes from the live scene's motion: the velocity of every object and of the sensor is the
difference of its transform between this env's previous scan and this one, over ``step_s`` seconds (default
one radar frame, 1 / frame_rate_hz):

    [V | v0] = (M_now - M_prev) M_now^-1 / step_s      (the point x moves at V x + v0, as usd.velocity's field)

The first scan of an env has no previous one: everything is static (velocity 0), as a stage scanned at its
default time.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..core.errors import SettingsError


class LiveRadar:
    """``scan(env)`` -> DETECTION_DTYPE detections (sensor frame, REP 103), ``scan_all()`` -> one per env.

    ``path``: the sensor prim (opened once; a radar under a moved prim follows it, its pose left-multiplied by
    the prim's move, as the live lidar's), or a fixed 4x4 sensor-to-world matrix (scene units, column
    convention).  Detections are in the sensor frame, so no env offset applies.
    """

    def __init__(self, live, path, settings=None, step_s: float | None = None):
        from ..sensors.radar import RadarSettings, _scan_time, _Sensor

        settings = (settings or RadarSettings()).validate()
        if settings.device != live.device:
            settings = dataclasses.replace(settings, device=live.device)
        self.live, self.settings = live, settings
        self.time = _scan_time(live.scene, settings)
        where = _Sensor(live.scene, path, settings, self.time)  # StageError naming a missing prim; a 4x4 pose
        self.path = path if isinstance(path, str) else None  # a fixed pose follows no prim
        attrs = where.stage.omni_radar_attributes(self.time) if where.stage is not None else {}
        self.spec = settings.resolve_spec(attrs, where.name)
        self.pose0 = where.matrix
        self.permittivity = where.tables(live.scene, self.time)[0]
        if step_s is None:
            step_s = 1.0 / self.spec.frame_rate_hz
        if isinstance(step_s, bool) or not isinstance(step_s, (int, float)) or not math.isfinite(step_s) \
                or step_s <= 0:
            raise SettingsError(f"live radar: step_s must be a finite number of seconds > 0, got {step_s!r}")
        self.step_s = float(step_s)
        self._prev: dict = {}  # env -> (instance o2w [N, 4, 4], shape o2w [S, 4, 4], sensor pose [4, 4])
        self._frames: dict = {}  # env -> scans so far (the noise draw of the next)

    def _pose(self, k: int) -> np.ndarray:
        from ..sensors.lidar.motion import rigid

        move = None if self.path is None else self.live.sensor_move(self.path, k)
        return self.pose0 if move is None else rigid(move @ self.pose0)

    def _velocity_tables(self, k: int, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(V [I, 3, 3], v0 [I, 3], sensor velocity [3]) [scene units / s] from env k's previous scan."""
        scene = self.live.scene
        size = max(scene.instance_paths) + 1 if scene.instance_paths else 1
        vm = np.zeros((size, 3, 3), np.float32)
        vo = np.zeros((size, 3), np.float32)
        prev = self._prev.get(k)
        if prev is None:
            return vm, vo, np.zeros(3)
        now = (self.live.inst_o2w[k], self.live.shape_o2w[k])
        for was, cur, ids in ((prev[0], now[0], scene.instances.instance_id),
                              (prev[1], now[1], scene.shapes.instance_id)):
            moved = np.flatnonzero(np.any(was != cur, axis=(1, 2)))
            if not len(moved):
                continue
            with np.errstate(all="ignore"):
                a = (cur[moved] - was[moved]) @ np.linalg.inv(cur[moved]) / self.step_s
            a = np.clip(np.where(np.isfinite(a), a, 0.0), -1.0e30, 1.0e30)  # as usd.velocity.MAX_FIELD
            vm[ids[moved]] = a[:, :3, :3]
            vo[ids[moved]] = a[:, :3, 3]
        return vm, vo, (pose[:3, 3] - prev[2][:3, 3]) / self.step_s

    def scan_result(self, env: int = 0):
        """The full RadarResult (detections, range-Doppler map, ADC cube, echoes) of env ``env``; each scan of
        an env draws the next frame's noise and becomes the previous step of its next scan."""
        from ..sensors.radar import scan_posed

        k = self.live._env(env)
        scene = self.live.env_scene(k)
        pose = self._pose(k)
        vm, vo, v_sensor = self._velocity_tables(k, pose)
        frame = self._frames.get(k, 0)
        res = scan_posed(scene, pose, v_sensor, self.spec, self.settings, (self.permittivity, vm, vo), frame,
                         self.time)
        self._prev[k] = (self.live.inst_o2w[k].copy(), self.live.shape_o2w[k].copy(), pose.copy())
        self._frames[k] = frame + 1
        return res

    def scan(self, env: int = 0) -> np.ndarray:
        """DETECTION_DTYPE detections of env ``env``."""
        return self.scan_result(env).detections

    def scan_all(self) -> list:
        """One DETECTION_DTYPE array per env (env order; one trace per env)."""
        return [self.scan(k) for k in range(self.live.envs)]
