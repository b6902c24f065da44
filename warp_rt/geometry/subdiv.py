"""Subdivision surfaces: uniform Catmull-Clark, Loop and bilinear refinement with limit positions and normals.

No pxr here: numpy in, numpy out (the USD reading is in :func:`refine_usd_mesh`'s caller
arguments, see ``geometry.build_mesh``).

Why hand-written: no OpenSubdiv binding for Python is installed or on PyPI for these
machines (checked: none), and usd-core does not expose OpenSubdiv's Far API.  The rules
follow OpenSubdiv / DeRose et al. 1998 ("Subdivision surfaces in character animation"):

* **Catmull-Clark** (any polygons; after one level all quads), **Loop** (triangles; other
  faces are triangulated first, with a warning), **bilinear** (face centroids, edge
  midpoints, vertices kept).
* **Creases and corners**: edge sharpness ``s`` (``creaseSharpnesses``; >= 10 is infinite,
  OpenSubdiv's ``SHARPNESS_INFINITE``) and vertex sharpness (``cornerSharpnesses``).
  An edge point is ``lerp(smooth, midpoint, clamp(s, 0, 1))``.  A vertex uses the smooth
  rule with at most one sharp edge (a dart), the crease rule (3/4, 1/8, 1/8) with two, and
  the corner rule (stays) with three or more or a sharp vertex.  Sharpness decays by one per
  level (OpenSubdiv's uniform crease method); where the rule of the parent and of the child
  differ the two masks are blended by the average sharpness of the features that go smooth
  (OpenSubdiv's ``ComputeFractionalWeightAtVertex``).
* **Boundaries** (``interpolateBoundary``): boundary and non-manifold edges are infinitely
  sharp; ``edgeAndCorner`` also makes boundary vertices of a single face infinitely sharp
  corners; ``none`` refines as ``edgeOnly`` and drops every face touching a boundary vertex
  (OpenSubdiv tags them as holes).  Non-manifold vertices are corners.
* **Holes** (``holeIndices``): refined with the rest (they shape their neighbours) and
  dropped from the output, with all their children.
* **Face-varying data** (``faceVaryingLinearInterpolation``): each face-varying primvar gets
  its own channel topology: face-vertices on one point with equal values are one channel
  vertex, so UV seams are channel boundaries (edge-only rules there).  ``all`` is bilinear;
  ``boundaries`` makes every channel boundary vertex a corner (linear boundaries);
  ``cornersOnly`` sharpens channel vertices of a single face; ``cornersPlus1`` also
  sharpens junctions (points carrying three or more channel values); ``cornersPlus2`` is
  applied as ``cornersPlus1`` (OpenSubdiv's extra concave-corner rule is not done: warned);
  ``none`` adds no corners.  Channel values are refined, not pushed to the limit.
* **Limit surface** at the final level: positions by the limit masks (Catmull-Clark
  interior vertex of valence n: ``(n^2 v + 4 sum e_i + sum d_i) / (n (n + 5))``; Loop:
  ``chi = 1 / (3 / (8 beta) + n)``; creases ``(a + 4 v + b) / 6``; corners stay), normals as
  the cross product of the limit tangents (Halstead et al. 1993 eigenvector masks) at smooth
  vertices, and, at crease/corner/boundary vertices, the area-weighted normal of the limit
  mesh over each sector between sharp edges (one normal per side of a crease).
  ``vertex`` primvars follow the points (limit included), ``varying`` ones are refined
  linearly, ``uniform`` ones are copied to the child faces.

Everything is vectorised: each level is a list of stencil entries (row, column, weight)
over the parent's vertices (and, for Catmull-Clark, its face points), applied with
``np.bincount``; a face of k vertices costs O(k), so large n-gons are cheap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: Sharpness at or above this is infinite (OpenSubdiv's Sdc::Crease::SHARPNESS_INFINITE).
SHARPNESS_INFINITE = 10.0

SCHEMES = ("catmullClark", "loop", "bilinear")
BOUNDARY_MODES = ("none", "edgeOnly", "edgeAndCorner")
FVAR_MODES = ("none", "cornersOnly", "cornersPlus1", "cornersPlus2", "boundaries", "all")

#: Default level rule (``--subdiv-level`` unset): the smallest level >= 1 whose refined face
#: count reaches ``DEFAULT_TARGET_FACES``, at most ``DEFAULT_MAX_LEVEL``, lowered while the
#: refined mesh would exceed ``DEFAULT_MAX_FACES`` (never below 1).  Refined faces at level L:
#: Catmull-Clark and bilinear ``sum(faceVertexCounts) * 4^(L-1)`` quads, Loop ``T * 4^L``
#: triangles (T = triangles of the cage).
DEFAULT_TARGET_FACES = 16_000
DEFAULT_MAX_LEVEL = 4
DEFAULT_MAX_FACES = 2_000_000

_SMOOTH, _CREASE, _CORNER = 0, 1, 2


def default_level(level0_faces: int, scheme: str) -> int:
    """Subdivision level used when none is asked for (see ``DEFAULT_TARGET_FACES``).

    Args:
        level0_faces: Catmull-Clark/bilinear: ``sum(faceVertexCounts)`` (the quads of level 1);
            Loop: the cage's triangle count (the triangles of level 0).
    """
    base = max(int(level0_faces), 1)
    refined = (lambda lv: base * 4 ** (lv - 1)) if scheme != "loop" else (lambda lv: base * 4 ** lv)
    level = 1
    while level < DEFAULT_MAX_LEVEL and refined(level) < DEFAULT_TARGET_FACES:
        level += 1
    while level > 1 and refined(level) > DEFAULT_MAX_FACES:
        level -= 1
    return level


# ---------------------------------------------------------------------------
# Topology of one level
# ---------------------------------------------------------------------------


@dataclass
class _Topo:
    """Polygon topology of one level of one channel, with derived adjacency.

    counts [F], indices [N] (vertex of each face-vertex), num_vertices V; derived:
    face [N] (face of each face-vertex), nxt/prv [N] (next/previous face-vertex in its
    face), edges [E, 2] (lo < hi), fv_edge [N] (edge from face-vertex i to nxt[i]),
    edge_faces [E], vertex_edges [V], vertex_faces [V].
    """

    counts: np.ndarray
    indices: np.ndarray
    num_vertices: int
    face: np.ndarray = field(init=False)
    nxt: np.ndarray = field(init=False)
    prv: np.ndarray = field(init=False)
    edges: np.ndarray = field(init=False)
    fv_edge: np.ndarray = field(init=False)
    edge_faces: np.ndarray = field(init=False)
    vertex_edges: np.ndarray = field(init=False)
    vertex_faces: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        counts, idx, nv = self.counts, self.indices, self.num_vertices
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64) if len(counts) else counts
        self.face = np.repeat(np.arange(len(counts), dtype=np.int64), counts)
        local = np.arange(len(idx), dtype=np.int64) - starts[self.face]
        k = counts[self.face]
        self.nxt = starts[self.face] + (local + 1) % k
        self.prv = starts[self.face] + (local - 1) % k
        a, b = idx, idx[self.nxt]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        keys, self.fv_edge = np.unique(lo * nv + hi, return_inverse=True)
        self.fv_edge = self.fv_edge.reshape(-1)
        self.edges = np.stack([keys // nv, keys % nv], axis=1) if nv else np.zeros((0, 2), np.int64)
        self.edge_faces = np.bincount(self.fv_edge, minlength=len(keys))
        self.vertex_edges = np.bincount(self.edges.ravel(), minlength=nv)
        self.vertex_faces = np.bincount(idx, minlength=nv)

    @property
    def num_edges(self) -> int:
        return len(self.edges)

    def edge_index(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Edge id of each vertex pair (a, b), -1 where it is not an edge."""
        nv = self.num_vertices
        keys = self.edges[:, 0] * nv + self.edges[:, 1]
        q = np.minimum(a, b) * nv + np.maximum(a, b)
        pos = np.clip(np.searchsorted(keys, q), 0, max(len(keys) - 1, 0))
        found = (len(keys) > 0) & (keys[pos] == q) if len(keys) else np.zeros(len(q), bool)
        return np.where(found, pos, -1)


