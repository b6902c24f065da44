"""Multi-channel OpenEXR output of a :class:`~warp_rt.core.film.Film` (plus JSON id sidecars).

Layout of the written file (single part, scanline, ZIP compression):

* beauty: ``R``, ``G``, ``B``, ``A`` -- HALF by default, FLOAT with ``half=False``;
* each AOV of ``film.aovs`` as ``<aov>.<C>`` with the suffixes of
  ``warp_rt.core.settings.AOV_CHANNELS`` (e.g. ``normals.X``); an AOV not listed there
  gets ``.Y`` (1 channel), ``.R/.G/.B`` (3) or ``.R/.G/.B/.A`` (4);
* geometric AOVs are always FLOAT (half would lose depth precision; +inf is kept),
  ``albedo`` follows ``half``, uint32 AOVs (``instance_id``, ``semantic_id``) are UINT;
* header: every ``film.metadata`` entry under its own key (str -> string,
  int/bool -> int, float -> float, 4x4 / 3x3 array -> M44f / M33f written row by
  row as given, length-2/3 vector -> V2f/V3f, sequence of str -> string vector,
  Enum -> its value, any other JSON-able value -> JSON string, None -> omitted),
  plus ``warp_rt_version``.

Sidecars next to ``<stem>.exr``: ``<stem>.instance_id.json`` ({id: {"prim", "index"}})
and ``<stem>.semantic_id.json`` ({id: label}) when those AOVs are in the film.
"""

from __future__ import annotations

import contextlib
import json
import logging
import numbers
import os
from enum import Enum

import numpy as np
import OpenEXR

from .atomic import atomic_write
from ..core.errors import SettingsError, WarpRtError
from ..core.film import Film
from ..core.settings import AOV_CHANNELS

class FilmContentError(WarpRtError, ValueError):
    """A Film whose arrays or metadata cannot be written (a WarpRtError; a ValueError as before)."""


#: Largest finite half float: what a larger finite value is clamped to in a HALF channel.
HALF_MAX = float(np.finfo(np.float16).max)

log = logging.getLogger("warp_rt")

#: Beauty channel names, in Film.beauty's last-axis order.
BEAUTY_CHANNELS: tuple[str, ...] = ("R", "G", "B", "A")

#: AOVs whose precision may drop to half with ``half=True`` (colours, not geometry).
HALF_ELIGIBLE_AOVS = frozenset({"albedo"})

#: Channel suffixes for AOVs not in AOV_CHANNELS, by channel count.
GENERIC_CHANNELS: dict[int, tuple[str, ...]] = {1: ("Y",), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}

#: AOVs that get a JSON sidecar: aov name -> Film attribute holding the id map.
SIDECAR_MAPS: dict[str, str] = {"instance_id": "instance_map", "semantic_id": "semantic_map"}

#: Header attributes OpenEXR sets itself; metadata may not overwrite them.
RESERVED_HEADER_KEYS = frozenset(
    {
        "channels",
        "compression",
        "dataWindow",
        "displayWindow",
        "lineOrder",
        "pixelAspectRatio",
        "screenWindowCenter",
        "screenWindowWidth",
        "type",
        "tiles",
        "name",
        "version",
        "chunkCount",
    }
)

#: Numeric array shapes stored as typed attributes: M44f, M33f, V2f, V3f.
MATRIX_VECTOR_SHAPES = ((4, 4), (3, 3), (2,), (3,))

#: Largest value a UINT channel holds.
_UINT32_MAX = np.iinfo(np.uint32).max


def aov_channel_names(name: str, num_channels: int) -> tuple[str, ...]:
    """Return the EXR channel suffixes of an AOV.

    Args:
        name: AOV name (key of ``film.aovs``).
        num_channels: channel count of its array (1 for an [H, W] array).

    Raises:
        ValueError: the count does not match AOV_CHANNELS, or an unknown AOV has no generic layout.
    """
    if name in AOV_CHANNELS:
        suffixes = AOV_CHANNELS[name][0]
        if len(suffixes) != num_channels:
            raise ValueError(f"AOV {name!r} has {num_channels} channels, expected {len(suffixes)}")
        return suffixes
    if num_channels not in GENERIC_CHANNELS:
        raise ValueError(f"AOV {name!r}: no EXR channel layout for {num_channels} channels")
    return GENERIC_CHANNELS[num_channels]


