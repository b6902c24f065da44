"""Opening a USD stage: every failure becomes one StageError line naming the file.

pxr reports open failures as ``Tf.ErrorException`` (a multi-line dump of C++
locations) and unresolvable references or sublayers as warnings printed straight
to the process's stderr.  Both are captured here: a root layer that cannot be
opened is one StageError line; an unresolvable or unreadable reference, payload or
sublayer (a missing file, a ``.mtlx`` file usd-core cannot read) is one warning-summary
entry naming the asset and where it was introduced, read from
``Usd.Stage.GetCompositionErrors()`` (PcpErrors), and fatal only with ``strict``.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

from pxr import Sdf, Tf, Usd, UsdGeom

from ..core.errors import SettingsError, StageError
from ..core.scene import StageMetrics, WarningLog
from ..core.stage_options import StageOptions

#: Composition errors that mean "a file or prim that a reference, payload or sublayer
#: names is not there or cannot be read".  They are warnings (the rest of the stage
#: renders, as in every USD application) unless ``StageOptions.strict``.
#: Other composition errors (e.g. a bad variant selection) are always warnings.
UNRESOLVED_COMPOSITION_ERRORS = ("InvalidAssetPath", "InvalidSublayerPath", "MutedAssetPath", "UnresolvedPrimPath")


#: C and C++ code writes to this file descriptor whatever Python's sys.stderr is
#: (under pytest's capture, sys.stderr may have no file descriptor at all).
STDERR_FD = 2


@contextlib.contextmanager
def captured_stderr() -> Iterator[list[str]]:
    """Capture what C++ code writes to file descriptor 2 (pxr's diagnostic output).

    Yields a list that holds the captured text (one string) once the block exits.
    """
    out: list[str] = []
    fd = STDERR_FD
    try:
        saved = os.dup(fd)
    except OSError:  # no file descriptor 2 (embedded interpreter): nothing to capture
        yield out
        return
    sys.stderr.flush()
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), fd)
        try:
            yield out
        finally:
            sys.stderr.flush()
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read().decode("utf-8", "replace"))


def _first_message(exc: Exception) -> str:
    """The most specific line of a Tf.ErrorException: its first quoted commentary."""
    text = str(exc).strip()
    for line in text.splitlines():
        line = line.strip()
        if " : '" in line:
            return line.split(" : '", 1)[1].rstrip("'").strip()
        if line:
            return line
    return type(exc).__name__


def _site_path(err) -> str:
    """Prim path where a composition error was introduced ("/" for a layer stack's sublayers)."""
    try:
        return str(err.rootSite.path)
    except AttributeError:
        return "/"


def _composition_problems(stage: Usd.Stage) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """(unresolved, other) composition errors of an opened stage as (message, prim path), deduplicated.

    The message names the asset and where it was introduced (pxr's PcpError text, e.g.
    "Could not open asset @x.usda@ for reference introduced by @root.usda@</World/A>").
    A sublayer error is reported by the root and by the session layer stack: once here.
    """
    unresolved: dict[str, str] = {}
    other: dict[str, str] = {}
    for err in stage.GetCompositionErrors():
        name = type(err).__name__
        message = re.sub(r":SDF_FORMAT_ARGS:[^@]*@", "@", " ".join(str(err).split()))
        message = message.removesuffix(".").removesuffix("; skipping")
        kind = unresolved if any(key in name for key in UNRESOLVED_COMPOSITION_ERRORS) else other
        kind.setdefault(message, _site_path(err))
    return list(unresolved.items()), list(other.items())


def _select_variants(stage: Usd.Stage, path: str, options: StageOptions) -> None:
    """Apply ``--variant`` selections on the session layer (the stage recomposes after each)."""
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        for sel in options.variants:
            prim = stage.GetPrimAtPath(sel.prim) if Sdf.Path.IsValidPathString(sel.prim) else Usd.Prim()
            if not prim:
                raise SettingsError(f"--variant {sel}: no prim {sel.prim} in {path}")
            sets = prim.GetVariantSets()
            if not sets.HasVariantSet(sel.variant_set):
                known = ", ".join(sets.GetNames()) or "none"
                raise SettingsError(f"--variant {sel}: {sel.prim} in {path} has no variant set "
                                    f"{sel.variant_set!r} (variant sets: {known})")
            vset = sets.GetVariantSet(sel.variant_set)
            names = vset.GetVariantNames()
            if sel.value not in names:
                raise SettingsError(f"--variant {sel}: variant set {sel.variant_set} of {sel.prim} has no variant "
                                    f"{sel.value!r} (variants: {', '.join(names) or 'none'})")
            vset.SetVariantSelection(sel.value)


def open_stage(path: str, warnings: WarningLog, options: StageOptions | None = None,
               session_layer: Sdf.Layer | None = None) -> Usd.Stage:
    """Open a stage, load its payloads (``options.load``) and apply variant selections.

    Args:
        path: a .usd/.usda/.usdc/.usdz file.
        warnings: receives composition errors: each reference, payload or sublayer
            that cannot be resolved or read (which asset, introduced where) is one
            entry "composition error (skipped): ..." and the rest of the stage renders.
        options: strictness, variants, payload loading (default: StageOptions()).
        session_layer: opinions composed over the file (``warp_rt.datasets`` randomizations);
            None: a fresh empty session layer.  Variant selections and posed skinned points
            are written on it; the user's files are never edited.

    Raises:
        StageError: missing, unreadable, corrupt or truncated root layer; with
            ``options.strict``, any reference, payload or sublayer that cannot be resolved.
        SettingsError: a ``--variant`` naming a prim, variant set or variant that does not exist.
    """
    options = options or StageOptions()
    p = Path(path)
    if not p.is_file():
        raise StageError(f"{path}: no such file" if not p.exists() else f"{path}: not a file")
    if not os.access(p, os.R_OK):
        raise StageError(f"{path}: file is not readable")
    load = Usd.Stage.LoadAll if options.load == "all" else Usd.Stage.LoadNone
    mark = Tf.Error.Mark()
    with captured_stderr() as printed:
        try:
            if session_layer is None:
                stage = Usd.Stage.Open(str(p), load)
            else:
                root = Sdf.Layer.FindOrOpen(str(p))
                stage = Usd.Stage.Open(root, session_layer, load) if root else None
                failure = "cannot read the root layer"
        except Tf.ErrorException as exc:
            stage = None
            failure = _first_message(exc)
        try:
            if stage is not None and options.variants:
                _select_variants(stage, str(path), options)
        finally:
            mark.Clear()
    if stage is None:
        raise StageError(f"{path}: cannot open USD stage: {failure}")
    unresolved, other = _composition_problems(stage)
    if unresolved and options.strict:
        more = f" (and {len(unresolved) - 1} more)" if len(unresolved) > 1 else ""
        raise StageError(f"{path}: {unresolved[0][0]}{more} (--strict)")
    for message, site in unresolved:
        warnings.add(f"composition error (skipped, the rest rendered): {message}", site)
    for message, site in other:
        warnings.add(f"composition error: {message}", site)
    if not unresolved and not other and printed and printed[0].strip():
        sys.stderr.write(printed[0])  # unrelated diagnostics: pass them on
    return stage


def read_metrics(stage: Usd.Stage) -> StageMetrics:
    """The stage's metersPerUnit and upAxis (schema fallbacks when unauthored)."""
    return StageMetrics(
        meters_per_unit=float(UsdGeom.GetStageMetersPerUnit(stage)),
        up_axis=str(UsdGeom.GetStageUpAxis(stage)),
        time_codes_per_second=float(stage.GetTimeCodesPerSecond()) or 24.0,
    )


def time_code(time: float | None) -> Usd.TimeCode:
    """None -> Usd.TimeCode.Default(); a float -> that time code."""
    if time is None:
        return Usd.TimeCode.Default()
    if not math.isfinite(time):
        raise StageError(f"time code must be finite, got {time!r}")
    return Usd.TimeCode(float(time))