def _decay(s: np.ndarray) -> np.ndarray:
    """Sharpness one level down: s - 1, clamped at 0; infinite stays infinite."""
    return np.where(np.isinf(s), s, np.maximum(s - 1.0, 0.0))


def _effective(topo: _Topo, edge_sharp: np.ndarray) -> np.ndarray:
    """Edge sharpness with boundary and non-manifold edges (not exactly 2 faces) infinite."""
    return np.where(topo.edge_faces != 2, np.inf, edge_sharp)


def _rules(topo: _Topo, edge_sharp_eff: np.ndarray, vertex_sharp: np.ndarray) -> np.ndarray:
    """[V] vertex rule (_SMOOTH, _CREASE, _CORNER) from effective edge and vertex sharpness."""
    nv = topo.num_vertices
    sharp = edge_sharp_eff > 0.0
    n_sharp = np.bincount(topo.edges[sharp].ravel(), minlength=nv)
    ne, nf = topo.vertex_edges, topo.vertex_faces
    manifold = ((ne == nf) | (ne == nf + 1)) & (ne >= 2)
    corner = (vertex_sharp > 0.0) | (n_sharp >= 3) | ~manifold
    rule = np.full(nv, _SMOOTH, np.int64)
    rule[n_sharp == 2] = _CREASE
    rule[corner] = _CORNER
    return rule


