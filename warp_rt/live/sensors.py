"""Sensors of a live scene: lidar, camera and depth camera, per env or over every env.

Each reads the env's registered Scene (LiveScene.env_scene) through the batch code paths
(``warp_rt.sensors.lidar.scan_frames``, ``rendering.plan.plan_render`` and the camera kernel through
live.capture, ``warp_rt.sensors.depth_camera.depth_from_film``), so a live output is the batch output of the
stage with those poses authored, by construction; the device scene is the env's tables, never a new upload.
``scan_all`` and ``capture_all`` trace every env in one launch.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..core.errors import SettingsError


class _LiveSensor:
    def __init__(self, live, path):
        self.live = live
        self.path = path


class LiveLidar(_LiveSensor):
    """``scan(env)`` -> POINT_DTYPE points, as ``warp_rt.sensors.lidar.scan``; ``scan_all()`` -> one per env.

    The sensor prim is opened once; a lidar under a moved prim follows it (its pose track left-multiplied by
    the prim's move).  ``frame="world"`` points are offset by the env's ``k * env_spacing``.
    """

    def __init__(self, live, path: str, settings=None):
        from ..sensors.lidar import LidarSettings, _Sensor

        super().__init__(live, path)
        settings = (settings or LidarSettings()).validate()
        if settings.object_slices > 1:
            raise SettingsError("live lidar: object_slices > 1 re-reads the stage; a live scene moves objects with "
                                "set_transform (use object_slices=1)")
        if settings.device != live.device:
            settings = dataclasses.replace(settings, device=live.device)
        self.settings = settings
        self.sensor = _Sensor(live.scene, path, settings)  # StageError naming the prim when it is missing
        self._tracks: dict = {}
        track_for = self.sensor.track_for

        def cached_track(start, duration_s, s):  # the stage's pose track, read once per (start, duration)
            key = (start, duration_s)
            if key not in self._tracks:
                self._tracks[key] = track_for(start, duration_s, s)
            return self._tracks[key]

        self.sensor.track_for = cached_track
        self._cache: dict = {}  # the spec and beams, resolved once (sensors.lidar._plan)

    def _where(self, k: int):
        """The sensor, posed for env k (a copy whose track carries the env's move of an ancestor prim)."""
        move = self.live.sensor_move(self.path, k)
        if move is None:
            return self.sensor
        from ..sensors.lidar.motion import PoseTrack, rigid

        where = self.sensor.__class__.__new__(self.sensor.__class__)
        where.__dict__.update(self.sensor.__dict__)
        base = self.sensor.track_for

        def moved(start, duration_s, s):
            t = base(start, duration_s, s)
            return PoseTrack(t.times, np.stack([rigid(move @ m) for m in t.matrices]))

        where.track_for = moved
        return where

    def _results(self, envs: list, frame: int) -> list:
        from ..sensors.lidar import scan_frames

        scenes = [self.live.env_scene(k) for k in envs]
        out = scan_frames(scenes, [self._where(k) for k in envs], self.settings, frame, [self._cache] * len(envs))
        for k, res in zip(envs, out):
            if k and self.settings.frame == "world" and np.any(self.live.env_spacing):
                mpu = float(self.live.scene.metrics.meters_per_unit) or 1.0
                off = (self.live.env_offset(k) * mpu).astype(np.float64)
                pts = res.points
                for axis, name in enumerate("xyz"):
                    pts[name] = (pts[name].astype(np.float64) + off[axis]).astype(np.float32)
        return out

    def scan_result(self, env: int = 0, frame: int = 0):
        """The full ScanResult (points, range images) of env ``env``."""
        return self._results([self.live._env(env)], frame)[0]

    def scan(self, env: int = 0, frame: int = 0) -> np.ndarray:
        """POINT_DTYPE points of env ``env`` (``frame``: revolution index, as scan's)."""
        return self.scan_result(env, frame).points

    def scan_all_results(self, frame: int = 0) -> list:
        """One ScanResult per env, every env's beams traced in one launch."""
        return self._results(list(range(self.live.envs)), frame)

    def scan_all(self, frame: int = 0) -> list:
        """One POINT_DTYPE array per env (env order), every env's beams traced in one launch."""
        return [r.points for r in self.scan_all_results(frame)]


class LiveCamera(_LiveSensor):
    """``capture(env)`` -> a Film, as ``warp_rt.render`` of the env's scene with these RenderSettings.

    ``beauty=False``: only the AOVs are traced (the AOV-only kernel, integrators.shell.aov_kernel: no
    integrator, no shading, their values the batch render's bit for bit); the Film's beauty is zeros.  For
    depth-only captures (``aovs=("distance_to_image_plane",)``), the fastest path.
    """

    def __init__(self, live, path: str | None, settings=None, beauty: bool = True):
        from ..core.settings import RenderSettings

        super().__init__(live, path)
        self.beauty = bool(beauty)
        settings = settings or RenderSettings()
        if not isinstance(settings, RenderSettings):
            raise SettingsError(f"live camera: settings must be a RenderSettings, got {type(settings).__name__}")
        changes = {"device": live.device}
        if path is not None:
            changes["camera"] = path
            if not any(c.path == path for c in live.scene.cameras):
                known = ", ".join(c.path for c in live.scene.cameras) or "none"
                raise SettingsError(f"live camera: {path}: no such camera in {live.scene.source} (cameras: {known})")
        self.settings = settings.replace(**changes).validate()
        if not self.beauty:
            if not self.settings.aovs:
                raise SettingsError("live camera: beauty=False renders only the AOVs, and settings.aovs is empty")
            if "variance" in self.settings.aovs or self.settings.denoise:
                raise SettingsError("live camera: beauty=False cannot give the variance AOV or denoise (both are "
                                    "made from the beauty's samples)")
        self.features = _blur_features(live, self.settings) if live.motion_blur else None
        self._computed = None  # (live.scene it was computed for, Features)
        from .capture import CaptureCache

        self._kept = CaptureCache()  # plans, camera rows and film reused from step to step (live.capture)

    def _features(self, scene):
        """The Features of every env's render (computed once per live scene state: envs and steps differ only in
        transforms, which no Feature depends on; motion_blur: the blurring kernel's, fixed at creation)."""
        if self.features is not None:
            return self.features
        if self._computed is None or self._computed[0] is not self.live.scene:
            from ..rendering.features import compute_features

            self._computed = (self.live.scene, compute_features(scene, self.settings))
        return self._computed[1]

    def films(self, envs: list) -> list:
        """The Films of ``envs`` in one launch, in each env's own frame (``position`` not offset)."""
        from .capture import capture_envs

        scenes = [self.live.env_scene(k) for k in envs]
        return capture_envs(scenes, self.settings, self._features(scenes[0]), self.beauty, self._kept, envs)

    def _capture(self, envs: list) -> list:
        films = self.films(envs)
        for k, film in zip(envs, films):
            _offset_positions(film.aovs, self.live, k)
        return films

    def capture(self, env: int = 0):
        """The Film of env ``env`` (``position`` AOV offset by the env's place in the world)."""
        return self._capture([self.live._env(env)])[0]

    def capture_all(self) -> list:
        """One Film per env (env order), every env's pixels traced in one camera launch (live.capture): each
        equal, bit for bit, to ``capture(env=k)``."""
        return self._capture(list(range(self.live.envs)))


class LiveDepthCamera(_LiveSensor):
    """``capture(env)`` -> a DepthImage, as ``warp_rt.sensors.depth_camera.depth_camera``; ``capture_all()``
    renders every env's ideal depth in one camera launch, then applies the model to each."""

    def __init__(self, live, path, settings, model, seed: int = 0, noise: bool = True, invalid: str = "zero"):
        from ..sensors.depth_camera import check_invalid, ideal_settings

        check_invalid(invalid)
        # the model reads only the AOVs: the AOV-only kernel (the batch render's AOVs, bit for bit)
        self.camera = LiveCamera(live, path, ideal_settings(settings or _default_settings()), beauty=False)
        super().__init__(live, path)
        self.settings = self.camera.settings
        self.model = model.validate()
        self.seed, self.noise, self.invalid = int(seed), bool(noise), invalid

    def _images(self, envs: list) -> list:
        from ..sensors.depth_camera import depth_from_film

        out = []
        for k, film in zip(envs, self.camera.films(envs)):
            img = depth_from_film(self.live.env_scene(k), film, self.settings, self.model, self.seed, self.noise,
                                  self.invalid)
            if k and np.any(self.live.env_spacing):
                img = dataclasses.replace(img, position=(img.position + self.live.env_offset(k)).astype(np.float32))
            out.append(img)
        return out

    def capture(self, env: int = 0):
        """The DepthImage of env ``env`` (``position`` offset by the env's place in the world)."""
        return self._images([self.live._env(env)])[0]

    def capture_all(self) -> list:
        """One DepthImage per env (env order), the ideal depth of every env rendered in one launch."""
        return self._images(list(range(self.live.envs)))


def _default_settings():
    from ..core.settings import RenderSettings

    return RenderSettings()


def _blur_features(live, settings):
    """motion_blur: the Features of a step in which something moves, used for every step (one kernel, compiled
    once, whether or not anything moved in a step)."""
    from ..rendering.features import compute_features
    from ..core.motion_keys import SceneMotion, make_keys
    from ..rendering.plan import resolve_resolution, select_camera

    cam = select_camera(live.scene, settings, *resolve_resolution(live.scene, settings))
    moved = cam.camera_to_world.copy()
    moved[0, 3] += 1.0
    probe = SceneMotion(shutters=live._shutters(), interval=(-1.0, 1.0), time_codes_per_second=live._tcps)
    probe.cameras[cam.path] = make_keys([-1.0, 0.0], [cam.camera_to_world, moved])
    return compute_features(live.scene.replace(motion=probe), settings)


def _offset_positions(aovs: dict, live, k: int) -> None:
    if k and "position" in aovs and np.any(live.env_spacing):
        aovs["position"] = (aovs["position"] + live.env_offset(k)).astype(np.float32)
