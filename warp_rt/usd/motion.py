"""Motion keys from a USD stage: shutters, and transforms at their authored time samples.

For every drawn prim (mesh placement or analytic shape), camera and UsdLux light whose transform (its own
xformOps or an ancestor's) is time-varying, the world matrix is taken from a
``UsdGeom.XformCache`` at each authored time sample inside the key window
(``UsdGeom.Xformable.GetTimeSamplesInInterval`` over the prim and its ancestors) and at the
window's ends.  A placement's matrix at key time t is ``W(t) W(t0)^-1 M(t0)`` with W the prim's
local-to-world, so the placement's own offset (instancing, prototype frames) is kept.

PointInstancer instances: W is the instancer's local-to-world times the instance's transform from
``UsdGeom.PointInstancer.ComputeInstanceTransformsAtTime(t, t0)`` (the schema's own evaluation:
time-sampled positions/orientations/scales interpolated, or ``velocities``/``angularVelocities``
extrapolated from the samples at the render time ``t0``), keyed at the attributes' time samples,
the instancer's transform samples and, with velocities, ``VELOCITY_KEYS`` times across the window.

Deforming meshes: time-sampled ``points`` give PointKeys; a subdivision surface's keys are each
key's cage refined by the prototype's own refinement (warp_rt.geometry.subdiv: the same level, so the
refined vertices correspond one to one).

The key window covers every camera's shutter interval (with its authored rolling-shutter
readout) and at least one frame either side of the render time, so ``--rolling-shutter``
from the command line finds keys too; later sample times hold the last key.
"""

from __future__ import annotations

import numpy as np
from pxr import Gf, Usd, UsdGeom

from ..core.shutter import ATTR_LINE_EXPOSURE, ATTR_LINE_OFFSET, ATTR_SCAN_ORDER, CameraShutter, ScanOrder, scan_order
from ..core.camera_model import orthonormalize
from ..core.errors import SettingsError, StageError
from ..core.motion_keys import PointKeys, SceneMotion, TransformKeys, make_keys
from ..core.scene import LightKind, WarningLog
from ..core.scene_checks import FLOAT32_MAX

#: Scan lines assumed when sizing the key window for an authored rolling shutter.
WINDOW_LINES = 4096
#: Keys across the window for a PointInstancer with velocities or angular velocities (its motion is
#: linear in time per sample interval; several keys keep large angular velocities on their arc).
VELOCITY_KEYS = 9


def _seconds(value, path: str, name: str) -> float | None:
    """A rational-seconds double2 (numerator, denominator) -> seconds."""
    if value is None:
        return None
    num, den = float(value[0]), float(value[1])
    if not (np.isfinite(num) and np.isfinite(den)) or den == 0.0 or num / den < 0.0:
        raise StageError(f"{path}: {name} must be (numerator, denominator) seconds >= 0 with a non-zero "
                         f"denominator, got ({num:g}, {den:g})")
    return num / den


def read_shutter(prim: Usd.Prim, time: Usd.TimeCode) -> CameraShutter:
    """A camera's shutter:open/close and OmniRtxRollingShutterAPI attributes (when authored)."""
    path = str(prim.GetPath())
    cam = UsdGeom.Camera(prim)
    so = float(cam.GetShutterOpenAttr().Get(time))
    sc = float(cam.GetShutterCloseAttr().Get(time))
    if not (np.isfinite(so) and np.isfinite(sc)):
        raise StageError(f"{path}: shutter:open/shutter:close must be finite, got ({so}, {sc})")
    if sc < so:
        raise StageError(f"{path}: shutter:close ({sc:g}) is before shutter:open ({so:g})")
    order = ScanOrder.NONE
    attr = prim.GetAttribute(ATTR_SCAN_ORDER)
    if attr and attr.HasAuthoredValue():
        try:
            order = scan_order(str(attr.Get(time)), f"{path}.{ATTR_SCAN_ORDER}")
        except SettingsError as err:
            raise StageError(str(err)) from None
    offset = exposure = None
    attr = prim.GetAttribute(ATTR_LINE_OFFSET)
    if attr and attr.HasAuthoredValue():
        offset = _seconds(attr.Get(time), path, ATTR_LINE_OFFSET)
    attr = prim.GetAttribute(ATTR_LINE_EXPOSURE)
    if attr and attr.HasAuthoredValue():
        exposure = _seconds(attr.Get(time), path, ATTR_LINE_EXPOSURE)
    return CameraShutter(so, sc, order, offset or 0.0, exposure)