@dataclass
class _Stencil:
    """Sparse map from parent values [V, C] to child values [rows, C]: out[r] += w * x[c].

    With ``pre``, the columns index the parent values followed by ``pre``'s rows (Catmull-Clark
    face points), so a face of k vertices costs k entries, not k^2.
    """

    rows: list = field(default_factory=list)
    cols: list = field(default_factory=list)
    weights: list = field(default_factory=list)
    num_rows: int = 0
    pre: "_Stencil | None" = None

    def add(self, rows, cols, weights) -> None:
        rows, cols = np.asarray(rows, np.int64).ravel(), np.asarray(cols, np.int64).ravel()
        weights = np.broadcast_to(np.asarray(weights, np.float64), rows.shape).ravel()
        keep = weights != 0.0
        self.rows.append(rows[keep])
        self.cols.append(cols[keep])
        self.weights.append(weights[keep])

    def freeze(self) -> "_Stencil":
        cat = (lambda parts, dt: np.concatenate(parts).astype(dt) if parts else np.zeros(0, dt))
        return _Stencil(cat(self.rows, np.int64), cat(self.cols, np.int64), cat(self.weights, np.float64),
                        self.num_rows, self.pre)

    def apply(self, x: np.ndarray) -> np.ndarray:
        """[V, C] (or [V]) parent values -> [num_rows, C] child values."""
        x = np.asarray(x, np.float64)
        flat = x.reshape(len(x), -1)
        if self.pre is not None:
            flat = np.concatenate([flat, self.pre.apply(flat)], axis=0)
        out = np.empty((self.num_rows, flat.shape[1]), np.float64)
        for c in range(flat.shape[1]):
            out[:, c] = np.bincount(self.rows, weights=self.weights * flat[self.cols, c], minlength=self.num_rows)
        return out.reshape((self.num_rows,) + x.shape[1:])


def _vertex_masks(st: _Stencil, topo: _Topo, row0: int, edge_sharp: np.ndarray, vertex_sharp: np.ndarray,
                  loop: bool) -> None:
    """Vertex-point entries (rows row0 + v) for Catmull-Clark or Loop, creases and blends included."""
    nv = topo.num_vertices
    v = np.arange(nv)
    eff_p = _effective(topo, edge_sharp)
    eff_c = _effective(topo, _decay(edge_sharp))
    vs_c = _decay(vertex_sharp)
    rule_p = _rules(topo, eff_p, vertex_sharp)
    rule_c = _rules(topo, eff_c, vs_c)
    # fractional weight of the parent rule where the rules differ (OpenSubdiv)
    t_edge = (eff_p > 0) & (eff_c <= 0)
    e = topo.edges
    # float64 also without edges (np.bincount of an empty array returns int64 whatever the weights)
    t_sum = np.bincount(e.ravel(), weights=np.repeat(np.where(t_edge, eff_p, 0.0), 2), minlength=nv).astype(np.float64)
    t_cnt = np.bincount(e.ravel(), weights=np.repeat(t_edge.astype(np.float64), 2), minlength=nv).astype(np.float64)
    t_vert = (vertex_sharp > 0) & (vs_c <= 0)
    t_sum += np.where(t_vert, vertex_sharp, 0.0)
    t_cnt += t_vert
    frac = np.clip(np.where(t_cnt > 0, t_sum / np.maximum(t_cnt, 1.0), 0.0), 0.0, 1.0)
    c_p = np.where(rule_p == rule_c, 1.0, frac)
    c_c = 1.0 - c_p
    n = np.maximum(topo.vertex_edges, 1).astype(np.float64)
    if loop:
        beta = (5.0 / 8.0 - (3.0 / 8.0 + 0.25 * np.cos(2.0 * np.pi / n)) ** 2) / n
        smooth_self, smooth_nbr = 1.0 - n * beta, beta
    else:
        smooth_self, smooth_nbr = (n - 2.0) / n, 1.0 / (n * n)
    self_w = np.zeros(nv)
    nbr_w = {}  # per endpoint side
    for c, rule, eff in ((c_p, rule_p, eff_p), (c_c, rule_c, eff_c)):
        self_w += c * np.select([rule == _SMOOTH, rule == _CREASE], [smooth_self, 0.75], 1.0)
        sharp = eff > 0
        for side in (0, 1):
            a = e[:, side]
            w = c[a] * (np.where(rule[a] == _SMOOTH, smooth_nbr[a], 0.0)
                        + np.where((rule[a] == _CREASE) & sharp, 0.125, 0.0))
            nbr_w[side] = nbr_w.get(side, 0.0) + w
    st.add(row0 + v, v, self_w)
    st.add(row0 + e[:, 0], e[:, 1], nbr_w[0])
    st.add(row0 + e[:, 1], e[:, 0], nbr_w[1])
    if not loop:  # Catmull-Clark: face points (columns nv + f) of the incident faces, 1/n^2 each
        face_w = (c_p * (rule_p == _SMOOTH) + c_c * (rule_c == _SMOOTH)) / (n * n)
        st.add(row0 + topo.indices, nv + topo.face, face_w[topo.indices])


