"""warp_rt: a physically based ray tracer and sensor simulator for USD stages, in Warp kernels.

Public API::

    scene = warp_rt.load_stage("stages/cornell_box.usda")
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=256, height=256, spp=4))
    from warp_rt.output.exr import write_exr  # warp_rt.output.png.write_png for a PNG preview
    write_exr(film, "out.exr")

Heavy modules (pxr, warp, OpenEXR) are imported on first use, so ``import warp_rt`` is fast.
"""

from __future__ import annotations

from .core.errors import ResourceError, SettingsError, StageError, WarpRtError
from .core.film import Film
from .core.settings import AOV_NAMES, Integrator, RenderSettings

from .core import __version__

__all__ = [
    "AOV_NAMES",
    "Film",
    "Integrator",
    "RenderSettings",
    "ResourceError",
    "SettingsError",
    "StageError",
    "WarpRtError",
    "__version__",
    "load_stage",
    "render",
]


def load_stage(path: str, time: float | None = None, session_layer=None, subdiv_level: int | None = None,
               options=None, **overrides):
    """Open a USD stage and convert it to a :class:`warp_rt.core.scene.Scene` (host data).

    Args:
        path: a .usd/.usda/.usdc/.usdz file.
        time: time code to read transforms and attributes at; None = the stage's default time.
        session_layer: an ``Sdf.Layer`` of opinions composed over the file; None: none.
        subdiv_level: refinement level of subdivision surfaces (None: chosen per mesh; 0: control cages).
        options: a :class:`warp_rt.core.stage_options.StageOptions`; keyword arguments
            ``strict``, ``variants`` (``"PRIM:SET=VALUE"`` strings), ``load`` ("all"/"none"),
            ``purposes`` and ``default_light`` override its fields.

    Raises:
        StageError: the file is missing, unreadable, or holds nothing renderable; with
            ``strict=True`` also a reference, payload or sublayer that cannot be opened.
        SettingsError: an invalid option or an unknown variant.
    """
    from .usd import load_stage as _load

    return _load(path, time=time, session_layer=session_layer, subdiv_level=subdiv_level, options=options,
                 **overrides)


def render(scene, settings: RenderSettings | None = None) -> Film:
    """Render a Scene and return a :class:`Film` of numpy arrays."""
    from .sensors.camera_sensor import render_with_sensor  # the Film, then RenderSettings.sensor if any

    return render_with_sensor(scene, settings or RenderSettings())


def __getattr__(name: str):
    """``warp_rt.io`` (robotics outputs: ``warp_rt.io.McapRecorder``, KITTI) without an explicit import;
    loaded on first use so that ``import warp_rt`` stays light."""
    if name == "io":
        import importlib

        return importlib.import_module(".io", __name__)
    raise AttributeError(f"module 'warp_rt' has no attribute {name!r}")
