"""Randomizers: seeded edits of a stage, authored in a session layer (never the user's files).

Each randomizer has a ``draw`` (random generator + the composed stage -> JSON-able
values, the final values applied) and an ``apply`` (values -> opinions in the
session layer).  The values are stored with each item in the manifest, so an item
re-renders from its manifest line alone (``apply_values``).

Camera randomizers (``[camera.orbit]`` or ``[camera.box]``) pose the item's camera
(or define ``GENERATED_CAMERA`` when the job lists no cameras):

* ``orbit``: ``target = [x, y, z]``, ``radius = [lo, hi]``, ``elevation = [lo, hi]``
  [deg above the ground plane], ``azimuth = [lo, hi]`` [deg], ``focal_length`` [mm].
* ``box``: ``min = [x, y, z]``, ``max = [x, y, z]`` (eye position), ``target``, ``focal_length``.

``[[randomize]]`` tables, ``kind`` = one of (``prims`` lists the prims to edit):

* ``light``: ``intensity = [lo, hi]``, ``color = [[r, g, b], [r, g, b]]`` (per-channel
  range), ``temperature = [lo, hi]`` [K] (turns ``inputs:enableColorTemperature`` on).
* ``dome``: ``rotation = [lo, hi]`` [deg about the up axis], ``textures = ["a.hdr", ...]``.
* ``material``: ``color_jitter = a`` (each diffuseColor channel +- a, clamped to [0, 1]),
  ``roughness_jitter = a`` (+- a, clamped) on the material's UsdPreviewSurface.
* ``visibility``: ``probability = p`` of making each prim invisible (default 0.5).
* ``pose``: ``translate = d`` (+- d per axis [scene units], in the parent frame),
  ``rotate = deg`` (+- deg about the up axis, about the prim's own origin).

Draws happen in job order with one ``numpy.random.Generator`` seeded with the item
seed, so the same item always gets the same values.
"""

from __future__ import annotations

import math
import os

import numpy as np

#: Camera prim defined in the session layer when the job lists no cameras.
GENERATED_CAMERA = "/WarpRtDatasetCamera"
#: Focal length [mm] of a randomized camera when the job does not give one (horizontal
#: aperture 20.955 mm: about 50 degrees of horizontal field of view).
DEFAULT_FOCAL_LENGTH = 22.5

_CAMERA_KEYS = {
    "orbit": {"target", "radius", "elevation", "azimuth", "focal_length"},
    "box": {"min", "max", "target", "focal_length"},
}
_KIND_KEYS = {
    "light": {"intensity", "color", "temperature"},
    "dome": {"rotation", "textures"},
    "material": {"color_jitter", "roughness_jitter"},
    "visibility": {"probability"},
    "pose": {"translate", "rotate"},
}


def _job_error(message: str):
    from .errors import JobError

    return JobError(message)


# --- checking the job's tables -----------------------------------------------------------


def _range(value, name: str, where: str, lo_bound: float = -math.inf) -> list[float]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value, value]
    if (not isinstance(value, list) or len(value) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
            or value[0] > value[1] or value[0] < lo_bound):
        bound = f" and lo >= {lo_bound}" if lo_bound > -math.inf else ""
        raise _job_error(f"{where}: {name} must be [lo, hi] with lo <= hi{bound}, got {value!r}")
    return [float(value[0]), float(value[1])]