def _refine_cc(topo: _Topo, edge_sharp, vertex_sharp, linear: bool):
    """One Catmull-Clark (or bilinear, ``linear``) level: (stencil, child topology, child sharpness,
    child vertex sharpness, parent face of each child face).  Child vertices: faces, edges, vertices."""
    nf, ne, nv = len(topo.counts), topo.num_edges, topo.num_vertices
    pre = _Stencil(num_rows=nf)
    pre.add(topo.face, topo.indices, 1.0 / topo.counts[topo.face])  # face points: the centroids
    st = _Stencil(num_rows=nf + ne + nv, pre=pre.freeze())
    st.add(np.arange(nf), nv + np.arange(nf), 1.0)  # columns nv + f are the face points
    smooth_ok = (topo.edge_faces == 2) & (not linear)
    w = np.where(smooth_ok, np.clip(edge_sharp, 0.0, 1.0), 1.0)
    st.add(nf + np.arange(ne), topo.edges[:, 0], 0.25 + 0.25 * w)
    st.add(nf + np.arange(ne), topo.edges[:, 1], 0.25 + 0.25 * w)
    fe = topo.fv_edge
    st.add(nf + fe, nv + topo.face, np.where(smooth_ok[fe], 0.25 * (1.0 - w[fe]), 0.0))
    if linear:
        st.add(nf + ne + np.arange(nv), np.arange(nv), 1.0)
    else:
        _vertex_masks(st, topo, nf + ne, edge_sharp, vertex_sharp, loop=False)
    quads = np.stack([nf + ne + topo.indices, nf + topo.fv_edge, topo.face, nf + topo.fv_edge[topo.prv]], axis=1)
    child = _Topo(np.full(len(topo.indices), 4, np.int64), quads.ravel(), nf + ne + nv)
    lo, hi = child.edges[:, 0], child.edges[:, 1]
    inherit = (lo >= nf) & (lo < nf + ne) & (hi >= nf + ne)
    child_sharp = np.where(inherit, _decay(edge_sharp)[np.clip(lo - nf, 0, max(ne - 1, 0))], 0.0)
    child_vsharp = np.concatenate([np.zeros(nf + ne), _decay(vertex_sharp)])
    return st.freeze(), child, child_sharp, child_vsharp, topo.face.copy()


def _refine_loop(topo: _Topo, edge_sharp, vertex_sharp, linear: bool):
    """One Loop level (triangles only; ``linear``: midpoints).  Child vertices: vertices, edges."""
    nf, ne, nv = len(topo.counts), topo.num_edges, topo.num_vertices
    st = _Stencil(num_rows=nv + ne)
    smooth_ok = (topo.edge_faces == 2) & (not linear)
    w = np.where(smooth_ok, np.clip(edge_sharp, 0.0, 1.0), 1.0)
    coef = 0.5 * w + 0.375 * (1.0 - w)
    st.add(nv + np.arange(ne), topo.edges[:, 0], coef)
    st.add(nv + np.arange(ne), topo.edges[:, 1], coef)
    fe = topo.fv_edge
    st.add(nv + fe, topo.indices[topo.prv], np.where(smooth_ok[fe], 0.125 * (1.0 - w[fe]), 0.0))
    if linear:
        st.add(np.arange(nv), np.arange(nv), 1.0)
    else:
        _vertex_masks(st, topo, 0, edge_sharp, vertex_sharp, loop=True)
    t = topo.indices.reshape(-1, 3)
    ed = nv + topo.fv_edge.reshape(-1, 3)  # edges (a,b), (b,c), (c,a)
    tris = np.stack([
        np.stack([t[:, 0], ed[:, 0], ed[:, 2]], 1), np.stack([ed[:, 0], t[:, 1], ed[:, 1]], 1),
        np.stack([ed[:, 2], ed[:, 1], t[:, 2]], 1), np.stack([ed[:, 0], ed[:, 1], ed[:, 2]], 1),
    ], axis=1)  # [F, 4, 3]
    child = _Topo(np.full(4 * nf, 3, np.int64), tris.ravel(), nv + ne)
    lo, hi = child.edges[:, 0], child.edges[:, 1]
    inherit = (lo < nv) & (hi >= nv)
    child_sharp = np.where(inherit, _decay(edge_sharp)[np.clip(hi - nv, 0, max(ne - 1, 0))], 0.0)
    child_vsharp = np.concatenate([_decay(vertex_sharp), np.zeros(ne)])
    return st.freeze(), child, child_sharp, child_vsharp, np.repeat(np.arange(nf), 4)


# ---------------------------------------------------------------------------
# Limit surface
# ---------------------------------------------------------------------------