def _key_times(prim: Usd.Prim, lo: float, hi: float) -> list[float] | None:
    """Authored transform sample times of prim and its ancestors in [lo, hi], with the ends; None: static."""
    times: set[float] = set()
    moving = False
    p = prim
    while p and not p.IsPseudoRoot():
        x = UsdGeom.Xformable(p)
        if x and x.TransformMightBeTimeVarying():
            moving = True
            times.update(float(t) for t in x.GetTimeSamplesInInterval(Gf.Interval(lo, hi)))
        p = p.GetParent()
    if not moving:
        return None
    times.update((lo, hi))
    return sorted(times)


def read_motion(stage: Usd.Stage, time: Usd.TimeCode, prototypes, instances, instance_paths, shapes, cameras,
                warnings: WarningLog, lines: int = WINDOW_LINES, lights=()) -> SceneMotion | None:
    """The SceneMotion of a stage read at ``time`` (None when nothing moves or time is the default).

    Lights that move over the shutter get keys like objects (``SceneMotion.lights``: each sample lights
    the scene from the light's pose at its time); a turning DomeLight is not blurred (reported once in
    the warning summary).
    """
    shutters = {}
    for cam in cameras:
        prim = stage.GetPrimAtPath(cam.path)
        if prim and prim.IsA(UsdGeom.Camera):
            shutters[cam.path] = read_shutter(prim, time)
    if time.IsDefault():
        open_ = [p for p, s in shutters.items() if s.close > s.open or s.scan_order != ScanOrder.NONE]
        if open_:
            warnings.add("shutter authored but the stage is read at its default time: no motion blur or rolling "
                         "shutter (render with --time)", open_[0])
        return None
    t0 = float(time.GetValue())
    lo, hi = -1.0, 1.0
    tcps = float(stage.GetTimeCodesPerSecond()) or 24.0
    for s in shutters.values():
        lo = min(lo, s.open)
        span = (lines - 1) * s.line_offset_s * tcps if s.scan_order != ScanOrder.NONE else 0.0
        hi = max(hi, s.close + span + (s.line_exposure_s or 0.0) * tcps)
    caches: dict[float, UsdGeom.XformCache] = {}

    def world(prim: Usd.Prim, t: float) -> np.ndarray:
        if t not in caches:
            caches[t] = UsdGeom.XformCache(Usd.TimeCode(t0 + t))
        return np.array(caches[t].GetLocalToWorldTransform(prim), np.float64).T

    def within_float32(keys: TransformKeys, path: str) -> TransformKeys | None:
        """keys, or None (warned) when a key places the object beyond the float32 range the device keeps
        them in (its pose at the render time fit: fuzz finding 13)."""
        if all(np.all(np.abs(a) <= FLOAT32_MAX) for a in (keys.translation, keys.stretch)):
            return keys
        warnings.add("transform over the shutter beyond the float32 range: not motion blurred", path)
        return None

    def keys_of(prim_path: str, m_now: np.ndarray, rigid: bool = False):
        prim = stage.GetPrimAtPath(prim_path)
        if not prim:
            return None
        times = _key_times(prim, t0 + lo, t0 + hi)
        if times is None:
            return None
        try:
            with np.errstate(all="ignore"):
                rel = np.linalg.inv(world(prim, 0.0)) @ m_now
        except np.linalg.LinAlgError:
            rel = None
        if rel is None or not np.all(np.isfinite(rel)):  # a zero scale at the render time (fuzz finding 14)
            warnings.add("transform singular at the render time: not motion blurred", prim_path)
            return None
        offsets = [t - t0 for t in times]
        mats = [world(prim, t) @ rel for t in offsets]
        if not all(np.all(np.isfinite(m)) for m in mats):
            raise StageError(f"{prim_path}: a time-sampled transform contains NaN or Inf")
        if rigid:
            mats = [orthonormalize(m) for m in mats]
        if all(np.array_equal(m, mats[0]) for m in mats):
            return None
        return within_float32(make_keys(offsets, mats), prim_path)

    motion = SceneMotion(shutters=shutters, interval=(lo, hi), time_codes_per_second=tcps)
    instancers: dict = {}

    def instance_keys(path: str, index: int, m_now: np.ndarray):
        if path not in instancers:
            instancers[path] = _instancer_worlds(stage, path, t0, lo, hi, world, warnings)
        entry = instancers[path]
        if entry is None or index >= entry[1].shape[1]:
            return None
        offsets, worlds, now = entry
        rel = np.linalg.inv(now[index]) @ m_now
        mats = [w @ rel for w in worlds[:, index]]
        if all(np.array_equal(m, mats[0]) for m in mats):
            return None
        return within_float32(make_keys(offsets, mats), f"{path}[{index}]")

    for row in range(len(instances.prototype)):
        path, index = instance_paths.get(int(instances.instance_id[row]), ("", -1))
        k = (instance_keys(path, index, instances.object_to_world[row]) if index >= 0
             else keys_of(path, instances.object_to_world[row]))
        if k is not None:
            motion.instances[row] = k
    for row, path in enumerate(shapes.path):
        inst_path, index = instance_paths.get(int(shapes.instance_id[row]), ("", -1))
        k = (instance_keys(inst_path, index, shapes.object_to_world[row]) if index >= 0
             else keys_of(path, shapes.object_to_world[row]))
        if k is not None:
            motion.shapes[row] = k
    for cam in cameras:
        k = keys_of(cam.path, orthonormalize(cam.camera_to_world), rigid=True)
        if k is not None:
            motion.cameras[cam.path] = k
    for index, proto in enumerate(prototypes):
        k = _point_keys(stage, proto, t0, lo, hi, warnings)
        if k is not None:
            motion.prototypes[index] = k
    for path in _nested_moving_instancers(stage, t0):
        warnings.add("PointInstancer inside another PointInstancer's prototype: its own motion not blurred (the outer "
                     "instancer's is)", path)
    for light in lights:
        k = keys_of(light.path, np.asarray(light.object_to_world, np.float64))
        if k is None:
            continue
        if light.kind == LightKind.DOME:
            warnings.add("DomeLight turning over the shutter not motion blurred (lit from its pose at the render "
                         "time)", light.path)
        else:
            motion.lights[light.path] = k
    return motion