def _vec3(value, name: str, where: str) -> list[float]:
    if (not isinstance(value, list) or len(value) != 3
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
        raise _job_error(f"{where}: {name} must be [x, y, z], got {value!r}")
    return [float(v) for v in value]


def _amount(value, name: str, where: str, hi: float = math.inf) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not 0 <= value <= hi:
        raise _job_error(f"{where}: {name} must be a number in [0, {hi}], got {value!r}")
    return float(value)


def check_camera_randomizer(table: dict, source: str, base_dir: str) -> dict:
    """Check ``[camera.<kind>]``; returns ``{kind: params}`` with defaults filled (or {})."""
    if not table:
        return {}
    if len(table) != 1 or next(iter(table)) not in _CAMERA_KEYS:
        raise _job_error(f"{source}: [camera] takes one of [camera.orbit] or [camera.box], got {sorted(table)}")
    kind, params = next(iter(table.items()))
    where = f"{source}: [camera.{kind}]"
    if not isinstance(params, dict):
        raise _job_error(f"{where} must be a table")
    for key in params:
        if key not in _CAMERA_KEYS[kind]:
            raise _job_error(f"{where}: unknown key {key!r} (known: {', '.join(sorted(_CAMERA_KEYS[kind]))})")
    out = {"target": _vec3(params.get("target", [0.0, 0.0, 0.0]), "target", where),
           "focal_length": _amount(params.get("focal_length", DEFAULT_FOCAL_LENGTH), "focal_length", where)}
    if out["focal_length"] <= 0:
        raise _job_error(f"{where}: focal_length must be positive")
    if kind == "orbit":
        if "radius" not in params:
            raise _job_error(f"{where}: radius = [lo, hi] is required")
        out["radius"] = _range(params["radius"], "radius", where, lo_bound=0.0)
        if out["radius"][1] <= 0:
            raise _job_error(f"{where}: radius must be positive")
        out["elevation"] = _range(params.get("elevation", [20.0, 20.0]), "elevation", where)
        if not -90 < out["elevation"][0] <= out["elevation"][1] < 90:
            raise _job_error(f"{where}: elevation must lie in (-90, 90) degrees")
        out["azimuth"] = _range(params.get("azimuth", [0.0, 360.0]), "azimuth", where)
    else:
        for key in ("min", "max"):
            if key not in params:
                raise _job_error(f"{where}: {key} = [x, y, z] is required")
            out[key] = _vec3(params[key], key, where)
        if any(a > b for a, b in zip(out["min"], out["max"])):
            raise _job_error(f"{where}: min must be <= max on every axis")
    return {kind: out}


def check_randomizer(table: dict, position: int, source: str, base_dir: str) -> dict:
    """Check one ``[[randomize]]`` table; returns it normalised (ranges as [lo, hi], paths absolute)."""
    kind = table.get("kind")
    where = f"{source}: randomize[{position}]"
    if kind not in _KIND_KEYS:
        raise _job_error(f"{where}: kind must be one of {', '.join(_KIND_KEYS)}, got {kind!r}")
    where = f"{where} ({kind})"
    for key in table:
        if key not in _KIND_KEYS[kind] | {"kind", "prims"}:
            known = ", ".join(["kind", "prims", *sorted(_KIND_KEYS[kind])])
            raise _job_error(f"{where}: unknown key {key!r} (known: {known})")
    prims = table.get("prims")
    if not isinstance(prims, list) or not prims or not all(isinstance(p, str) and p.startswith("/") for p in prims):
        raise _job_error(f"{where}: prims must be a non-empty list of prim paths, got {prims!r}")
    out: dict = {"kind": kind, "prims": list(prims)}
    if kind == "light":
        if "intensity" in table:
            out["intensity"] = _range(table["intensity"], "intensity", where, lo_bound=0.0)
        if "color" in table:
            c = table["color"]
            if not isinstance(c, list) or len(c) != 2:
                raise _job_error(f"{where}: color must be [[r, g, b], [r, g, b]], got {c!r}")
            out["color"] = [_vec3(c[0], "color", where), _vec3(c[1], "color", where)]
        if "temperature" in table:
            out["temperature"] = _range(table["temperature"], "temperature", where, lo_bound=1000.0)
    elif kind == "dome":
        if "rotation" in table:
            out["rotation"] = _range(table["rotation"], "rotation", where)
        if "textures" in table:
            tex = table["textures"]
            if not isinstance(tex, list) or not tex or not all(isinstance(t, str) for t in tex):
                raise _job_error(f"{where}: textures must be a non-empty list of image files")
            tex = [os.path.normpath(os.path.join(base_dir, t)) for t in tex]
            for t in tex:
                if not os.path.isfile(t):
                    raise _job_error(f"{where}: texture {t}: no such file")
            out["textures"] = tex
    elif kind == "material":
        out["color_jitter"] = _amount(table.get("color_jitter", 0.0), "color_jitter", where, 1.0)
        out["roughness_jitter"] = _amount(table.get("roughness_jitter", 0.0), "roughness_jitter", where, 1.0)
    elif kind == "visibility":
        out["probability"] = _amount(table.get("probability", 0.5), "probability", where, 1.0)
    elif kind == "pose":
        out["translate"] = _amount(table.get("translate", 0.0), "translate", where)
        out["rotate"] = _amount(table.get("rotate", 0.0), "rotate", where, 180.0)
    return out


def check_prims(job, stage, path: str) -> None:
    """JobError naming the prim when a randomized prim is missing from ``stage`` or of the wrong kind."""
    from pxr import UsdGeom, UsdLux, UsdShade

    for position, r in enumerate(job.randomizers):
        for prim_path in r["prims"]:
            prim = stage.GetPrimAtPath(prim_path)
            where = f"{job.source}: randomize[{position}] ({r['kind']}): prim {prim_path}"
            if not prim:
                raise _job_error(f"{where}: no such prim in {path}")
            if r["kind"] in ("light", "dome") and not prim.HasAPI(UsdLux.LightAPI):
                raise _job_error(f"{where}: not a UsdLux light in {path}")
            if r["kind"] == "dome" and not prim.IsA(UsdLux.DomeLight):
                raise _job_error(f"{where}: not a DomeLight in {path}")
            if r["kind"] == "material":
                if not prim.IsA(UsdShade.Material) or _preview_surface(prim) is None:
                    raise _job_error(f"{where}: not a Material with a UsdPreviewSurface shader in {path}")
            if r["kind"] in ("pose", "visibility") and not prim.IsA(UsdGeom.Imageable):
                raise _job_error(f"{where}: not an imageable (geometry or Xform) prim in {path}")


# --- drawing and applying ----------------------------------------------------------------


def draw_values(job, item, stage) -> dict:
    """Draw every randomizer's values for ``item`` (reads base values from the composed ``stage``).

    Returns:
        ``{"camera": {...} or None, "edits": [{"kind", "prim", ...values}, ...]}``, JSON-able.
    """
    from pxr import Gf, Usd

    rng = np.random.default_rng(item.item_seed)
    tc = Usd.TimeCode.Default() if item.time_code is None else Usd.TimeCode(item.time_code)
    up = _up_vector(stage)
    camera = None
    if job.camera_randomizer:
        kind, p = next(iter(job.camera_randomizer.items()))
        target = np.array(p["target"])
        if kind == "orbit":
            radius = float(rng.uniform(*p["radius"]))
            elevation = math.radians(float(rng.uniform(*p["elevation"])))
            azimuth = math.radians(float(rng.uniform(*p["azimuth"])))
            e1, e2 = _ground_axes(up)
            ground = math.cos(azimuth) * e1 + math.sin(azimuth) * e2
            direction = math.cos(elevation) * ground + math.sin(elevation) * up
            eye = target + radius * direction
        else:
            eye = rng.uniform(p["min"], p["max"])
        camera = {
            "prim": item.camera or GENERATED_CAMERA,
            "eye": [float(v) for v in eye],
            "target": [float(v) for v in target],
            "up": [float(v) for v in up],
            "focal_length": p["focal_length"],
            "define": item.camera is None,
        }
    edits = []
    for r in job.randomizers:
        for prim_path in r["prims"]:
            prim = stage.GetPrimAtPath(prim_path)
            edit: dict = {"kind": r["kind"], "prim": prim_path}
            if r["kind"] == "light":
                if "intensity" in r:
                    edit["intensity"] = float(rng.uniform(*r["intensity"]))
                if "color" in r:
                    edit["color"] = [float(v) for v in rng.uniform(r["color"][0], r["color"][1])]
                if "temperature" in r:
                    edit["temperature"] = float(rng.uniform(*r["temperature"]))
            elif r["kind"] == "dome":
                if "rotation" in r:
                    angle = float(rng.uniform(*r["rotation"]))
                    edit["rotation"] = angle
                    edit["transform"] = _matrix_list(_local(prim, tc) * _rotation_about(up, angle))
                if "textures" in r:
                    edit["texture"] = r["textures"][int(rng.integers(len(r["textures"])))]
            elif r["kind"] == "material":
                shader = _preview_surface(prim)
                if r["color_jitter"] > 0:
                    base = np.array(_input_value(shader, "diffuseColor", (0.18, 0.18, 0.18), tc), np.float64)
                    offset = rng.uniform(-r["color_jitter"], r["color_jitter"], 3)
                    edit["diffuseColor"] = [float(v) for v in np.clip(base + offset, 0.0, 1.0)]
                if r["roughness_jitter"] > 0:
                    base = float(_input_value(shader, "roughness", 0.5, tc))
                    offset = float(rng.uniform(-r["roughness_jitter"], r["roughness_jitter"]))
                    edit["roughness"] = float(np.clip(base + offset, 0.0, 1.0))
                edit["shader"] = str(shader.GetPath())
            elif r["kind"] == "visibility":
                edit["visible"] = bool(rng.uniform() >= r["probability"])
            elif r["kind"] == "pose":
                offset = rng.uniform(-r["translate"], r["translate"], 3) if r["translate"] > 0 else np.zeros(3)
                angle = float(rng.uniform(-r["rotate"], r["rotate"])) if r["rotate"] > 0 else 0.0
                local = _local(prim, tc)
                m = _rotation_about(up, angle) * local
                m.SetTranslateOnly(local.ExtractTranslation() + Gf.Vec3d(*offset))
                edit["translate"] = [float(v) for v in offset]
                edit["rotate"] = angle
                edit["transform"] = _matrix_list(m)
            edits.append(edit)
    return {"camera": camera, "edits": edits}


def apply_values(stage, layer, values: dict, time_code: float | None) -> None:
    """Author ``values`` (from ``draw_values`` or a manifest line) into ``layer``, the session layer of ``stage``."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux

    stage.SetEditTarget(Usd.EditTarget(layer))
    tc = Usd.TimeCode.Default() if time_code is None else Usd.TimeCode(time_code)
    camera = values.get("camera")
    if camera:
        if camera["define"]:
            cam = UsdGeom.Camera.Define(stage, camera["prim"])
            cam.CreateFocalLengthAttr(float(camera["focal_length"]))
            cam.CreateClippingRangeAttr(Gf.Vec2f(0.01, 1.0e6))
        view = Gf.Matrix4d().SetLookAt(Gf.Vec3d(*camera["eye"]), Gf.Vec3d(*camera["target"]), Gf.Vec3d(*camera["up"]))
        _set_world_transform(stage.GetPrimAtPath(camera["prim"]), view.GetInverse(), tc)
    for edit in values.get("edits", []):
        prim = stage.GetPrimAtPath(edit["prim"])
        kind = edit["kind"]
        if kind == "light":
            light = UsdLux.LightAPI(prim)
            if "intensity" in edit:
                light.CreateIntensityAttr().Set(float(edit["intensity"]))
            if "color" in edit:
                light.CreateColorAttr().Set(Gf.Vec3f(*edit["color"]))
            if "temperature" in edit:
                light.CreateEnableColorTemperatureAttr().Set(True)
                light.CreateColorTemperatureAttr().Set(float(edit["temperature"]))
        elif kind == "dome":
            if "transform" in edit:
                _set_local_transform(prim, _matrix(edit["transform"]))
            if "texture" in edit:
                UsdLux.DomeLight(prim).CreateTextureFileAttr().Set(Sdf.AssetPath(edit["texture"]))
        elif kind == "material":
            shader = stage.GetPrimAtPath(edit["shader"])
            from pxr import UsdShade

            s = UsdShade.Shader(shader)
            if "diffuseColor" in edit:
                s.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*edit["diffuseColor"]))
            if "roughness" in edit:
                s.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(float(edit["roughness"]))
        elif kind == "visibility":
            UsdGeom.Imageable(prim).CreateVisibilityAttr().Set(
                UsdGeom.Tokens.inherited if edit["visible"] else UsdGeom.Tokens.invisible
            )
        elif kind == "pose":
            _set_local_transform(prim, _matrix(edit["transform"]))


# --- helpers -------------------------------------------------------------------------------


def _up_vector(stage) -> np.ndarray:
    from pxr import UsdGeom

    return np.array([0.0, 0.0, 1.0]) if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else np.array([0.0, 1.0, 0.0])


def _ground_axes(up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit axes spanning the ground plane (azimuth 0 along the first)."""
    if up[2] == 1.0:
        return np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    return np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])