def _limit_stencil(topo: _Topo, edge_sharp, vertex_sharp, loop: bool) -> _Stencil:
    """Limit positions of the final level's vertices (quads for Catmull-Clark, triangles for Loop)."""
    nv = topo.num_vertices
    v = np.arange(nv)
    eff = _effective(topo, edge_sharp)
    rule = _rules(topo, eff, vertex_sharp)
    n = np.maximum(topo.vertex_edges, 1).astype(np.float64)
    st = _Stencil(num_rows=nv)
    if loop:
        beta = (5.0 / 8.0 - (3.0 / 8.0 + 0.25 * np.cos(2.0 * np.pi / n)) ** 2) / n
        chi = 1.0 / (3.0 / (8.0 * beta) + n)
        smooth_self, smooth_nbr = 1.0 - n * chi, chi
    else:
        smooth_self, smooth_nbr = n / (n + 5.0), 4.0 / (n * (n + 5.0))
    st.add(v, v, np.select([rule == _SMOOTH, rule == _CREASE], [smooth_self, 4.0 / 6.0], 1.0))
    sharp = eff > 0
    e = topo.edges
    for side in (0, 1):
        a, b = e[:, side], e[:, 1 - side]
        w = np.where(rule[a] == _SMOOTH, smooth_nbr[a], 0.0) + np.where((rule[a] == _CREASE) & sharp, 1.0 / 6.0, 0.0)
        st.add(a, b, w)
    if not loop:  # diagonal vertex of each incident quad
        vert = topo.indices
        diag = topo.indices[topo.nxt[topo.nxt]]
        st.add(vert, diag, np.where(rule[vert] == _SMOOTH, 1.0 / (n[vert] * (n[vert] + 5.0)), 0.0))
    return st.freeze()


def _pointer_steps(n: int) -> int:
    return max(1, int(math.ceil(math.log2(max(n, 1) + 1))) + 1)


def _successors(topo: _Topo) -> np.ndarray:
    """[N] successor of each face-vertex around its vertex, -1 where there is none.

    The successor of face-vertex c (at vertex v, in face f) is the face-vertex at v in the
    face across the edge (prev(c), c); boundary and non-manifold edges, neighbours of the
    opposite orientation and successors claimed twice have none.
    """
    idx, nfv = topo.indices, len(topo.indices)
    # the other face-vertex on each face-vertex's edge (edges of exactly two face-vertices)
    order = np.argsort(topo.fv_edge, kind="stable")
    other = np.full(nfv, -1, np.int64)
    pair = np.nonzero(topo.edge_faces == 2)[0]
    first = np.concatenate([[0], np.cumsum(topo.edge_faces)[:-1]])[pair]
    a, b = order[first], order[first + 1]
    other[a], other[b] = b, a
    across = other[topo.prv]  # face-vertex of the neighbour face on edge (prev(c), c)
    # consistently oriented neighbours run that edge the other way: from c's vertex
    succ = np.where((across >= 0) & (idx[np.maximum(across, 0)] == idx), across, -1)
    claims = np.bincount(succ[succ >= 0], minlength=nfv)
    succ[(succ >= 0) & (claims[np.maximum(succ, 0)] > 1)] = -1
    return succ


