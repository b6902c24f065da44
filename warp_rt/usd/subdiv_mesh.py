"""UsdGeom.Mesh -> refined subdivision surface: the mesh's subdivision attributes (scheme, creases, corners,
boundary and face-varying interpolation) read at a time code and handed to warp_rt.geometry.subdiv's Refiner."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.subdiv import BOUNDARY_MODES, FVAR_MODES, SCHEMES, Creases, Refiner, level_for


@dataclass(frozen=True)
class SubdividedMesh:
    """A refined subdivision surface, in the form ``geometry.build_mesh`` consumes.

    Attributes:
        points: [V', 3] limit positions (bilinear: refined points).
        counts: [F'] vertices per drawn face (4 for Catmull-Clark/bilinear, 3 for Loop).
        indices: [sum(counts)] point per face-vertex.
        normals: [sum(counts), 3] unit limit normal per face-vertex (faceVarying), None for bilinear.
        face_parent: [F'] authored face of each drawn face.
        description: e.g. "catmullClark level 2 (limit surface)".
        refiner: maps authored primvars onto the refined mesh (:meth:`primvar`).
    """

    points: np.ndarray
    counts: np.ndarray
    indices: np.ndarray
    normals: np.ndarray | None
    face_parent: np.ndarray
    description: str
    refiner: Refiner
    num_authored_points: int
    num_authored_faces: int
    num_authored_face_vertices: int
    kept_vertices: np.ndarray | None = None  # [V'] refined vertex of each point kept (None: all)

    def triangulation(self):
        """The drawn faces as triangles (a ``triangulate.FaceTriangulation``): each quad split along its
        shorter diagonal (refined quads are rarely planar, so the general polygon path is not needed)."""
        from ..geometry.triangulate import FaceTriangulation

        k = 3 if np.all(self.counts == 3) else 4
        fv = np.arange(len(self.indices), dtype=np.int64).reshape(-1, k)
        if k == 3:
            corners = fv
        else:
            p = self.points[self.indices[fv]]
            short02 = np.linalg.norm(p[:, 0] - p[:, 2], axis=1) <= np.linalg.norm(p[:, 1] - p[:, 3], axis=1)
            split_02 = np.stack([fv[:, [0, 1, 2]], fv[:, [0, 2, 3]]], 1)
            split_13 = np.stack([fv[:, [0, 1, 3]], fv[:, [1, 2, 3]]], 1)
            corners = np.where(short02[:, None, None], split_02, split_13).reshape(-1, 3)
        face = np.repeat(np.arange(len(fv), dtype=np.int64), 1 if k == 3 else 2)
        return FaceTriangulation(self.indices[corners], face, corners, np.zeros(0, np.int64))

    def primvar(self, values: np.ndarray, interpolation: str,
                value_indices: np.ndarray | None = None) -> tuple[np.ndarray, str] | None:
        """Authored primvar values [n, C] of an interpolation -> values on the refined mesh and their
        interpolation (uniform -> per refined face, vertex -> limit values, varying -> linear, faceVarying
        -> refined channel, see :meth:`Refiner.face_varying` for ``value_indices``); None when the
        count does not fit the authored mesh."""
        values = np.asarray(values, np.float64)
        r = self.refiner
        if interpolation == "constant":
            return values, interpolation
        if interpolation == "uniform":
            return (r.uniform(values), interpolation) if len(values) >= self.num_authored_faces else None
        if interpolation in ("vertex", "varying"):
            if len(values) < self.num_authored_points:
                return None
            x = values[: self.num_authored_points]
            out = r.vertex(x) if interpolation == "vertex" else r.varying(x)
            return (out if self.kept_vertices is None else out[self.kept_vertices]), interpolation
        if interpolation == "faceVarying":
            if len(values) < self.num_authored_face_vertices:
                return None
            n = self.num_authored_face_vertices
            if value_indices is not None and len(value_indices) != len(values):
                value_indices = None
            ids = None if value_indices is None else np.asarray(value_indices)[:n]
            return r.face_varying(values[:n], ids), interpolation
        return None


def _token(attr, allowed: tuple[str, ...], fallback: str, time) -> str:
    value = attr.Get(time) if attr else None
    return str(value) if value is not None else fallback


def _array(attr, time, dtype) -> np.ndarray:
    value = attr.Get(time) if attr else None
    return np.asarray(value if value is not None else [], dtype=dtype).ravel()


def read_creases(mesh, time, num_points: int, warnings, path: str) -> Creases:
    """Creases and corners of a UsdGeom.Mesh, validated; bad entries are warned and ignored.

    ``creaseSharpnesses`` holds one value per crease or one per crease edge (schema);
    negative or non-finite sharpness, indices out of range and lengths that do not add up
    are each one warning-summary entry naming the prim.
    """
    c_idx = _array(mesh.GetCreaseIndicesAttr(), time, np.int64)
    c_len = _array(mesh.GetCreaseLengthsAttr(), time, np.int64)
    c_sharp = _array(mesh.GetCreaseSharpnessesAttr(), time, np.float64)
    k_idx = _array(mesh.GetCornerIndicesAttr(), time, np.int64)
    k_sharp = _array(mesh.GetCornerSharpnessesAttr(), time, np.float64)
    pairs, pair_sharp = np.zeros((0, 2), np.int64), np.zeros(0)
    if len(c_idx) or len(c_len):
        if np.any(c_len < 0) or int(c_len.sum()) != len(c_idx):
            warnings.add(f"creaseLengths sum to {int(c_len.sum())} but there are {len(c_idx)} creaseIndices "
                         "(creases ignored)", path)
        elif len(c_idx) and (c_idx.min() < 0 or c_idx.max() >= num_points):
            warnings.add(f"creaseIndices out of range for {num_points} points (creases ignored)", path)
        else:
            crease_of = np.repeat(np.arange(len(c_len)), c_len)
            consecutive = np.nonzero(crease_of[1:] == crease_of[:-1])[0] if len(c_idx) > 1 else np.zeros(0, int)
            n_edges = int(np.maximum(c_len - 1, 0).sum())
            if len(c_sharp) == len(c_len):
                per_edge = c_sharp[crease_of[consecutive]]
            elif len(c_sharp) == n_edges:
                per_edge = c_sharp
            else:
                warnings.add(f"creaseSharpnesses has {len(c_sharp)} values for {len(c_len)} creases of "
                             f"{n_edges} edges (creases ignored)", path)
                per_edge = None
            if per_edge is not None:
                pairs = np.stack([c_idx[consecutive], c_idx[consecutive + 1]], axis=1)
                pair_sharp = _checked_sharpness(per_edge, "creaseSharpnesses", warnings, path)
    corners, corner_sharp = np.zeros(0, np.int64), np.zeros(0)
    if len(k_idx) or len(k_sharp):
        if len(k_idx) != len(k_sharp):
            warnings.add(f"cornerSharpnesses has {len(k_sharp)} values for {len(k_idx)} cornerIndices "
                         "(corners ignored)", path)
        elif len(k_idx) and (k_idx.min() < 0 or k_idx.max() >= num_points):
            warnings.add(f"cornerIndices out of range for {num_points} points (corners ignored)", path)
        else:
            corners, corner_sharp = k_idx, _checked_sharpness(k_sharp, "cornerSharpnesses", warnings, path)
    return Creases(pairs, pair_sharp, corners, corner_sharp)


def _checked_sharpness(s: np.ndarray, name: str, warnings, path: str) -> np.ndarray:
    bad = ~np.isfinite(s) & ~(s == np.inf) | (s < 0)
    if np.any(bad):
        warnings.add(f"{name} negative or NaN (treated as 0, smooth)", path)
    return np.where(bad, 0.0, s)


def refine_usd_mesh(mesh, time, points: np.ndarray, counts: np.ndarray, indices: np.ndarray, holes: np.ndarray,
                    level: int | None, warnings, path: str) -> SubdividedMesh | None:
    """Refine a UsdGeom.Mesh whose ``subdivisionScheme`` is not ``none``; None when it is, or at level 0.

    Args:
        mesh: the UsdGeom.Mesh (its subdivision attributes are read at ``time``).
        points, counts, indices, holes: the validated cage (``geometry.read_topology``).
        level: ``--subdiv-level``; None chooses :func:`default_level`; 0 draws the cage.
        warnings: receives bad creases, approximations and dropped faces.
        path: the prim path named in the warnings.
    """
    scheme = _token(mesh.GetSubdivisionSchemeAttr(), SCHEMES, "catmullClark", time)
    if scheme == "none":
        return None
    if scheme not in SCHEMES:
        warnings.add(f"subdivisionScheme {scheme} unknown (rendered as control cage)", path)
        return None
    level = level_for(level, counts, scheme)
    if level <= 0 or not np.any(np.asarray(counts) >= 3):  # no polygon to refine: the cage path warns
        return None
    boundary = _token(mesh.GetInterpolateBoundaryAttr(), BOUNDARY_MODES, "edgeAndCorner", time)
    if boundary not in BOUNDARY_MODES:
        warnings.add(f"interpolateBoundary {boundary} unknown (edgeAndCorner used)", path)
        boundary = "edgeAndCorner"
    fvar = _token(mesh.GetFaceVaryingLinearInterpolationAttr(), FVAR_MODES, "cornersPlus1", time)
    if fvar not in FVAR_MODES:
        warnings.add(f"faceVaryingLinearInterpolation {fvar} unknown (cornersPlus1 used)", path)
        fvar = "cornersPlus1"
    if fvar == "cornersPlus2":
        warnings.add("faceVaryingLinearInterpolation cornersPlus2 applied as cornersPlus1", path)
    if scheme == "catmullClark" and str(mesh.GetTriangleSubdivisionRuleAttr().Get(time)) == "smooth":
        warnings.add("triangleSubdivisionRule smooth not applied (catmullClark rule used)", path)
    creases = read_creases(mesh, time, len(points), warnings, path)
    triangulated = None
    if scheme == "loop" and np.any(counts[counts >= 3] != 3):
        from ..geometry.triangulate import triangulate_faces

        tri = triangulate_faces(points, counts, indices, None)
        warnings.add("loop subdivision of non-triangle faces (triangulated first)", path)
        triangulated = (np.full(tri.num_triangles, 3), tri.triangles.ravel(), tri.face, tri.corners)
    refiner = Refiner(counts, indices, len(points), scheme, level, interpolate_boundary=boundary,
                      fvar_linear=fvar, creases=creases, holes=holes, triangulated=triangulated)
    if refiner.unmatched_creases:
        warnings.add("crease edges that are not edges of the mesh (ignored)", path)
    if refiner.dropped_faces.size:
        warnings.add("faces with fewer than 3 vertices skipped", path)
    limit, normals = refiner.points(points)
    if normals is not None and str(mesh.GetOrientationAttr().Get(time)) == "leftHanded":
        normals = -normals  # the caller flips the winding of leftHanded meshes; normals follow it
    surface = "limit surface" if scheme != "bilinear" else "refined"
    kept, drawn = None, refiner.indices
    if len(refiner.counts) < len(refiner.topology.counts):  # holes: drop the points only they use
        kept, drawn = np.unique(refiner.indices, return_inverse=True)
        limit, drawn = limit[kept], drawn.reshape(-1)
    return SubdividedMesh(
        points=limit, counts=refiner.counts, indices=drawn, normals=normals,
        face_parent=refiner.face_parent, description=f"{scheme} level {level} ({surface})", refiner=refiner,
        num_authored_points=len(points), num_authored_faces=len(counts), num_authored_face_vertices=len(indices),
        kept_vertices=kept,
    )
