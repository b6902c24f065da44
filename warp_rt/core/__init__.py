"""Plain host data and settings: no pxr, no Warp.

``scene`` (the Scene a stage becomes), ``settings`` (RenderSettings), ``film`` (the Film a render returns),
``errors``, ``motion_keys`` (transform keys and their interpolation), ``camera_model`` (projection
windows and rays on the host), ``auto_camera`` and ``default_light`` (what a stage without them gets),
``scene_checks``, ``stage_options``, ``preset_files`` (sensor presets as TOML), ``startup`` and
``library_warnings`` (the process around a command).
"""

#: The package version (also the facade's ``warp_rt.__version__``; written into EXR headers and manifests).
__version__ = "0.1.0"
