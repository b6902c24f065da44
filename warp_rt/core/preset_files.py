"""Sensor presets as TOML files: a built-in name or a user's ``.toml`` path, read with one-line errors.

One home for what the camera sensor (``sensors/camera_sensor.py``) and the lidar
(``sensors/lidar/presets.py``) presets share: how a name is told from a path, where the built-in
files live, and how unreadable or invalid files are reported (naming the option and the file).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from .errors import SettingsError


def read_preset_toml(spec: str | os.PathLike, preset_dir: Path, option: str, unknown_hint: str) -> tuple[Path, dict]:
    """``(path, table)`` of the preset ``spec``: a built-in name (``preset_dir/NAME.toml``) or a TOML path.

    A spec ending in ``.toml`` or holding a path separator is a file; anything else a built-in name.

    Args:
        spec: the preset name or file the user gave.
        preset_dir: folder of the built-in presets.
        option: the option named in errors (e.g. ``"--sensor"``).
        unknown_hint: the end of the error for an unknown name (e.g. the list of presets).

    Raises:
        SettingsError: no such file, unknown preset, unreadable file or invalid TOML (one line).
    """
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib

    text = os.fspath(spec)
    if text.lower().endswith(".toml") or os.sep in text:
        path = Path(text)
        if not path.is_file():
            raise SettingsError(f"{option} {text}: no such file")
    else:
        path = preset_dir / f"{text}.toml"
        if not path.is_file():
            raise SettingsError(f"{option} {text}: {unknown_hint}")
    try:
        return path, tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        raise SettingsError(f"{option} {path}: cannot read: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise SettingsError(f"{option} {path}: not valid TOML: {err}") from None