def _as_uint32(name: str, array: np.ndarray) -> np.ndarray:
    """Return an integer AOV as uint32, refusing values that do not fit."""
    if array.dtype == np.uint32:
        return array
    if not np.issubdtype(array.dtype, np.integer):
        raise ValueError(f"AOV {name!r} must be an integer array, got {array.dtype}")
    if array.size and (array.min() < 0 or array.max() > _UINT32_MAX):
        raise ValueError(f"AOV {name!r} has ids outside the uint32 range")
    return array.astype(np.uint32)


def _aov_planes(name: str, array: np.ndarray, shape: tuple[int, int], half: bool) -> dict[str, np.ndarray]:
    """Split one AOV into EXR channel planes ``<name>.<C>`` -> [H, W] array."""
    array = np.asarray(array)
    if array.shape[:2] != shape or array.ndim not in (2, 3):
        raise ValueError(f"AOV {name!r} has shape {array.shape}, expected {shape} or {shape} + (C,)")
    stack = array[..., None] if array.ndim == 2 else array
    suffixes = aov_channel_names(name, stack.shape[2])
    wants_uint = (name in AOV_CHANNELS and AOV_CHANNELS[name][1] == "uint32") or (
        name not in AOV_CHANNELS and np.issubdtype(array.dtype, np.integer)
    )
    if wants_uint:
        stack = _as_uint32(name, stack)
    else:
        stack = _to_half(stack, name) if (half and name in HALF_ELIGIBLE_AOVS) else stack.astype(np.float32, copy=False)
    return {f"{name}.{c}": np.ascontiguousarray(stack[..., i]) for i, c in enumerate(suffixes)}


def _to_half(array: np.ndarray, name: str) -> np.ndarray:
    """float16 copy of ``array`` with finite values beyond the half range clamped to +-HALF_MAX.

    A radiance above 65504 (an emitter of 1e6, a sun seen directly) would otherwise become
    +inf in the file.  The clamp is logged once per write, naming the channel group.
    """
    a = np.asarray(array, np.float32)
    over = np.isfinite(a) & (np.abs(a) > HALF_MAX)
    if over.any():
        log.warning("%s: %d values beyond the half-float range (|x| > %g) clamped; write FLOAT (--float) "
                    "to keep them", name, int(over.sum()), HALF_MAX)
        a = np.where(over, np.sign(a) * HALF_MAX, a)
    return a.astype(np.float16)


def _header_value(key: str, value: object) -> object:
    """Convert one metadata value to a type the OpenEXR bindings store as an attribute."""
    if key in RESERVED_HEADER_KEYS:
        raise ValueError(f"metadata key {key!r} is a reserved EXR header attribute")
    if isinstance(value, Enum):
        value = value.value
    if isinstance(value, str):
        return str(value)
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
        return [str(v.value) if isinstance(v, Enum) else str(v) for v in value]
    if isinstance(value, (np.ndarray, list, tuple)):
        array = np.asarray(value)
        if np.issubdtype(array.dtype, np.number) and array.shape in MATRIX_VECTOR_SHAPES:
            return np.ascontiguousarray(array, dtype=np.float32)
    try:  # anything else JSON can hold (dicts, empty or mixed lists) goes in as a JSON string
        return json.dumps(value.tolist() if isinstance(value, np.ndarray) else value)
    except TypeError:
        raise TypeError(f"metadata {key!r}: cannot store a {type(value).__name__} in an EXR header") from None