def _rings(succ: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rank the chains and cycles of a successor array [N] (-1: none) by pointer jumping.

    Returns (head [N], rank [N], size [N], cyclic [N]): the first element of each element's
    chain (a cycle starts at its smallest element), its position in it, the chain's length,
    and whether it closes on itself.  ``steps`` doublings must cover the longest chain.
    """
    nfv = len(succ)
    sentinel = nfv
    s = np.append(np.where(succ >= 0, succ, sentinel), sentinel)
    for _ in range(steps):
        s = s[s]
    cyclic = s[:nfv] != sentinel
    pred = np.full(nfv, -1, np.int64)
    pred[succ[succ >= 0]] = np.nonzero(succ >= 0)[0]
    # cut every cycle in front of its smallest element
    self_ = np.arange(nfv)
    m = self_.copy()
    s = np.where(cyclic, succ, self_)
    for _ in range(steps):
        m = np.minimum(m, m[s])
        s = s[s]
    pred[cyclic & (m == self_)] = -1
    p = np.where(pred >= 0, pred, self_)
    rank = (pred >= 0).astype(np.int64)
    for _ in range(steps):
        rank = rank + rank[p]
        p = p[p]
    size = np.bincount(p, minlength=nfv)[p]
    return p, rank, size, cyclic


def _normalise(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    length = np.linalg.norm(n, axis=-1)
    ok = length > 1e-30
    return n / np.where(ok, length, 1.0)[..., None], ok


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of [N, 3] arrays (np.cross is several times slower on long arrays)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


#: Rings up to this size use a lookup table of cosines (size^2 entries); larger ones compute them.
_TRIG_TABLE_MAX = 512


def _ring_trig(size: np.ndarray, rank: np.ndarray):
    """cos, sin of 2 pi rank / size and of 2 pi (rank + 1) / size, per face-vertex [N] each."""
    m = int(size.max()) if len(size) else 0
    if m > _TRIG_TABLE_MAX:
        n = np.maximum(size, 1).astype(np.float64)
        t, t1 = 2 * np.pi * rank / n, 2 * np.pi * (rank + 1) / n
        return np.cos(t), np.sin(t), np.cos(t1), np.sin(t1)
    s_, r_ = np.meshgrid(np.arange(m + 1), np.arange(m + 2), indexing="ij")
    angle = (2 * np.pi * r_ / np.maximum(s_, 1)).ravel()
    cos_table, sin_table = np.cos(angle), np.sin(angle)
    code = size * (m + 2) + rank
    return cos_table[code], sin_table[code], cos_table[code + 1], sin_table[code + 1]


def _limit_normals(topo: _Topo, edge_sharp, vertex_sharp, control: np.ndarray, limit: np.ndarray,
                   loop: bool) -> np.ndarray:
    """[N, 3] unit normal at each face-vertex of the final level (see the module docstring)."""
    idx, nv = topo.indices, topo.num_vertices
    eff = _effective(topo, edge_sharp)
    rule = _rules(topo, eff, vertex_sharp)
    # geometric corner normals of the limit mesh (area weighted)
    nxt_v, prv_v = idx[topo.nxt], idx[topo.prv]
    pv = np.take(limit, idx, axis=0)
    corner = _cross(np.take(limit, nxt_v, axis=0) - pv, np.take(limit, prv_v, axis=0) - pv)
    geo_v = np.stack([np.bincount(idx, weights=corner[:, c], minlength=nv) for c in range(3)], 1)
    # sectors: rings cut at sharp edges of non-smooth vertices
    sharp_cut = eff > 0
    succ = _successors(topo)
    steps = _pointer_steps(int(topo.vertex_faces.max()) if len(idx) else 1)
    _, rank, size, cyclic = _rings(succ, steps)
    # smooth vertices: limit tangents of the closed ring (cosines looked up per (ring size, rank))
    cos_t, sin_t, cos_t1, sin_t1 = _ring_trig(size, rank)
    e_pts = np.take(control, nxt_v, axis=0)
    if loop:
        wu, wv = cos_t[:, None] * e_pts, sin_t[:, None] * e_pts
    else:
        nn = np.arange(int(size.max()) + 1 if len(size) else 1, dtype=np.float64)
        nn[0] = 1.0
        a_table = 1.0 + np.cos(2 * np.pi / nn) + np.cos(np.pi / nn) * np.sqrt(2.0 * (9.0 + np.cos(2 * np.pi / nn)))
        a_n = a_table[size]
        d_pts = np.take(control, idx[topo.nxt[topo.nxt]], axis=0)
        wu = (a_n * cos_t)[:, None] * e_pts + (cos_t + cos_t1)[:, None] * d_pts
        wv = (a_n * sin_t)[:, None] * e_pts + (sin_t + sin_t1)[:, None] * d_pts
    tu = np.stack([np.bincount(idx, weights=wu[:, c], minlength=nv) for c in range(3)], 1)
    tv = np.stack([np.bincount(idx, weights=wv[:, c], minlength=nv) for c in range(3)], 1)
    smooth_n = _cross(tu, tv)
    flip = np.einsum("vc,vc->v", smooth_n, geo_v) < 0
    smooth_n[flip] *= -1.0
    smooth_n, smooth_ok = _normalise(smooth_n)
    ring_ok = np.zeros(nv, bool)
    full = cyclic & (size == topo.vertex_faces[idx]) & (size == topo.vertex_edges[idx])
    ring_ok[idx[full]] = True
    ring_ok[idx[~full]] = False
    use_smooth = ((rule == _SMOOTH) & ring_ok & smooth_ok)[idx]
    # everything else: sector sums of the geometric corner normals, rings cut at sharp edges
    out = np.take(smooth_n, idx, axis=0)
    ok = use_smooth.copy()
    sub = np.nonzero(~use_smooth)[0]
    if len(sub):
        local = np.full(len(idx), -1, np.int64)
        local[sub] = np.arange(len(sub))
        s_sub = succ[sub]
        s_sub = np.where((s_sub >= 0) & ~sharp_cut[topo.fv_edge[topo.prv[sub]]], local[np.maximum(s_sub, 0)], -1)
        head, _, _, _ = _rings(s_sub, steps)
        sums = np.stack([np.bincount(head, weights=corner[sub, c], minlength=len(sub)) for c in range(3)], 1)
        sector_n, sector_ok = _normalise(np.take(sums, head, axis=0))
        out[sub] = sector_n
        ok[sub] = sector_ok
    if not np.all(ok):  # zero-area sectors: vertex normal, then +Z
        vert_n, vert_ok = _normalise(geo_v)
        out[~ok] = np.where(vert_ok[idx[~ok]][:, None], vert_n[idx[~ok]], np.array([0.0, 0.0, 1.0]))
    return out


# ---------------------------------------------------------------------------
# Public refiner
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Creases:
    """Sharp features at level 0: edge pairs [K, 2] with sharpness [K], vertices [M] with sharpness [M]."""

    edge_pairs: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    edge_sharpness: np.ndarray = field(default_factory=lambda: np.zeros(0))
    corner_vertices: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    corner_sharpness: np.ndarray = field(default_factory=lambda: np.zeros(0))


def _infinite(s: np.ndarray) -> np.ndarray:
    s = np.asarray(s, np.float64)
    return np.where(s >= SHARPNESS_INFINITE, np.inf, s)


class Refiner:
    """Uniform refinement of one polygon mesh to ``level``, with limit positions and normals.

    Build once per topology; then :meth:`points`, :meth:`vertex`, :meth:`varying`,
    :meth:`face_varying`, :meth:`uniform` map level-0 data onto the refined mesh.

    Args:
        counts: [F] vertices per face (faces of fewer than 3 vertices are dropped: ``dropped_faces``).
        indices: [sum(counts)] point index per face-vertex (in range; checked by the caller).
        num_points: V.
        scheme: catmullClark, loop or bilinear.
        level: >= 1.
        interpolate_boundary: none, edgeOnly or edgeAndCorner.
        fvar_linear: faceVaryingLinearInterpolation token.
        creases: edge and vertex sharpness (vertex indices; validated by the caller).
        holes: face indices (out-of-range ones ignored).
        triangulated: for Loop, (counts, indices, face, corners) of the level-0 triangulation
            of non-triangle faces, given by the caller (which owns the polygon triangulator).
    """

    def __init__(self, counts, indices, num_points: int, scheme: str, level: int, *,
                 interpolate_boundary: str = "edgeAndCorner", fvar_linear: str = "cornersPlus1",
                 creases: Creases | None = None, holes=None, triangulated=None):
        counts = np.asarray(counts, np.int64)
        indices = np.asarray(indices, np.int64)
        self.scheme, self.level = scheme, int(level)
        self.interpolate_boundary, self.fvar_linear = interpolate_boundary, fvar_linear
        self.num_points = int(num_points)
        hole = np.zeros(len(counts), bool)
        if holes is not None and len(holes):
            h = np.asarray(holes, np.int64)
            hole[h[(h >= 0) & (h < len(counts))]] = True
        keep = counts >= 3
        self.dropped_faces = np.nonzero(~keep & ~hole)[0]
        fv_keep = np.repeat(keep, counts)
        # level-0 face -> authored face, level-0 face-vertex -> authored face-vertex
        if triangulated is not None:
            t_counts, t_indices, t_face, t_corners = triangulated
            self._face0 = np.asarray(t_face, np.int64)
            self._fv0 = np.asarray(t_corners, np.int64).ravel()
            counts0, indices0 = np.asarray(t_counts, np.int64), np.asarray(t_indices, np.int64)
        else:
            self._face0 = np.nonzero(keep)[0]
            self._fv0 = np.nonzero(fv_keep)[0]
            counts0, indices0 = counts[keep], indices[fv_keep]
        topo = _Topo(counts0, indices0, self.num_points)
        creases = creases or Creases()
        esharp = np.zeros(topo.num_edges)
        if len(creases.edge_pairs):
            eid = topo.edge_index(creases.edge_pairs[:, 0], creases.edge_pairs[:, 1])
            ok = eid >= 0
            self.unmatched_creases = int((~ok).sum())
            np.maximum.at(esharp, eid[ok], _infinite(creases.edge_sharpness)[ok])
        else:
            self.unmatched_creases = 0
        vsharp = np.zeros(self.num_points)
        if len(creases.corner_vertices):
            np.maximum.at(vsharp, creases.corner_vertices, _infinite(creases.corner_sharpness))
        boundary_v = np.zeros(self.num_points, bool)
        boundary_v[topo.edges[topo.edge_faces == 1].ravel()] = True
        if interpolate_boundary == "edgeAndCorner":
            vsharp[boundary_v & (topo.vertex_faces == 1)] = np.inf
        hole0 = hole[self._face0]
        if interpolate_boundary == "none":
            touches = np.bincount(topo.face, weights=boundary_v[topo.indices], minlength=len(counts0)) > 0
            hole0 = hole0 | touches
        self._topo0, self._esharp0, self._vsharp0 = topo, esharp, vsharp
        self._linear = scheme == "bilinear"
        self._loop = scheme == "loop"
        self._vertex_steps, topo_l, self._esharp_l, self._vsharp_l, parent = self._refine_chain(
            topo, esharp, vsharp, self._linear)
        self._varying_steps = None
        #: [V] index at the final level of each authored point (its vertex point)
        self.point_index = self._last_point_index
        self.topology = topo_l
        face = np.arange(len(counts0))
        for p in parent:
            face = face[p]
        self._face_l0 = face  # final face -> level-0 face
        self._out = ~hole0[face]  # final faces drawn
        self.counts = topo_l.counts[self._out]
        self.indices = topo_l.indices.reshape(len(topo_l.counts), -1)[self._out].ravel() \
            if len(topo_l.counts) else topo_l.indices
        self.face_parent = self._face0[face][self._out]  # drawn face -> authored face
        self._fvar_cache: dict[bytes, tuple] = {}
        self._fv_out = np.repeat(self._out, topo_l.counts)
        self._limit = None if self._linear else _limit_stencil(topo_l, self._esharp_l, self._vsharp_l, self._loop)

    def _refine_chain(self, topo, esharp, vsharp, linear):
        step = _refine_loop if self._loop else _refine_cc
        stencils, parents = [], []
        point = np.arange(topo.num_vertices)
        for _ in range(self.level):
            offset = 0 if self._loop else len(topo.counts) + topo.num_edges
            point = point + offset
            st, topo, esharp, vsharp, parent = step(topo, esharp, vsharp, linear)
            stencils.append(st)
            parents.append(parent)
        self._last_point_index = point
        return stencils, topo, esharp, vsharp, parents

    # -- data -----------------------------------------------------------------

    @staticmethod
    def _run(steps, x):
        for st in steps:
            x = st.apply(x)
        return x

    def refined(self, x: np.ndarray) -> np.ndarray:
        """Vertex data [V, ...] at the final level's control vertices (no limit projection)."""
        return self._run(self._vertex_steps, x)

    def vertex(self, x: np.ndarray) -> np.ndarray:
        """Vertex-interpolated data [V, ...] -> limit values at the refined vertices [V', ...]."""
        control = self.refined(x)
        return control if self._limit is None else self._limit.apply(control)

    def points(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(limit positions [V', 3], unit normal per drawn face-vertex [N', 3], or None for bilinear)."""
        control = self.refined(points)
        if self._limit is None:
            return control, None
        limit = self._limit.apply(control)
        normals = _limit_normals(self.topology, self._esharp_l, self._vsharp_l, control, limit, self._loop)
        return limit, normals[self._fv_out]

    def varying(self, x: np.ndarray) -> np.ndarray:
        """Varying data [V, ...] -> linearly refined values at the refined vertices."""
        if self._varying_steps is None:
            self._varying_steps = self._refine_chain(self._topo0, self._esharp0, self._vsharp0, True)[0]
        return self._run(self._varying_steps, x)

    def uniform(self, x: np.ndarray) -> np.ndarray:
        """Per-authored-face data [F, ...] -> per drawn refined face."""
        return np.asarray(x)[self.face_parent]

    def face_varying(self, values: np.ndarray, value_indices: np.ndarray | None = None) -> np.ndarray:
        """Per-authored-face-vertex values [sum(counts), C] -> per drawn refined face-vertex [N', C].

        The channel topology: face-vertices on one point share a channel vertex when they share
        ``value_indices`` [sum(counts)] (an indexed primvar's indices, as OpenSubdiv), else when
        their values are equal (flattened or unindexed data).
        """
        values = np.asarray(values, np.float64)
        flat = values.reshape(len(values), -1)[self._fv0]  # level-0 face-vertex order
        topo0 = self._topo0
        ident = flat if value_indices is None else np.asarray(value_indices, np.float64)[self._fv0][:, None]
        weld = np.concatenate([topo0.indices[:, None].astype(np.float64), ident], axis=1)
        _, chan = np.unique(weld, axis=0, return_inverse=True)
        chan = chan.reshape(-1)
        n_chan = int(chan.max()) + 1 if len(chan) else 0
        key = chan.tobytes()
        if key not in self._fvar_cache:
            self._fvar_cache[key] = self._fvar_channel(chan, n_chan)
        steps, final_indices = self._fvar_cache[key]
        first = np.zeros(n_chan, np.int64)
        first[chan] = np.arange(len(chan))
        data = flat[first]
        data = self._run(steps, data)
        out = data[final_indices][self._fv_out]
        return out.reshape((len(out),) + values.shape[1:])

    def _fvar_channel(self, chan: np.ndarray, n_chan: int):
        """Refinement steps and final face-vertex -> channel value index for one channel topology."""
        topo0 = self._topo0
        ct = _Topo(topo0.counts, chan, n_chan)
        mode = self.fvar_linear
        # channel edges inherit the mesh creases, channel vertices the mesh corners
        esharp = np.zeros(ct.num_edges)
        esharp[ct.fv_edge] = self._esharp0[topo0.fv_edge]
        vsharp = np.zeros(n_chan)
        np.maximum.at(vsharp, chan, self._vsharp0[topo0.indices])
        boundary = np.zeros(n_chan, bool)
        boundary[ct.edges[ct.edge_faces == 1].ravel()] = True
        linear = self._linear or mode == "all"
        if mode == "boundaries":
            vsharp[boundary] = np.inf
        if mode in ("cornersOnly", "cornersPlus1", "cornersPlus2"):
            vsharp[boundary & (ct.vertex_faces == 1)] = np.inf
        if mode in ("cornersPlus1", "cornersPlus2"):
            values_per_point = np.bincount(topo0.indices[np.unique(chan, return_index=True)[1]],
                                           minlength=self.num_points)
            point_of = np.zeros(n_chan, np.int64)
            point_of[chan] = topo0.indices
            vsharp[values_per_point[point_of] >= 3] = np.inf
        steps, topo_l, _, _, _ = self._refine_chain(ct, esharp, vsharp, linear)
        return steps, topo_l.indices


def level_for(level: int | None, counts: np.ndarray, scheme: str) -> int:
    """The level to refine to: ``level`` as asked, else :func:`default_level` of the cage (face sizes [F])."""
    if level is not None:
        return int(level)
    counts = np.asarray(counts)[np.asarray(counts) >= 3]
    return default_level(int(counts.sum()) if scheme != "loop" else int((counts - 2).sum()), scheme)
