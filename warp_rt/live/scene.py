"""LiveScene: a stage uploaded once, moved every step by rewriting object rows and refitting the top level."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import warp as wp

from ..core.errors import SettingsError
from ..core.scene import Scene
from .rows import PrimIndex, check_matrices, compose, under

log = logging.getLogger("warp_rt")


class _OncePerScene(logging.Filter):
    """Lets each distinct warp_rt warning through once per live scene (not once per step)."""

    def __init__(self):
        super().__init__()
        self.seen: set[str] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno < logging.WARNING:
            return True
        msg = record.getMessage()
        if msg in self.seen:
            return False
        self.seen.add(msg)
        return True


class LiveScene:
    """A scene for a simulation loop: N environments, each with its own transforms, over shared meshes.

    Args:
        scene: a :class:`warp_rt.core.scene.Scene` (``warp_rt.load_stage``).
        envs: number of environments (copies of the stage's geometry, lights and sensors), >= 1.
        env_spacing: (x, y, z) [scene units]: env k sits at ``k * env_spacing`` in the world.  Each env is
            traced in its own frame (no cross-talk whatever the spacing); only outputs reported in the world
            frame (lidar ``frame="world"`` points, the ``position`` AOV) are offset by it.
        device: Warp device.
        session_layer: the ``Sdf.Layer`` the scene was loaded with, if any (prim transforms are read through it).
        motion_blur: True: moving objects are blurred over the camera's authored shutter (shutter:open/close, time
            codes from the step), the previous read's transform the key at -1 and the current one at 0, as a
            stage with those two time samples renders; False: every read sees the step's transforms only.
    """

    def __init__(self, scene: Scene, envs: int = 1, env_spacing=(0.0, 0.0, 0.0), device: str = "cpu",
                 motion_blur: bool = False, session_layer=None):
        from ..rendering.resources import check_device
        from ..core.scene_checks import check_scene

        if not isinstance(scene, Scene):
            raise SettingsError(f"LiveScene needs a warp_rt Scene, got {type(scene).__name__}")
        if isinstance(envs, bool) or not isinstance(envs, (int, np.integer)) or envs < 1:
            raise SettingsError(f"LiveScene: envs must be an integer >= 1, got {envs!r}")
        spacing = np.asarray(env_spacing, np.float64)
        if spacing.shape != (3,) or not np.all(np.isfinite(spacing)):
            raise SettingsError(f"LiveScene: env_spacing must be 3 finite numbers, got {env_spacing!r}")
        from ..rendering.device import init_warp

        init_warp()
        check_device(device)
        self.filter = _OncePerScene()
        log.addFilter(self.filter)
        check_scene(scene)
        if scene.default_light:  # the default rig is baked for the stage's first camera (or the automatic one)
            scene = self._lit(scene)
        self.scene = scene
        self.envs = int(envs)
        self.env_spacing = spacing
        self.device = device
        self.index = PrimIndex(scene, session_layer)
        self.motion_blur = bool(motion_blur)
        self._build()

    @classmethod
    def open(cls, path: str, envs: int = 1, env_spacing=(0.0, 0.0, 0.0), device: str = "cpu",
             motion_blur: bool = False, **load_options) -> LiveScene:
        """Load ``path`` (``warp_rt.load_stage(path, **load_options)``) and make it live."""
        from ..usd import load_stage

        return cls(load_stage(path, **load_options), envs, env_spacing, device, motion_blur,
                   load_options.get("session_layer"))

    # -- set-up --------------------------------------------------------------------------------------------

    def _lit(self, scene: Scene) -> Scene:
        from ..core.default_light import with_default_light
        from ..rendering.plan import select_camera
        from ..core.settings import RenderSettings

        cam = select_camera(scene, RenderSettings(), 640, 480)
        return with_default_light(scene, cam)

    def _build(self) -> None:
        from ..rendering.device_scene import build_device_scene
        from ..rendering.accel.upload import object_bounds, without_cut_outs
        from .envs import EnvTables, ObjectLayout

        uploaded = without_cut_outs(self.scene)
        self._uploaded_shapes = _kept_shapes(self.scene, uploaded)
        self.base = build_device_scene(uploaded, self.device, flat=False)
        self._uploaded = uploaded
        self.layout = ObjectLayout(uploaded)
        lay = self.layout
        inst, shapes = uploaded.instances, uploaded.shapes
        o2w = np.concatenate([inst.object_to_world[lay.inst_rows], shapes.object_to_world]).reshape(-1, 4, 4)
        lo, hi = object_bounds(uploaded, lay.inst_rows)
        from ..rendering.accel.bounds import pad_object_bounds
        from ..rendering.accel.upload import prototype_reach

        size = pad_object_bounds(lo, hi)[4]
        self._reach = prototype_reach(len(uploaded.prototypes), inst.prototype[lay.inst_rows].astype(np.int32),
                                      np.linalg.inv(o2w[:lay.n_mesh]) if lay.n_mesh else np.zeros((0, 4, 4)), size)
        self.inst_o2w = [np.array(self.scene.instances.object_to_world, np.float64) for _ in range(self.envs)]
        self.shape_o2w = [np.array(self.scene.shapes.object_to_world, np.float64) for _ in range(self.envs)]
        self.lights = [self.scene.lights for _ in range(self.envs)]
        self.cameras = [self.scene.cameras for _ in range(self.envs)]
        self.tables = [EnvTables(self.base, lay, o2w.copy(), lo.reshape(-1, 3).copy(), hi.reshape(-1, 3).copy(),
                                 own=k > 0) for k in range(self.envs)]
        self._scenes: list = [None] * self.envs
        self._prev = [None] * self.envs  # motion_blur: (instances, shapes) matrices at the env's last read
        self._stale_lights: set = set()  # envs whose light tables wait for a rebuild
        self._sensor_moves: dict = {}  # env -> {moved prim path: new world @ inv(load world)}
        self.updates = 0

    # -- updates -------------------------------------------------------------------------------------------

    def _env(self, env) -> int:
        if isinstance(env, bool) or not isinstance(env, (int, np.integer)) or not 0 <= int(env) < self.envs:
            raise SettingsError(f"live scene: env {env!r} out of range (this scene has {self.envs} env(s): 0.."
                                f"{self.envs - 1})")
        return int(env)

    def set_transform(self, path: str, m, env: int = 0) -> None:
        """Place prim ``path`` (and everything under it) at ``m``: its 4x4 local-to-world, USD's row-vector
        convention (as ``Gf.Matrix4d``), in env ``env``'s own frame.  A failed call changes nothing."""
        k = self._env(env)
        rows = self.index.rows(path)
        mats = check_matrices(np.asarray(m, np.float64)[None] if np.ndim(m) == 2 else m, path)
        if len(mats) != 1:
            raise SettingsError(f"live scene: {path}: set_transform takes one 4x4 matrix, got shape {np.shape(m)}")
        self._apply(rows, {k: mats[0]})

    def set_transforms(self, path: str, ms) -> None:
        """Place prim ``path`` in every env at once: ``ms`` is [envs, 4, 4] (numpy, USD's row convention), or a
        ``wp.array`` on the scene's device of ``wp.transform`` [envs] or ``wp.mat44`` [envs] (row convention,
        as numpy)."""
        rows = self.index.rows(path)
        mats = self._matrices(path, ms)
        if len(mats) != self.envs:
            raise SettingsError(f"live scene: {path}: set_transforms needs one matrix per env ({self.envs}), got "
                                f"{len(mats)}")
        self._apply(rows, dict(enumerate(mats)))

    def _matrices(self, path: str, ms) -> np.ndarray:
        import warp as wp

        if isinstance(ms, wp.array):
            if str(ms.device) != str(wp.get_device(self.device)):
                raise SettingsError(f"live scene: {path}: transforms are on {ms.device}, the scene on {self.device}")
            from .device_transforms import stage_device_transforms

            return stage_device_transforms(ms, path, self.envs, self.device)  # checked on the device
        return check_matrices(ms, path)

    def _apply(self, rows, per_env: dict) -> None:
        """Write every env's new matrices (already checked): object rows, lights, cameras, the scene cache."""
        from ..rendering.accel.bounds import FLOAT32_MAX

        lay = self.layout
        plans = []
        for k, world in per_env.items():
            inst = [compose(world, r) for r in rows.inst_rel]
            shp = [compose(world, r) for r in rows.shape_rel]
            objs = [(int(lay.obj_of_inst[i]), m) for i, m in zip(rows.inst, inst) if lay.obj_of_inst[i] >= 0]
            objs += [(lay.n_mesh + int(self._uploaded_shapes[s]), m) for s, m in zip(rows.shapes, shp)
                     if self._uploaded_shapes[s] >= 0]
            if objs:
                mats = np.stack([m for _, m in objs])
                with np.errstate(all="ignore"):
                    inv = np.linalg.inv(mats)
                if not (np.all(np.isfinite(inv)) and np.abs(mats).max() <= FLOAT32_MAX
                        and np.abs(inv).max() <= FLOAT32_MAX):
                    raise SettingsError(f"live scene: {rows.path}: transform (env {k}) puts an object beyond float32 "
                                        "(or makes it singular)")
            else:
                inv = None
            plans.append((k, inst, shp, objs, inv))
        for k, inst, shp, objs, inv in plans:  # everything checked: now write
            self._snapshot(k)
            if len(rows.inst):
                self.inst_o2w[k][rows.inst] = np.stack(inst)
            if len(rows.shapes):
                self.shape_o2w[k][rows.shapes] = np.stack(shp)
            if objs:
                self.tables[k].write(np.array([r for r, _ in objs], np.int64), np.stack([m for _, m in objs]), inv)
            world = per_env[k]
            if len(rows.lights):
                lights = list(self.lights[k])
                for i, r in zip(rows.lights, rows.light_rel):
                    lights[i] = dataclasses.replace(lights[i], object_to_world=compose(world, r))
                self.lights[k] = tuple(lights)
                self._relight(k)
            if len(rows.cameras):
                cams = list(self.cameras[k])
                for i, r in zip(rows.cameras, rows.camera_rel):
                    cams[i] = dataclasses.replace(cams[i], camera_to_world=compose(world, r))
                self.cameras[k] = tuple(cams)
            self._scenes[k] = None
            self._sensor_moves.setdefault(k, {})[rows.path] = world @ rows.world0_inverse
            if self._moves_emitters(rows):
                self._relight(k)
        self.updates += 1

    def _snapshot(self, k: int) -> None:
        """motion_blur: the first write after a read keeps that read's matrices as the next read's key at -1."""
        if self.motion_blur and self._scenes[k] is not None:
            self._prev[k] = (self.inst_o2w[k].copy(), self.shape_o2w[k].copy())

    def _step_motion(self, k: int):
        """motion_blur: the SceneMotion of env k's step (keys at -1: the previous read, 0: now, for the rows that
        moved, as usd.motion.read_motion keys a stage with those two samples) and its device key table."""
        from ..core.motion_keys import SceneMotion, make_keys, swept_bounds
        from ..rendering.motion.upload import deform_rows, motion_rows, upload_motion

        lay, t = self.layout, self.tables[k]
        prev = self._prev[k]
        motion = SceneMotion(shutters=self._shutters(), interval=(-1.0, 1.0), time_codes_per_second=self._tcps)
        if prev is not None:
            for i in lay.inst_rows:
                if not np.array_equal(prev[0][i], self.inst_o2w[k][i]):
                    motion.instances[int(i)] = make_keys([-1.0, 0.0], [prev[0][i], self.inst_o2w[k][i]])
            for j in range(len(self.scene.shapes)):
                if self._uploaded_shapes[j] >= 0 and not np.array_equal(prev[1][j], self.shape_o2w[k][j]):
                    motion.shapes[int(self._uploaded_shapes[j])] = make_keys([-1.0, 0.0], [prev[1][j],
                                                                                          self.shape_o2w[k][j]])
        for i, keys in motion.instances.items():  # the top level must hold the whole sweep
            r = int(lay.obj_of_inst[i])
            t.raw_lo[r], t.raw_hi[r] = swept_bounds(lay.local_lo[r], lay.local_hi[r], keys)
            t.dirty = True
        for j, keys in motion.shapes.items():
            r = lay.n_mesh + j
            t.raw_lo[r], t.raw_hi[r] = swept_bounds(lay.local_lo[r], lay.local_hi[r], keys)
            t.dirty = True
        table = motion_rows(motion, lay.inst_rows, lay.n_shape, [], [])[0]
        t.motion_keep = []  # the previous step's key table is freed with this list
        deform = deform_rows(None, self._uploaded.prototypes, self.device, t.motion_keep)  # [P] rows, none deform
        t.dev.data.motion = upload_motion(table, self.device, t.motion_keep, deform)
        return motion

    def _shutters(self) -> dict:
        """Every camera's authored shutter (read once from the stage)."""
        if not hasattr(self, "_shutter_cache"):
            from pxr import UsdGeom

            from ..usd.motion import read_shutter

            for cam in self.scene.cameras[:1]:
                self.index._stage_world(cam.path)  # opens the stage once
            stage = self.index._stage
            self._shutter_cache = {}
            self._tcps = float(stage.GetTimeCodesPerSecond()) or 24.0 if stage is not None else 24.0
            for cam in self.scene.cameras:
                prim = stage.GetPrimAtPath(cam.path) if stage is not None else None
                if prim and prim.IsA(UsdGeom.Camera):
                    from pxr import Usd

                    self._shutter_cache[cam.path] = read_shutter(prim, Usd.TimeCode.Default())
        return self._shutter_cache

    def _moves_emitters(self, rows) -> bool:
        s = self.scene
        return any(s.prototypes[int(s.instances.prototype[i])].emits(s.materials) for i in rows.inst)

    def _relight(self, k: int) -> None:
        """Env k's light and emitter tables are rebuilt before its next read (a light or an emissive mesh
        moved: costs what it must, and nothing when neither did)."""
        self._stale_lights.add(k)

    def _rebuild_lights(self, k: int, scene: Scene) -> None:
        from ..rendering.lights.upload import build_emitters
        from ..rendering.accel.upload import without_cut_outs
        from .envs import copy_struct

        t = self.tables[k]
        data = t.dev.data
        data.light = copy_struct(data.light)  # env k's own light tables (the other envs keep theirs)
        t.light_keep = []  # the previous rebuild's arrays are freed with this list
        build_emitters(without_cut_outs(scene), data, self.layout.inst_rows, self.layout.n_shape, self.device,
                       t.light_keep)
        t.dev.data = data
        self._stale_lights.discard(k)

    def _drop_wide(self, p: int) -> None:
        """Prototype ``p``'s wide BVHs (its own, upload.attach_proto_wide, shared by every env; the single-mesh fast
        path's, a flag per env) no longer match its moved points: they go back to the refitted mesh's
        ``wp.mesh_query_ray``."""
        geom = self.base.data.geom
        flags = geom.proto_wide_on.numpy()
        if flags[p]:
            flags[p] = 0
            wp.copy(geom.proto_wide_on, wp.array(flags, dtype=int, device=geom.proto_wide_on.device))
        if geom.single_mesh and geom.wide_on and int(geom.obj_proto.numpy()[0]) == p:  # the single-mesh fast path's
            for g in [geom] + [t.geom for t in self.tables] + [t.dev.data.geom for t in self.tables]:
                g.wide_on = 0

    def set_points(self, path: str, points) -> None:
        """New vertex positions [V, 3] (prototype-local, scene units) of mesh ``path``, in every env (prototypes
        are shared by the envs): the mesh's BVH is refitted in place (``wp.Mesh.refit``, padded as at upload),
        never rebuilt; its placements' boxes follow.  Same topology only (V as loaded)."""
        from ..rendering.accel.bounds import FLOAT32_MAX
        from ..rendering.accel.padded_mesh import bvh_pad, padded_corners

        protos = [i for i, p in enumerate(self._uploaded.prototypes) if p.path == path]
        if not protos:
            raise SettingsError(f"live scene: set_points: {path}: no mesh of that path in {self.scene.source}")
        p = protos[0]
        proto = self._uploaded.prototypes[p]
        try:
            pts = np.asarray(points, np.float64)
        except (TypeError, ValueError):
            raise SettingsError(f"live scene: set_points: {path}: points must be a [V, 3] array") from None
        if pts.shape != proto.points.shape:
            raise SettingsError(f"live scene: set_points: {path}: points must have shape {proto.points.shape} (the "
                                f"mesh's vertex count), got {pts.shape}")
        if not np.all(np.isfinite(pts)) or np.abs(pts).max(initial=0.0) > FLOAT32_MAX:
            raise SettingsError(f"live scene: set_points: {path}: points contain NaN, Inf or values beyond float32")
        pts32 = pts.astype(np.float32)
        mesh = self.base.meshes[p]
        if mesh is not None:
            build, exact = padded_corners(pts32, proto.triangles, bvh_pad(pts32, self._reach[p]), self.device)
            wp.copy(mesh.points, build)
            mesh.refit()  # the BVH takes the padded corners' boxes ...
            wp.copy(mesh.points, exact)  # ... and the triangle test the exact vertices (upload.padded_mesh)
            self._drop_wide(p)
        new = dataclasses.replace(proto, points=pts32)
        self._uploaded = self._uploaded.replace(prototypes=tuple(new if i == p else q for i, q in
                                                                 enumerate(self._uploaded.prototypes)))
        src = [i for i, q in enumerate(self.scene.prototypes) if q.path == path]
        self.scene = self.scene.replace(prototypes=tuple(
            dataclasses.replace(q, points=pts32) if i in src else q for i, q in enumerate(self.scene.prototypes)))
        lay = self.layout
        objs = np.array([j for j, r in enumerate(lay.inst_rows) if int(self._uploaded.instances.prototype[r]) == p],
                        np.int64)
        if len(objs):
            lay.local_lo[objs], lay.local_hi[objs] = pts32.min(0), pts32.max(0)
        for k in range(self.envs):
            if len(objs):
                self.tables[k].write(objs, self.tables[k].o2w[objs].copy())
            self._scenes[k] = None
            if proto.emits(self.scene.materials):
                self._relight(k)
        self.updates += 1

    def set_time(self, t: float) -> None:
        """Every transform of the stage at time code ``t`` (all envs; the stage is re-read on the host, the
        meshes are not re-uploaded).  SettingsError if the stage's geometry changes its row layout at ``t``."""
        from ..usd import load_stage

        if not isinstance(t, (int, float, np.floating, np.integer)) or not np.isfinite(t):
            raise SettingsError(f"live scene: set_time: time code must be finite, got {t!r}")
        new = load_stage(self.scene.source, time=float(t), default_light=False)
        if (len(new.instances) != len(self.scene.instances) or len(new.shapes) != len(self.scene.shapes)
                or len(new.lights) != len(self.scene.lights) or len(new.cameras) != len(self.scene.cameras)):
            raise SettingsError(f"live scene: set_time({t}): the stage's objects differ at that time")
        lay = self.layout
        inst_o2w = np.asarray(new.instances.object_to_world, np.float64)
        shape_o2w = np.asarray(new.shapes.object_to_world, np.float64)
        keep = self._uploaded_shapes >= 0
        obj = np.concatenate([inst_o2w[lay.inst_rows], shape_o2w[keep]]).reshape(-1, 4, 4)
        lights = tuple(dataclasses.replace(l, object_to_world=n.object_to_world)
                       for l, n in zip(self.scene.lights, new.lights))
        cams = tuple(dataclasses.replace(c, camera_to_world=n.camera_to_world)
                     for c, n in zip(self.scene.cameras, new.cameras))
        for k in range(self.envs):
            self._snapshot(k)
            self.inst_o2w[k] = inst_o2w.copy()
            self.shape_o2w[k] = shape_o2w.copy()
            self.lights[k], self.cameras[k] = lights, cams
            self.tables[k].write(np.arange(len(obj)), obj.copy())
            self._scenes[k] = None
            if self.scene.lights or any(p.emits(self.scene.materials) for p in self.scene.prototypes):
                self._relight(k)
        self.scene = self.scene.replace(time=float(t))
        self.updates += 1

    # -- what sensors read -----------------------------------------------------------------------------------

    def env_scene(self, env: int = 0) -> Scene:
        """The host Scene of env ``env`` now, registered with its device tables (the renderer and the lidar use
        them instead of uploading).  Equal, transform for transform, to the stage with those poses authored."""
        from ..rendering.device_scene import _DEVICE_SCENES
        from .envs import env_scene

        k = self._env(env)
        motion = self._step_motion(k) if self.motion_blur and self._scenes[k] is None else None
        self.tables[k].refit()
        if self._scenes[k] is None:
            s = env_scene(self.scene, self.inst_o2w[k], self.shape_o2w[k], self.lights[k], self.cameras[k])
            if motion is not None:
                s = s.replace(motion=motion)
            if k in self._stale_lights:
                self._rebuild_lights(k, s)
            _DEVICE_SCENES[s] = {self.device: self.tables[k].dev}
            self._scenes[k] = s
        return self._scenes[k]

    def sensor_move(self, path: str, env: int) -> np.ndarray | None:
        """[4, 4] column convention: how env ``env`` moved the sensor prim ``path`` since load (through the
        moved prim above it, or itself), None when it has not moved."""
        moves = self._sensor_moves.get(env, {})
        best = None
        for root in moves:  # the deepest moved prim at or above the sensor decides
            if under(path, root) and (best is None or len(root) > len(best)):
                best = root
        return None if best is None else moves[best]

    def env_offset(self, env: int) -> np.ndarray:
        """[3] scene units: where env ``env``'s frame sits in the world."""
        return self._env(env) * self.env_spacing

    def lidar(self, path: str, settings=None):
        """A lidar on prim ``path`` (LidarSettings; default: the prim's omni:sensor attributes)."""
        from .sensors import LiveLidar

        return LiveLidar(self, path, settings)

    def camera(self, path: str | None, settings=None, beauty: bool = True):
        """A camera on prim ``path`` (None: the stage's first, else an automatic one) with RenderSettings;
        ``beauty=False``: only the AOVs (the Film's beauty is zeros; depth-only captures' fast path)."""
        from .sensors import LiveCamera

        return LiveCamera(self, path, settings, beauty)

    def depth_camera(self, path: str | None, settings, model, seed: int = 0, noise: bool = True,
                     invalid: str = "zero"):
        """A depth camera (warp_rt.sensors.depth_camera: StructuredLight or TimeOfFlight) on camera ``path``."""
        from .sensors import LiveDepthCamera

        return LiveDepthCamera(self, path, settings, model, seed, noise, invalid)

    def radar(self, path: str, settings=None, step_s: float | None = None):
        """A radar on prim ``path`` (RadarSettings); Doppler from each env's motion between its scans, over
        ``step_s`` seconds (default one radar frame).  See warp_rt/live/radar.py."""
        from .radar import LiveRadar

        return LiveRadar(self, path, settings, step_s)

    def close(self) -> None:
        """Stop filtering repeated warnings (the device tables are freed with the object)."""
        log.removeFilter(self.filter)

    def __del__(self):
        filt = getattr(self, "filter", None)
        if filt is not None and log is not None:
            log.removeFilter(filt)


def _kept_shapes(scene: Scene, uploaded: Scene) -> np.ndarray:
    """[S] rank of each shape of ``scene`` among the uploaded (not cut-out) shapes, -1 where cut out."""
    if len(uploaded.shapes) == len(scene.shapes):
        return np.arange(len(scene.shapes))
    from ..rendering.accel.upload import cut_out_materials

    cut = cut_out_materials(scene)
    keep = ~cut[scene.shapes.material.astype(np.int64)]
    out = np.full(len(scene.shapes), -1, np.int64)
    out[keep] = np.arange(int(keep.sum()))
    return out