def warn_moving_emitters(motion: SceneMotion | None, prototypes, materials, warnings: WarningLog) -> None:
    """One warning per emissive mesh that deforms over the shutter: rays see its vertices move, but its
    next-event samples (the emitter table, world space at the render time) keep their render-time shape.
    A rigidly moving one is posed per sample instead (``device.motion.emitter_at``)."""
    for index in sorted(motion.prototypes if motion is not None else ()):
        if prototypes[index].emits(materials):
            warnings.add(DEFORMING_EMITTER_WARNING, prototypes[index].path)


#: What warn_moving_emitters reports.
DEFORMING_EMITTER_WARNING = ("emissive mesh deforming over the shutter: rays see it deform, its next-event light "
                             "keeps its render-time shape")


def _instancer_moves(pi: UsdGeom.PointInstancer, t0: float) -> bool:
    """Whether a PointInstancer's own instances move: time-sampled positions/orientations/scales or
    non-zero velocities at ``t0``."""
    for attr in (pi.GetPositionsAttr(), pi.GetOrientationsAttr(), pi.GetScalesAttr()):
        if attr and attr.GetNumTimeSamples() > 1:
            return True
    for attr in (pi.GetVelocitiesAttr(), pi.GetAngularVelocitiesAttr()):
        value = attr.Get(Usd.TimeCode(t0)) if attr and attr.HasAuthoredValue() else None
        if value is not None and len(value) and np.any(np.asarray(value, np.float64) != 0.0):
            return True
    return False


def _nested_moving_instancers(stage: Usd.Stage, t0: float = 0.0) -> list[str]:
    """Paths of moving PointInstancers inside another PointInstancer's prototypes (their motion is not keyed)."""
    found = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.PointInstancer):
            continue
        for target in UsdGeom.PointInstancer(prim).GetPrototypesRel().GetTargets():
            proto = stage.GetPrimAtPath(target)
            if not proto:
                continue
            for inner in Usd.PrimRange(proto):
                if inner != prim and inner.IsA(UsdGeom.PointInstancer) and \
                        _instancer_moves(UsdGeom.PointInstancer(inner), t0):
                    found.append(str(inner.GetPath()))
    return sorted(set(found))


