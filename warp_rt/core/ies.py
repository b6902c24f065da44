"""IES LM-63 photometric files (1986/1991/1995/2002 layouts): parsing and the table the device samples.

Written here rather than taken from PyPI: the packages found (``ies``-named viewers and
converters) are unmaintained single-author scripts without an API for the raw candela
grid and angles; the format is a handful of numbers after a ``TILT=`` line, and this
parser reads exactly what UsdLux needs and fails with a one-line message otherwise.

Type C photometry only (the one used for luminaires): vertical angle 0 is the nadir,
which UsdLux maps to the light's emission axis (local -Z); horizontal angles turn about
it from local +X toward +Y.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


class IesError(ValueError):
    """A file that is not a readable LM-63 profile (message names the file and the reason)."""


@dataclass(frozen=True)
class IesProfile:
    """One photometric web.

    ``vertical`` [V] and ``horizontal`` [H] angles [deg], ascending; ``candela`` [H, V]
    luminous intensity [cd] (multiplier applied).
    """

    vertical: np.ndarray
    horizontal: np.ndarray
    candela: np.ndarray

    def mean_intensity(self) -> float:
        """Solid-angle mean of the intensity over the sphere [cd] (power / 4 pi), by the table's patches.

        The table is integrated piecewise linearly in the vertical angle (trapezoids in
        cos theta) and by horizontal sectors, with the symmetry the last horizontal
        angle implies (0: rotationally symmetric, 90: quadrants, 180: bilateral).
        """
        v = np.radians(self.vertical)
        h = self.horizontal
        # intensity averaged over each horizontal sector, weighted by its share of the turn
        if len(h) == 1:
            per_v = self.candela[0][None, :]
            weights = np.array([1.0])
        else:
            span = h[-1] - h[0]
            mids = 0.5 * (self.candela[1:] + self.candela[:-1])
            per_v = mids
            weights = np.diff(h) / span
        profile = (weights[:, None] * per_v).sum(axis=0)  # [V] azimuthal mean
        # integral of I(theta) sin(theta) dtheta over the covered range, trapezoids
        integrand = profile * np.sin(v)
        integral = float(np.sum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(v))) if len(v) > 1 else 0.0
        return integral / 2.0  # mean over the sphere: (2 pi * integral) / (4 pi)


def parse_ies(text: str, name: str = "<ies>") -> IesProfile:
    """Parse the text of an LM-63 file.

    Raises:
        IesError: no TILT line, too few numbers, a non type-C web, or non-finite values.
    """
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    tilt_at = next((i for i, line in enumerate(lines) if line.strip().upper().startswith("TILT")), None)
    if tilt_at is None:
        raise IesError(f"{name}: not an IES LM-63 file (no TILT= line)")
    tokens = " ".join(lines[tilt_at + 1:]).replace(",", " ").split()
    try:
        numbers = [float(t) for t in tokens]
    except ValueError as exc:
        raise IesError(f"{name}: garbled number in the photometric data ({exc})") from None
    pos = 0
    if lines[tilt_at].split("=", 1)[-1].strip().upper() == "INCLUDE":
        if len(numbers) < 2:
            raise IesError(f"{name}: truncated TILT=INCLUDE block")
        pairs = int(numbers[1])
        pos = 2 + 2 * pairs  # lamp-to-luminaire geometry, count, angles, factors (tilt is ignored)
    head = numbers[pos:pos + 13]
    if len(head) < 13:
        raise IesError(f"{name}: truncated photometric header (13 numbers expected after TILT)")
    multiplier, n_v, n_h, kind = head[2], int(head[3]), int(head[4]), int(head[5])
    if kind != 1:
        raise IesError(f"{name}: photometric type {kind} not supported (type C = 1 only)")
    if n_v < 1 or n_h < 1:
        raise IesError(f"{name}: {n_v} vertical / {n_h} horizontal angles")
    body = numbers[pos + 13:]
    need = n_v + n_h + n_v * n_h
    if len(body) < need:
        raise IesError(f"{name}: {len(body)} numbers for {need} (angles and candela table)")
    vertical = np.asarray(body[:n_v], np.float64)
    horizontal = np.asarray(body[n_v:n_v + n_h], np.float64)
    candela = np.asarray(body[n_v + n_h:need], np.float64).reshape(n_h, n_v) * multiplier
    if not (np.all(np.isfinite(candela)) and np.all(np.isfinite(vertical)) and np.all(np.isfinite(horizontal))):
        raise IesError(f"{name}: non-finite values")
    if np.any(np.diff(vertical) < 0) or np.any(np.diff(horizontal) < 0):
        raise IesError(f"{name}: angles not ascending")
    if vertical[0] < 0.0 or vertical[-1] > 180.0:
        raise IesError(f"{name}: vertical angles outside [0, 180]")
    return IesProfile(vertical, horizontal, np.maximum(candela, 0.0))


def read_ies(path: str | Path) -> IesProfile:
    """Read and parse an LM-63 file (IesError when it cannot be read or parsed)."""
    try:
        text = Path(path).read_text(encoding="latin-1")
    except OSError as exc:
        raise IesError(f"{path}: cannot read IES file ({exc.strerror or exc})") from None
    return parse_ies(text, str(path))


def write_ies(profile: IesProfile, path: str | Path) -> None:
    """Write ``profile`` as an LM-63-2002 file (tests and examples)."""
    v, h, c = profile.vertical, profile.horizontal, profile.candela
    lines = ["IESNA:LM-63-2002", "[TEST] warp_rt", "TILT=NONE",
             f"1 -1 1 {len(v)} {len(h)} 1 2 0 0 0", "1 1 0",
             " ".join(f"{x:g}" for x in v), " ".join(f"{x:g}" for x in h)]
    lines += [" ".join(f"{x:.9g}" for x in row) for row in c]
    Path(path).write_text("\n".join(lines) + "\n", encoding="latin-1")
