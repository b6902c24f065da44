"""``UsdGeom.Points`` and ``UsdGeom.BasisCurves`` as analytic spheres and cylinders, or oriented ribbons.

Points: one analytic sphere per point, of diameter its width (``widths`` with
vertex/varying interpolation, a constant width, else the schema's fallback width 1
-- UsdGeom leaves the fallback to the renderer; Storm uses 1).

BasisCurves (``type`` linear or cubic with ``basis`` bezier, bspline or catmullRom;
``wrap`` nonperiodic, periodic or pinned): round tubes of their widths.  A cubic curve
is evaluated at :data:`CUBIC_SAMPLES` points per segment; the resulting polyline (a
linear curve as authored) is drawn as one analytic cylinder per segment (radius the
mean of its two end widths / 2) with an analytic sphere at every vertex, so joints and
ends are round.  A straight segment of constant width is therefore exact: depths are
those of a cylinder in closed form.

As the schema says ("curves with only widths defined are imaged as tubes with radius
width / 2; curves with both widths and normals are imaged as ribbons oriented in the
direction of the interpolated normal vectors"), a curve with authored ``normals`` (or
``primvars:normals``) is an **oriented ribbon** (:func:`ribbon_mesh`): a double-sided
triangle strip over the same polyline, its width across ``normal x tangent``.  Curves
without normals are tubes; camera-facing ribbons (what some renderers draw for
widths-only curves) are not made, as the schema asks for tubes.  Normals whose count
does not fit their interpolation fall back to tubes (warned once).

Written here rather than taken from a library: the shapes are the analytic ones the
renderer already intersects; what remains is the UsdGeom basis matrices (the
schema's ``vstep`` rules) and the frame of each segment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

from ..core.errors import StageError
from ..core.scene import ShapeKind
from ..core.scene_checks import FLOAT32_MAX

#: Points evaluated per cubic segment (the polyline of a cubic curve has this many segments per span).
CUBIC_SAMPLES = 8
#: Width of a point or curve vertex when ``widths`` is not authored [scene units].
FALLBACK_WIDTH = 1.0

#: Cubic basis matrices (UsdGeom.BasisCurves): p(t) = [t^3 t^2 t 1] M [p0 p1 p2 p3]^T, and the vstep.
_BASES = {
    "bezier": (np.array([[-1, 3, -3, 1], [3, -6, 3, 0], [-3, 3, 0, 0], [1, 0, 0, 0]], np.float64), 3),
    "bspline": (np.array([[-1, 3, -3, 1], [3, -6, 3, 0], [-3, 0, 3, 0], [1, 4, 1, 0]], np.float64) / 6.0, 1),
    "catmullRom": (np.array([[-1, 3, -3, 1], [2, -5, 4, -1], [-1, 0, 1, 0], [0, 2, 0, 0]], np.float64) / 2.0, 1),
}


@dataclass(frozen=True)
class ShapeRows:
    """Analytic shapes in the prim's local frame: kinds [K], frames [K, 4, 4] (canonical -> local), params [K, 4],
    element [K] (the point or curve vertex each shape stands for, for per-element primvars)."""

    kind: np.ndarray
    frame: np.ndarray
    params: np.ndarray
    element: np.ndarray


def _authored_widths(prim: Usd.Prim, time: Usd.TimeCode, where: str) -> np.ndarray:
    """The ``widths`` attribute at ``time`` as float64 [k] (empty when unauthored); NaN, Inf or a negative
    width is a StageError naming ``where``."""
    attr = prim.GetAttribute("widths")
    raw = attr.Get(time) if attr else None
    w = np.asarray(raw if raw is not None else [], np.float64).reshape(-1)
    if not np.all(np.isfinite(w)):
        raise StageError(f"{where}: widths contain NaN or Inf")
    if np.any(w < 0):
        raise StageError(f"{where}: negative width {float(w.min()):g}")
    return w


def _widths(prim: Usd.Prim, time: Usd.TimeCode, count: int, where: str) -> np.ndarray:
    """[count] width per point / curve vertex (constant and per-vertex widths; fallback FALLBACK_WIDTH)."""
    w = _authored_widths(prim, time, where)
    if w.size == 0:
        return np.full(count, FALLBACK_WIDTH)
    if w.size == 1:
        return np.full(count, float(w[0]))
    if w.size >= count:
        return w[:count]
    return np.full(count, float(w[0]))  # uniform / varying widths of cubic curves: the first (approximation)


def _points(prim: Usd.Prim, time: Usd.TimeCode, where: str) -> np.ndarray:
    raw = UsdGeom.PointBased(prim).GetPointsAttr().Get(time)
    p = np.asarray(raw if raw is not None else [], np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(p)):
        raise StageError(f"{where}: points contain NaN or Inf")
    return p


def _translate(p: np.ndarray) -> np.ndarray:
    m = np.repeat(np.eye(4)[None], len(p), axis=0)
    m[:, :3, 3] = p
    return m


def points_shapes(prim: Usd.Prim, time: Usd.TimeCode, where: str) -> ShapeRows:
    """A UsdGeom.Points as spheres (radius width / 2) at its points."""
    p = _points(prim, time, where)
    r = 0.5 * _widths(prim, time, len(p), where)
    keep = r > 0
    params = np.zeros((int(keep.sum()), 4), np.float32)
    params[:, 0] = r[keep]
    return ShapeRows(np.full(int(keep.sum()), int(ShapeKind.SPHERE), np.int32), _translate(p[keep]), params,
                     np.nonzero(keep)[0])


def _segment_frames(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[S, 4, 4] frames taking the canonical cylinder (axis +Z, centred) onto segments a -> b (rigid)."""
    d = b - a
    length = np.linalg.norm(d, axis=1)
    z = d / np.maximum(length, 1e-300)[:, None]
    helper = np.where(np.abs(z[:, [0]]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    x = np.cross(helper, z)
    x /= np.linalg.norm(x, axis=1)[:, None]
    y = np.cross(z, x)
    m = np.repeat(np.eye(4)[None], len(a), axis=0)
    m[:, :3, 0], m[:, :3, 1], m[:, :3, 2] = x, y, z
    m[:, :3, 3] = 0.5 * (a + b)
    return m


def _cubic_polyline(cv: np.ndarray, w: np.ndarray, basis: str, wrap: str) -> tuple[np.ndarray, np.ndarray]:
    """Polyline points [N, 3] and widths [N] of one cubic curve (UsdGeom vstep rules)."""
    matrix, vstep = _BASES[basis]
    if wrap == "periodic":
        cv = np.concatenate([cv, cv[:3]]) if basis != "bezier" else np.concatenate([cv, cv[:1]])
        w = np.concatenate([w, w[:3]]) if basis != "bezier" else np.concatenate([w, w[:1]])
    elif wrap == "pinned" and basis in ("bspline", "catmullRom") and len(cv) >= 2:
        # pinned: phantom end points make the curve reach its first and last control points
        first = 2 * cv[0] - cv[1]
        last = 2 * cv[-1] - cv[-2]
        cv = np.concatenate([first[None], cv, last[None]])
        w = np.concatenate([w[:1], w, w[-1:]])
    if len(cv) < 4:
        return cv, w
    t = np.linspace(0.0, 1.0, CUBIC_SAMPLES + 1)
    tt = np.stack([t**3, t**2, t, np.ones_like(t)], axis=1) @ matrix  # [S+1, 4] weights
    pts, wid = [], []
    for start in range(0, len(cv) - 3, vstep):
        seg = cv[start:start + 4]
        pts.append(tt @ seg if not pts else (tt @ seg)[1:])
        ws = np.linspace(w[start + 1 if basis != "bezier" else start], w[start + 2 if basis != "bezier" else start + 3],
                         CUBIC_SAMPLES + 1)
        wid.append(ws if not wid else ws[1:])
    return np.concatenate(pts), np.concatenate(wid)


@dataclass(frozen=True)
class _Curves:
    """A BasisCurves prim read once: points [P, 3], curveVertexCounts [C], type, basis, wrap."""

    points: np.ndarray
    counts: np.ndarray
    cubic: bool
    basis: str
    wrap: str

    def varying_counts(self) -> list[int]:
        """Varying values per curve (a linear curve's vertices; a cubic curve's segment ends)."""
        if not self.cubic:
            return [int(c) for c in self.counts]
        return list(_varying_per_curve(self.counts, self.basis, self.wrap))

    def expected(self) -> dict[str, int]:
        """How many values a primvar of each interpolation holds (UsdGeomBasisCurves)."""
        return {"constant": 1, "uniform": len(self.counts), "vertex": int(self.counts.sum()),
                "varying": sum(self.varying_counts())}


def _read_curves(prim: Usd.Prim, time: Usd.TimeCode, where: str) -> _Curves:
    curves = UsdGeom.BasisCurves(prim)
    p = _points(prim, time, where)
    counts = np.asarray(curves.GetCurveVertexCountsAttr().Get(time) or [], np.int64)
    if counts.size and (counts.min() < 0 or counts.sum() > len(p)):
        raise StageError(f"{where}: curveVertexCounts sum to {int(counts.sum())} but there are {len(p)} points")
    ctype = str(curves.GetTypeAttr().Get(time) or "cubic")
    basis = str(curves.GetBasisAttr().Get(time) or "bezier")
    wrap = str(curves.GetWrapAttr().Get(time) or "nonperiodic")
    return _Curves(p, counts, ctype == "cubic" and basis in _BASES, basis, wrap)


def _curve_widths(prim: Usd.Prim, time: Usd.TimeCode, crv: _Curves, where: str, warn) -> tuple[np.ndarray, str]:
    """(widths [k], interpolation) as authored (constant, uniform, vertex or varying); unauthored: the
    fallback width, constant.  A count that fits no interpolation: its first value, constant (warned)."""
    w = _authored_widths(prim, time, where)
    if w.size == 0:
        return np.array([FALLBACK_WIDTH]), "constant"
    interp = str(UsdGeom.BasisCurves(prim).GetWidthsInterpolation())
    expected = crv.expected()
    if expected.get(interp) == w.size:
        return w, interp
    fits = [name for name in ("constant", "vertex", "varying", "uniform") if expected[name] == w.size]
    if fits:  # interpolation metadata missing or wrong, the count says which one (as Storm reads it)
        return w, fits[0]
    warn(f"BasisCurves widths ({interp}, {w.size} values) do not fit the curves: first width used")
    return w[:1], "constant"


def _per_sample(values: np.ndarray, interp: str, crv: _Curves, ci: int, start: int, vstart: int,
                samples: int) -> np.ndarray:
    """[samples, c] values of a curve primvar at the polyline samples of curve ``ci``.

    constant / uniform: one value; vertex: through the curve's basis like the points (a linear curve:
    as authored); varying: linearly between the segment ends.
    """
    if interp == "constant":
        return np.repeat(values[:1], samples, axis=0)
    if interp == "uniform":
        return np.repeat(values[ci:ci + 1], samples, axis=0)
    n = int(crv.counts[ci])
    if interp == "vertex":
        cv = values[start:start + n]
        if crv.cubic:
            out, _ = _cubic_polyline(cv, np.zeros(len(cv)), crv.basis, crv.wrap)
        else:
            out = np.concatenate([cv, cv[:1]]) if crv.wrap == "periodic" else cv
        return out
    knots = values[vstart:vstart + crv.varying_counts()[ci]]
    if crv.wrap == "periodic":
        knots = np.concatenate([knots, knots[:1]])
    if len(knots) == 1:
        return np.repeat(knots, samples, axis=0)
    x = np.linspace(0.0, 1.0, len(knots))
    t = np.linspace(0.0, 1.0, samples)
    return np.stack([np.interp(t, x, knots[:, k]) for k in range(knots.shape[1])], axis=1)


def _polylines(crv: _Curves, widths: np.ndarray, width_interp: str):
    """Per drawn curve: (curve index, first vertex, start, varying start, points [N, 3], widths [N])."""
    start = vstart = 0
    varying = crv.varying_counts()
    for ci, n in enumerate(crv.counts):
        n = int(n)
        cv = crv.points[start:start + n]
        first, vs = start, vstart
        start += n
        vstart += varying[ci]
        if n == 0:
            continue
        if crv.cubic:
            pts, _ = _cubic_polyline(cv, np.zeros(n), crv.basis, crv.wrap)
        else:
            pts = np.concatenate([cv, cv[:1]]) if crv.wrap == "periodic" and n > 1 else cv
        wid = _per_sample(widths[:, None], width_interp, crv, ci, first, vs, len(pts))[:, 0]
        if len(wid) != len(pts):  # a curve too short for its basis is drawn through its control points
            wid = np.resize(wid, len(pts))
        yield ci, first, first, vs, pts, np.maximum(wid, 0.0)


def curves_shapes(prim: Usd.Prim, time: Usd.TimeCode, where: str, warn=None) -> tuple[ShapeRows, bool]:
    """A UsdGeom.BasisCurves as tubes (cylinders + joint spheres); second value: normals were authored.

    ``warn(reason)`` receives what is approximated (widths that fit no interpolation).
    """
    warn = warn or (lambda reason: None)
    curves = UsdGeom.BasisCurves(prim)
    crv = _read_curves(prim, time, where)
    widths, width_interp = _curve_widths(prim, time, crv, where, warn)
    kinds, frames, params, elements = [], [], [], []
    for _, first, _, _, cv, cw in _polylines(crv, widths, width_interp):
        r = 0.5 * cw
        for i in range(len(cv)):  # joints and ends
            if r[i] > 0:
                kinds.append(int(ShapeKind.SPHERE))
                frames.append(_translate(cv[i:i + 1])[0])
                params.append((r[i], 0.0, 0.0, 0.0))
                elements.append(first)
        a, b = cv[:-1], cv[1:]
        length = np.linalg.norm(b - a, axis=1)
        radius = 0.25 * (cw[:-1] + cw[1:])
        ok = (length > 0) & (radius > 0)
        if ok.any():
            fr = _segment_frames(a[ok], b[ok])
            for f, rr, ll in zip(fr, radius[ok], length[ok]):
                kinds.append(int(ShapeKind.CYLINDER))
                frames.append(f)
                params.append((rr, ll, 0.0, 0.0))
                elements.append(first)
    normals = curves.GetNormalsAttr().HasAuthoredValue() or bool(UsdGeom.PrimvarsAPI(prim).GetPrimvar("normals"))
    params64 = np.asarray(params, np.float64).reshape(-1, 4)
    fits = np.all(np.abs(params64) <= FLOAT32_MAX, axis=1)  # a segment longer than float32 holds cannot be drawn
    if not np.all(fits):
        warn("BasisCurves segments or widths beyond float32 range skipped")
    keep = np.nonzero(fits)[0]
    rows = ShapeRows(np.asarray(kinds, np.int32)[keep], np.asarray(frames, np.float64).reshape(-1, 4, 4)[keep],
                     params64[keep].astype(np.float32), np.asarray(elements, np.int64)[keep])
    return rows, normals


# ---------------------------------------------------------------------------
# Oriented ribbons: BasisCurves with authored normals
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class RibbonMesh:
    """Oriented ribbons of a BasisCurves as triangles in the prim's local frame.

    Attributes:
        points: [V, 3] ribbon edge points (two per polyline vertex: centre -/+ half width along n x t).
        triangles: [T, 3] vertex indices, counter-clockwise seen from the side the normals point to.
        corner_normals: [T, 3, 3] the interpolated authored normal (made orthogonal to the tangent) at each corner.
        element: [T] first curve vertex of each triangle's curve (per-curve primvars, as the tubes).
    """

    points: np.ndarray
    triangles: np.ndarray
    corner_normals: np.ndarray
    element: np.ndarray


def _curve_normals(prim: Usd.Prim, time: Usd.TimeCode) -> tuple[np.ndarray, str] | None:
    """(normals [n, 3], interpolation) from ``primvars:normals`` (preferred) or ``normals``; None if unauthored."""
    curves = UsdGeom.BasisCurves(prim)
    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("normals")
    if pv and pv.HasAuthoredValue():
        raw, interp = pv.ComputeFlattened(time), str(pv.GetInterpolation())
    elif curves.GetNormalsAttr().HasAuthoredValue():
        raw, interp = curves.GetNormalsAttr().Get(time), str(curves.GetNormalsInterpolation())
    else:
        return None
    return np.asarray(raw if raw is not None else [], np.float64).reshape(-1, 3), interp


#: A ribbon normal shorter than this fraction of its authored length after removing its tangent part is
#: degenerate (zero, or along the curve): it cannot orient the ribbon.
_MIN_NORMAL = 1e-6


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def _ribbon_strip(pts: np.ndarray, wid: np.ndarray, nrm: np.ndarray, base: int):
    """One polyline's strip: (vertices [2N, 3], triangles [2(N-1), 3], corner normals [2(N-1), 3, 3])."""
    tangent = np.gradient(pts, axis=0) if len(pts) > 2 else np.repeat((pts[1] - pts[0])[None], len(pts), axis=0)
    tangent = _unit(tangent)
    n = nrm - np.einsum("ij,ij->i", nrm, tangent)[:, None] * tangent  # the normal, orthogonal to the tangent
    length = np.linalg.norm(n, axis=1)
    bad = ~(length > _MIN_NORMAL * np.maximum(np.linalg.norm(nrm, axis=1), 1e-300))
    if bad.any():  # zero normal, or along the tangent: any direction across the curve (still a flat ribbon)
        helper = np.where(np.abs(tangent[bad, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
        fallback = np.cross(np.cross(tangent[bad], helper), tangent[bad])
        fallback[~(np.linalg.norm(fallback, axis=1) > 0)] = (0.0, 0.0, 1.0)  # no tangent either
        n[bad] = fallback
    n = _unit(n)
    side = _unit(np.cross(n, tangent)) * (0.5 * wid)[:, None]
    left, right = pts - side, pts + side
    verts = np.stack([left, right], axis=1).reshape(-1, 3)  # vertex 2i: left of sample i, 2i + 1: right
    i = np.arange(len(pts) - 1)
    a, b, c, d = 2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3  # (left_i, right_i, left_i+1, right_i+1)
    tris = np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)])  # (l_i, l_i+1, r_i): +n facing
    normals_v = np.repeat(n, 2, axis=0)
    return verts, tris + base, normals_v[tris]


def ribbon_mesh(prim: Usd.Prim, time: Usd.TimeCode, where: str, warn=None) -> tuple[RibbonMesh | None, str]:
    """A BasisCurves with authored normals as oriented ribbons (UsdGeomBasisCurves: "curves with both widths
    and normals are imaged as ribbons oriented in the direction of the interpolated normal vectors").

    Each curve is evaluated to the same polyline as the tubes (:func:`curves_shapes`); the ribbon spans
    the polyline with its width across ``normal x tangent``; normals and widths are interpolated like
    any curve primvar (vertex: through the basis; varying: linearly between segment ends; uniform: one
    per curve; constant: one).

    Returns:
        (ribbon, "") or (None, reason) when the normals cannot be used (the caller draws tubes and warns).
    """
    warn = warn or (lambda reason: None)
    authored = _curve_normals(prim, time)
    if authored is None:
        return None, "no normals"
    normals, interp = authored
    crv = _read_curves(prim, time, where)
    if not np.all(np.isfinite(normals)):
        raise StageError(f"{where}: normals contain NaN or Inf")
    expected = crv.expected()
    if interp not in expected or len(normals) != expected[interp]:
        return None, f"normals ({interp}, {len(normals)} values) do not fit the curves"
    widths, width_interp = _curve_widths(prim, time, crv, where, warn)
    verts, tris, cn, elem = [], [], [], []
    base = 0
    for ci, first, start, vstart, pts, wid in _polylines(crv, widths, width_interp):
        if len(pts) < 2 or not np.any(wid > 0):  # a zero-width ribbon has no surface (as a zero-width tube)
            continue
        nrm = _per_sample(normals, interp, crv, ci, start, vstart, len(pts))
        if len(nrm) != len(pts):  # a curve too short for its basis is drawn through its control points
            nrm = np.resize(nrm, (len(pts), 3))
        v, t, c = _ribbon_strip(pts, wid, nrm, base)
        base += len(v)
        verts.append(v)
        tris.append(t)
        cn.append(c)
        elem.append(np.full(len(t), first, np.int64))
    if not tris:
        return RibbonMesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros((0, 3, 3)), np.zeros(0, np.int64)), ""
    points, tris, cn, elem = np.concatenate(verts), np.concatenate(tris), np.concatenate(cn), np.concatenate(elem)
    fits = np.all(np.abs(points[tris]) <= FLOAT32_MAX, axis=(1, 2))  # an edge pushed past float32 by its width
    if not np.all(fits):
        warn("BasisCurves segments or widths beyond float32 range skipped")
        tris, cn, elem = tris[fits], cn[fits], elem[fits]
        used, tris = np.unique(tris, return_inverse=True)  # keep only the points of the kept triangles
        points, tris = points[used], tris.reshape(-1, 3)
    return RibbonMesh(points, tris, cn, elem), ""


def _varying_per_curve(counts: np.ndarray, basis: str, wrap: str):
    """Varying values per cubic curve (UsdGeomBasisCurves segment counts): segments + 1, or segments when
    periodic; segments are n // vstep (periodic), n - 1 (pinned bspline / catmullRom), else (n - 4) // vstep + 1."""
    _, vstep = _BASES[basis]
    for n in counts:
        n = int(n)
        if wrap == "periodic":
            yield max(n // vstep, 1)
        elif wrap == "pinned" and basis in ("bspline", "catmullRom"):
            yield max(n - 1, 1) + 1
        else:
            yield max((n - 4) // vstep + 1, 1) + 1
