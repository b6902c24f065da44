"""USD importer: a composed stage -> :class:`warp_rt.core.scene.Scene` (host data only).

``load_stage`` opens the file (``stage``), walks the composed stage once
(``instancing`` places what ``geometry`` converts), and asks the readers of
materials, semantics, lights, cameras and render settings for the rest.
Everything skipped or approximated goes to ``Scene.warnings``.
"""

from __future__ import annotations

import dataclasses

from pxr import UsdGeom

from ..core.default_light import DEFAULT_LIGHT_WARNING, NO_LIGHT_WARNING, has_emitters
from ..core.errors import SettingsError, StageError
from ..core.stage_options import StageOptions, VariantSelection, parse_purposes, parse_variant
from ..core.scene import Scene, WarningLog
from ..core.settings import check_subdiv_level
from .camera import read_cameras
from .instancing import Placer
from .light_links import resolve_links
from .lights import read_lights
from .materials import MaterialLibrary
from .mtlx import prepare_mtlx_references
from .motion import read_motion, warn_moving_emitters
from .render_settings import read_conform_policy, read_render_resolution
from .semantics import SemanticLabels
from .skinning import pose_skinned_meshes
from .stage import open_stage, read_metrics, time_code
from .subdiv_lod import stage_view
from .textures import TextureLibrary

__all__ = ["load_stage"]


def load_stage(path: str, time: float | None = None, session_layer=None, subdiv_level: int | None = None,
               options: StageOptions | None = None, **overrides) -> Scene:
    """Open a USD stage and convert it to a Scene.

    Args:
        path: a .usd/.usda/.usdc/.usdz file.
        time: time code to read transforms and attributes at; None reads the
            default (unanimated) values, ``Usd.TimeCode.Default()``.  ``Scene.time``
            is then NaN (the value of the default time code).
        session_layer: an ``Sdf.Layer`` of opinions composed over the file (dataset
            randomizations); None: a fresh anonymous one.  Variant selections and posed
            skinned points are written on it.
        subdiv_level: meshes whose ``subdivisionScheme`` is not ``none`` (the schema's fallback is
            catmullClark) are refined to this level and drawn as their limit surface; None ("auto")
            picks a level per mesh from its projected size in the render camera
            (``warp_rt.usd.subdiv_lod``; ``options.view_camera`` / ``view_resolution``); 0 draws
            control cages.
        options: composition and drawing choices (strict, variants, payloads,
            purposes, default light); keyword arguments of the same names
            (``strict=True``, ...) override its fields.

    Returns:
        A validated Scene: meshes in prototype-local frames with one placement row
        per drawn instance, analytic Sphere/Cylinder/Plane shapes, tessellated
        Cube/Cone/Capsule, lights, cameras, materials and semantic labels.

    Raises:
        StageError: the file is missing, unreadable, corrupt, names an asset that
            cannot be found, holds invalid geometry (NaN points, negative sizes)
            or nothing renderable; with ``strict``, a reference, payload or sublayer
            that cannot be resolved (else it is a warning and the rest renders).
        SettingsError: an invalid option, or a variant selection naming a prim,
            variant set or variant that does not exist.
    """
    options = _options(options, overrides)
    subdiv_level = check_subdiv_level(subdiv_level)
    try:
        return _load_stage(path, time, options, session_layer, subdiv_level)
    except StageError as err:
        # readers that see one prim name only the prim: say which file it is in
        text = str(err)
        if str(path) not in text:
            raise StageError(f"{path}: {text}") from None
        raise


def _options(options: StageOptions | None, overrides: dict) -> StageOptions:
    base = options or StageOptions()
    unknown = sorted(set(overrides) - {f.name for f in dataclasses.fields(StageOptions)})
    if unknown:
        raise SettingsError(f"load_stage: unknown option(s) {', '.join(unknown)}")
    if "variants" in overrides:
        overrides["variants"] = tuple(v if isinstance(v, VariantSelection) else parse_variant(str(v))
                                      for v in overrides["variants"])
    if isinstance(overrides.get("purposes"), str):
        overrides["purposes"] = parse_purposes(overrides["purposes"])
    return dataclasses.replace(base, **overrides).validate()


def _load_stage(path: str, time: float | None, options: StageOptions, session_layer=None,
                subdiv_level: int | None = None) -> Scene:
    warnings = WarningLog()
    tc = time_code(time)
    mtlx_layers = prepare_mtlx_references(str(path), warnings)  # noqa: F841 - held while the stage opens
    stage = open_stage(path, warnings, options, session_layer=session_layer)
    pose_skinned_meshes(stage, tc, warnings)  # UsdSkel: posed points on the session layer
    xform_cache = UsdGeom.XformCache(tc)
    textures = TextureLibrary(warnings)
    materials = MaterialLibrary(stage, warnings, textures=textures)
    semantics = SemanticLabels(warnings, tc)
    purposes = (UsdGeom.Tokens.default_,) + tuple(options.purposes)
    cameras = read_cameras(stage, tc, xform_cache, warnings)
    view = None
    if subdiv_level is None:  # auto: from the render camera (warp_rt.usd.subdiv_lod)
        view = stage_view(stage, cameras, tc, purposes, read_metrics(stage).up_axis, options.view_camera,
                          options.view_resolution)
    placer = Placer(str(path), tc, xform_cache, materials, semantics, warnings, purposes=purposes,
                    subdiv_level=subdiv_level, subdiv_view=view)
    placer.place_stage(stage)
    placed = placer.finish()
    lights = read_lights(stage, tc, xform_cache, warnings, textures)
    lights = resolve_links(stage, lights, placed.instance_paths, warnings)  # collection:lightLink/shadowLink
    lit = has_emitters(lights, materials.materials)
    if not lit:
        warnings.add(DEFAULT_LIGHT_WARNING if options.default_light else NO_LIGHT_WARNING, "/")
    motion = read_motion(stage, tc, placed.prototypes, placed.instances, placed.instance_paths, placed.shapes,
                         cameras, warnings, lights=lights)
    warn_moving_emitters(motion, placed.prototypes, materials.materials, warnings)
    scene = Scene(
        source=str(path),
        time=float(tc.GetValue()),
        metrics=read_metrics(stage),
        materials=materials.materials,
        prototypes=placed.prototypes,
        instances=placed.instances,
        shapes=placed.shapes,
        lights=lights,
        cameras=cameras,
        semantic_labels=semantics.labels,
        instance_paths=placed.instance_paths,
        warnings=warnings,
        render_resolution=read_render_resolution(stage),
        conform_policy=read_conform_policy(stage),
        tessellated=placed.tessellated,
        textures=textures.textures,
        default_light=options.default_light and not lit,
        motion=motion,
    )
    scene.validate()
    return scene