def _rotation_about(up: np.ndarray, degrees: float):
    from pxr import Gf

    return Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(*up), degrees))


def _local(prim, tc):
    from pxr import UsdGeom

    return UsdGeom.Xformable(prim).GetLocalTransformation(tc)


def _matrix_list(m) -> list[float]:
    return [float(m[i][j]) for i in range(4) for j in range(4)]


def _matrix(values: list[float]):
    from pxr import Gf

    return Gf.Matrix4d(*[[values[4 * i + j] for j in range(4)] for i in range(4)])


def _set_local_transform(prim, m) -> None:
    """Replace the prim's local transform by ``m`` (one xformOp:transform, in the edit target)."""
    from pxr import UsdGeom

    xf = UsdGeom.Xformable(prim)
    xf.ClearXformOpOrder()
    xf.MakeMatrixXform().Set(m)


def _set_world_transform(prim, world, tc) -> None:
    from pxr import UsdGeom

    parent = UsdGeom.XformCache(tc).GetParentToWorldTransform(prim)
    _set_local_transform(prim, world * parent.GetInverse())


def _preview_surface(material_prim):
    """The UsdPreviewSurface shader prim under a Material (its surface output's source), or None."""
    from pxr import UsdShade

    mat = UsdShade.Material(material_prim)
    source = mat.ComputeSurfaceSource()
    shader = source[0] if source and source[0] else None
    if shader and shader.GetIdAttr().Get() == "UsdPreviewSurface":
        return shader.GetPrim()
    from pxr import Usd

    for child in Usd.PrimRange(material_prim):
        s = UsdShade.Shader(child)
        if s and s.GetIdAttr().Get() == "UsdPreviewSurface":
            return child
    return None


def _input_value(shader_prim, name: str, default, tc):
    from pxr import UsdShade

    inp = UsdShade.Shader(shader_prim).GetInput(name)
    if not inp:
        return default
    value = inp.Get(tc)
    return default if value is None else value