def build_exr(film: Film, half: bool = True) -> tuple[dict, dict[str, np.ndarray]]:
    """Build the EXR header and channel planes of a Film (no file access).

    Args:
        film: the render; beauty is [H, W, 4] float32.
        half: store beauty (and albedo) as 16-bit half floats.

    Returns:
        (header dict, channel name -> [H, W] array of float16/float32/uint32).
    """
    from ..core import __version__

    beauty = np.asarray(film.beauty)
    if beauty.ndim != 3 or beauty.shape[2] != len(BEAUTY_CHANNELS):
        raise ValueError(f"Film.beauty must be [H, W, 4], got shape {beauty.shape}")
    shape = beauty.shape[:2]
    beauty = _to_half(beauty, "beauty") if half else beauty.astype(np.float32, copy=False)
    channels = {c: np.ascontiguousarray(beauty[..., i]) for i, c in enumerate(BEAUTY_CHANNELS)}
    for name, array in film.aovs.items():
        planes = _aov_planes(name, array, shape, half)
        clash = channels.keys() & planes.keys()
        if clash:
            raise ValueError(f"AOV {name!r} repeats EXR channel {sorted(clash)[0]!r}")
        channels.update(planes)
    header: dict[str, object] = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    for key, value in film.metadata.items():
        if value is not None:  # None: no value, no attribute
            header[key] = _header_value(key, value)
    header["warp_rt_version"] = __version__
    return header, channels


def sidecar_path(path: str | os.PathLike, aov: str) -> str:
    """Return ``<stem>.<aov>.json`` next to the EXR ``path`` (stem = path without extension)."""
    stem, _ = os.path.splitext(os.fspath(path))
    return f"{stem}.{aov}.json"


def _sidecar_text(id_map: dict) -> str:
    """Serialize an id map as JSON with ids as decimal string keys, in ascending id order."""
    return json.dumps({str(int(k)): id_map[k] for k in sorted(id_map, key=int)}, indent=2, sort_keys=False) + "\n"


def write_exr(film: Film, path: str | os.PathLike, half: bool = True) -> None:
    """Write a Film as one multi-channel EXR (and id sidecars), atomically.

    All files are first written to temporaries in the output directory; the
    sidecars are moved into place first and the EXR last, so an EXR on disk
    always has complete sidecars.  On any error no new file is left behind.

    Args:
        film: the render (see :class:`~warp_rt.core.film.Film` for array shapes).
        path: output ``.exr`` file.
        half: beauty and albedo as HALF (True) or FLOAT (False); geometry is always FLOAT.

    Raises:
        SettingsError: the output directory is missing or not writable (names ``path``).
        FilmContentError: the Film's arrays or metadata cannot be stored (wrong shapes,
            dtypes, header values); nothing is written.
    """
    try:
        path = os.fspath(path)
    except TypeError:
        raise SettingsError(f"write_exr: the path must be a str or os.PathLike, got {type(path).__name__}") from None
    if not isinstance(film, Film):
        raise WarpRtError(f"write_exr: needs a warp_rt Film, got {type(film).__name__}")
    try:
        header, channels = build_exr(film, half=half)
    except (ValueError, TypeError) as err:
        raise FilmContentError(f"cannot write {path}: {err}") from None
    sidecars = {
        sidecar_path(path, aov): _sidecar_text(getattr(film, attr))
        for aov, attr in SIDECAR_MAPS.items()
        if aov in film.aovs
    }
    with contextlib.ExitStack() as stack:
        tmp_exr = stack.enter_context(atomic_write(path))  # entered first, so replaced last
        for side_path, text in sidecars.items():
            tmp_side = stack.enter_context(atomic_write(side_path))
            with open(tmp_side, "w", encoding="utf-8") as f:
                f.write(text)
        try:
            OpenEXR.File(header, channels).write(tmp_exr)
        except OSError as err:
            raise SettingsError(f"cannot write {path}: {err.strerror or err}") from None


def read_exr(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read every channel of a single-part EXR.

    Args:
        path: an ``.exr`` file.

    Returns:
        channel name -> [H, W] array (float16 for HALF, float32 for FLOAT, uint32 for UINT).

    Raises:
        SettingsError: the file is missing or not a readable EXR.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise SettingsError(f"cannot read {path}: no such file")
    try:
        with OpenEXR.File(path, separate_channels=True) as f:
            return {name: np.array(ch.pixels) for name, ch in f.channels().items()}
    except (RuntimeError, OSError) as err:
        raise SettingsError(f"cannot read {path}: {err}") from None


def read_exr_header(path: str | os.PathLike) -> dict:
    """Return the header attributes of an EXR (name -> value) without reading pixels."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise SettingsError(f"cannot read {path}: no such file")
    try:
        with OpenEXR.File(path, header_only=True) as f:
            return dict(f.header())
    except (RuntimeError, OSError) as err:
        raise SettingsError(f"cannot read {path}: {err}") from None