def _instancer_worlds(stage: Usd.Stage, path: str, t0: float, lo: float, hi: float, world, warnings: WarningLog):
    """(key offsets [K], instance-to-world [K, M, 4, 4] at each key, at the render time [M, 4, 4]) of a
    PointInstancer whose instances move over the window (None: static, or not a PointInstancer).

    ``world(prim, offset)`` is the prim's local-to-world at a time-code offset from ``t0``.
    """
    prim = stage.GetPrimAtPath(path)
    if not prim or not prim.IsA(UsdGeom.PointInstancer):
        return None
    pi = UsdGeom.PointInstancer(prim)
    interval = Gf.Interval(t0 + lo, t0 + hi)
    attrs = [pi.GetPositionsAttr(), pi.GetOrientationsAttr(), pi.GetScalesAttr()]
    if hasattr(pi, "GetOrientationsfAttr"):  # usd-core >= 24.11: half or float orientations
        attrs.append(pi.GetOrientationsfAttr())
    times: set[float] = set()
    sampled = False
    for attr in attrs:
        if attr and attr.GetNumTimeSamples() > 1:
            sampled = True
            times.update(float(t) for t in attr.GetTimeSamplesInInterval(interval))
    spinning = False
    for attr in (pi.GetVelocitiesAttr(), pi.GetAngularVelocitiesAttr()):
        value = attr.Get(Usd.TimeCode(t0)) if attr and attr.HasAuthoredValue() else None
        if value is not None and len(value) and np.any(np.asarray(value, np.float64) != 0.0):
            spinning = True
    xform_times = _key_times(prim, t0 + lo, t0 + hi)
    if not (sampled or spinning or xform_times):
        return None
    times.update((t0 + lo, t0 + hi))
    times.update(xform_times or ())
    if spinning:
        times.update(float(t) for t in np.linspace(t0 + lo, t0 + hi, VELOCITY_KEYS))
    times = sorted(times)

    def at(t: float) -> np.ndarray:
        x = pi.ComputeInstanceTransformsAtTime(Usd.TimeCode(t), Usd.TimeCode(t0),
                                               UsdGeom.PointInstancer.IncludeProtoXform,
                                               UsdGeom.PointInstancer.IgnoreMask)
        return world(prim, t - t0) @ np.transpose(np.array(x, np.float64).reshape(-1, 4, 4), (0, 2, 1))

    now = at(t0)
    keys = [at(t) for t in times]
    if any(k.shape != now.shape for k in keys):
        warnings.add("PointInstancer whose instance count changes over the shutter not motion blurred", path)
        return None
    stack = np.stack(keys)
    if not np.all(np.isfinite(stack)):
        raise StageError(f"{path}: time-sampled PointInstancer transforms contain NaN or Inf")
    return np.array([t - t0 for t in times]), stack, now


def _point_keys(stage: Usd.Stage, proto, t0: float, lo: float, hi: float, warnings: WarningLog):
    """PointKeys of a prototype whose Mesh has time-sampled points in the window (None: static)."""
    prim = stage.GetPrimAtPath(proto.path) if proto.path.startswith("/") else None
    if not prim or not prim.IsA(UsdGeom.Mesh):
        return None
    attr = UsdGeom.Mesh(prim).GetPointsAttr()
    if attr.GetNumTimeSamples() < 2:
        return None
    times = sorted(set(float(t) for t in attr.GetTimeSamplesInInterval(Gf.Interval(t0 + lo, t0 + hi)))
                   | {t0 + lo, t0 + hi})
    pts = [np.asarray(attr.Get(Usd.TimeCode(t)), np.float32).reshape(-1, 3) for t in times]
    if not all(np.all(np.isfinite(p)) for p in pts):  # before a subdivision surface refines them (fuzz finding 11)
        raise StageError(f"{proto.path}: time-sampled points contain NaN or Inf")
    n = len(proto.points)
    if proto.subdivision and pts and all(len(p) == len(pts[0]) for p in pts):
        pts = _refined_keys(prim, proto, t0, pts, warnings)
        if pts is None:
            return None
    if any(p.shape[0] != n for p in pts):
        warnings.add("deforming mesh whose vertex count changes over the shutter not motion blurred", proto.path)
        return None
    stack = np.stack(pts)
    if all(np.array_equal(p, stack[0]) for p in stack):
        return None
    return PointKeys(np.array([t - t0 for t in times]), stack)


def _refined_keys(prim: Usd.Prim, proto, t0: float, cages: list, warnings: WarningLog) -> list | None:
    """Each key's cage points [V, 3] refined as the prototype was (its subdivision level, read from
    ``MeshPrototype.subdivision``, e.g. "catmullClark level 2 (limit surface)"): limit positions [V', 3]
    in the prototype's vertex order.  None (warned) when the refinement does not reproduce the prototype."""
    import re

    from . import subdiv_mesh
    from .geometry import read_topology

    match = re.search(r"level (\d+)", proto.subdivision)
    mesh = UsdGeom.Mesh(prim)
    tc = Usd.TimeCode(t0)
    counts, indices, holes = read_topology(mesh, tc, len(cages[0]), proto.path)
    surface = None
    if match is not None:
        surface = subdiv_mesh.refine_usd_mesh(mesh, tc, np.asarray(cages[0], np.float64), counts, indices, holes,
                                         int(match.group(1)), WarningLog(), proto.path)
    if surface is None or len(surface.points) != len(proto.points):
        warnings.add("deforming subdivision surface whose refinement could not be repeated per key: not "
                     "motion blurred", proto.path)
        return None
    out = []
    for cage in cages:
        limit, _ = surface.refiner.points(np.asarray(cage, np.float64))
        if surface.kept_vertices is not None:
            limit = limit[surface.kept_vertices]
        out.append(limit.astype(np.float32))
    return out

