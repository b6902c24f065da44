"""Per-prim geometry conversion: UsdGeom.Mesh -> MeshPrototype, implicit shapes -> specs.

Nothing here knows where a prim is placed (see ``instancing``); every result is
in the prim's own local frame.  Conventions (see ``warp_rt.core.scene``): triangles
wind counter-clockwise around their geometric normal; ``leftHanded`` meshes are
flipped (winding only: authored normals keep their direction).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom, UsdLux, UsdShade

from ..core.errors import StageError
from ..core.scene import MeshPrototype, ShapeKind, WarningLog
from ..geometry import shape_meshes as tessellate
from . import subdiv_mesh
from .primvars import corner_primvars
from .shading import mesh_texcoord_primvars
from .textures import read_texcoords
from ..geometry.triangulate import FaceTriangulation, triangulate_faces

#: Primvar interpolations and the element each value belongs to.
CONSTANT, UNIFORM, VERTEX, VARYING, FACE_VARYING = "constant", "uniform", "vertex", "varying", "faceVarying"

#: Implicit shapes intersected in closed form, and the ones drawn as triangles.
ANALYTIC_TYPES = {"Sphere": ShapeKind.SPHERE, "Cylinder": ShapeKind.CYLINDER, "Plane": ShapeKind.PLANE}
TESSELLATED_TYPES = ("Cube", "Cone", "Capsule")

# ---------------------------------------------------------------------------
# Axis frames (column convention, 4x4)
# ---------------------------------------------------------------------------

#: Local +Z onto the USD ``axis`` by a cyclic permutation (a rotation), the same
#: basis UsdImaging uses for cones and cylinders: axis X maps local (X, Y, Z) to
#: (Y, Z, X); axis Y maps it to (Z, X, Y).
_AXIS_COLUMNS = {
    "X": ((0, 1, 0), (0, 0, 1), (1, 0, 0)),
    "Y": ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    "Z": ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
}

#: Plane: local X (width) onto the schema's width axis, local Y (length) onto its
#: length axis and local +Z onto +axis (the normal of UsdImaging's plane mesh).
#: Schema: width is along X for axis Z or Y and along Z for axis X; length is along
#: Y for axis Z or X and along Z for axis Y.  For axes X and Y one in-plane
#: direction is negated to keep a rotation; the plane is symmetric, so the same
#: surface results.
_PLANE_COLUMNS = {
    "X": ((0, 0, -1), (0, 1, 0), (1, 0, 0)),
    "Y": ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
    "Z": ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
}


def _frame(columns: tuple[tuple[int, int, int], ...]) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = np.array(columns, dtype=np.float64).T
    return m


def axis_rotation(axis: str) -> np.ndarray:
    """[4, 4] rotation taking the canonical +Z axis onto the USD axis token ("X", "Y", "Z")."""
    return _frame(_AXIS_COLUMNS[str(axis)])


def plane_rotation(axis: str) -> np.ndarray:
    """[4, 4] rotation taking the canonical plane (width X, length Y, normal +Z) onto a UsdGeom.Plane's axis."""
    return _frame(_PLANE_COLUMNS[str(axis)])


# ---------------------------------------------------------------------------
# Mesh reading
# ---------------------------------------------------------------------------


def read_points(mesh: UsdGeom.Mesh, time: Usd.TimeCode, where: str) -> np.ndarray:
    """[V, 3] float64 points; StageError if any is NaN or Inf."""
    raw = mesh.GetPointsAttr().Get(time)
    points = np.asarray(raw if raw is not None else [], dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(points)):
        bad = int(np.nonzero(~np.all(np.isfinite(points), axis=1))[0][0])
        raise StageError(f"{where}: points contain NaN or Inf (first at index {bad})")
    return points


def read_topology(mesh: UsdGeom.Mesh, time: Usd.TimeCode, num_points: int, where: str):
    """(counts [F], indices [sum(counts)], holes [H]) as int64, validated."""
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time) or [], dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time) or [], dtype=np.int64)
    holes = np.asarray(mesh.GetHoleIndicesAttr().Get(time) or [], dtype=np.int64)
    if counts.size and counts.min() < 0:
        raise StageError(f"{where}: faceVertexCounts has a negative count")
    if int(counts.sum()) != len(indices):
        raise StageError(
            f"{where}: faceVertexCounts sum to {int(counts.sum())} but there are {len(indices)} faceVertexIndices"
        )
    if indices.size and (indices.min() < 0 or indices.max() >= num_points):
        raise StageError(f"{where}: faceVertexIndices out of range for {num_points} points")
    return counts, indices, holes


def flip_winding(tri: FaceTriangulation) -> FaceTriangulation:
    """Swap the last two corners of every triangle (leftHanded -> right-handed)."""
    order = [0, 2, 1]
    return FaceTriangulation(tri.triangles[:, order], tri.face, tri.corners[:, order], tri.degenerate_faces)


def read_normals(mesh: UsdGeom.Mesh, time: Usd.TimeCode) -> tuple[np.ndarray, str] | None:
    """Authored normals and their interpolation: ``primvars:normals`` (flattened) first, else ``normals``."""
    primvar = UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar("normals")
    if primvar and primvar.HasAuthoredValue():
        values = primvar.ComputeFlattened(time)
        interpolation = primvar.GetInterpolation()
    elif mesh.GetNormalsAttr().HasAuthoredValue():
        values = mesh.GetNormalsAttr().Get(time)
        interpolation = mesh.GetNormalsInterpolation()
    else:
        return None
    if values is None:
        return None
    return np.asarray(values, dtype=np.float64).reshape(-1, 3), str(interpolation)


def expand_to_corners(
    values: np.ndarray,
    interpolation: str,
    tri: FaceTriangulation,
    num_points: int,
    num_faces: int,
    num_face_vertices: int,
) -> np.ndarray | None:
    """Per-triangle-corner values [T, 3, C] from primvar values [N, C]; None if the count does not fit.

    Args:
        values: [N, C] primvar values (already flattened if indexed).
        interpolation: constant, uniform (per face), vertex/varying (per point) or
            faceVarying (per face-vertex, in faceVertexIndices order).
        tri: the triangulation whose corners are being filled.
        num_points: the mesh's point count.
        num_faces: the mesh's face count (holes and degenerate faces included).
        num_face_vertices: length of faceVertexIndices.
    """
    if interpolation == CONSTANT:
        element = np.zeros_like(tri.triangles)
        needed = 1
    elif interpolation == UNIFORM:
        element = np.repeat(tri.face[:, None], 3, axis=1)
        needed = num_faces
    elif interpolation in (VERTEX, VARYING):
        element, needed = tri.triangles, num_points
    elif interpolation == FACE_VARYING:
        element, needed = tri.corners, num_face_vertices
    else:
        return None
    if len(values) < needed:
        return None
    return values[element]


# ---------------------------------------------------------------------------
# Material bindings
# ---------------------------------------------------------------------------

#: (mesh material index, ((subset name, material index), ...)) -- equal keys give equal triangle materials.
MaterialKey = tuple[int, tuple[tuple[str, int], ...]]


def _has_own_binding(prim: Usd.Prim) -> bool:
    """Whether a prim authors a material binding relationship (any purpose, direct or collection)."""
    return any(rel.GetName().startswith("material:binding") and rel.GetTargets() for rel in prim.GetRelationships())


def material_key(prim: Usd.Prim, materials, time: Usd.TimeCode = Usd.TimeCode.Default()) -> MaterialKey:
    """Material indices of a gprim and of its materialBind GeomSubsets that bind their own material.

    ``materials`` is a ``MaterialLibrary``; for an instance proxy, the bindings are
    resolved on the proxy prim, so bindings inherited from the instance (or its
    ancestors) apply.
    """
    base = materials.index_for(prim)
    subsets = []
    if prim.IsA(UsdGeom.Mesh):
        for subset in UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets():
            sub = subset.GetPrim()
            index = materials.index_for(sub)
            # its own binding, or a collection binding elsewhere that names the subset
            if _has_own_binding(sub) or index != base:
                subsets.append((sub.GetName(), index))
        if prim.HasAPI(UsdLux.MeshLightAPI):  # the mesh emits as a light: its materials get the light's emission
            base = materials.mesh_light_index(prim, base, time)
            subsets = [(name, materials.mesh_light_index(prim, index, time)) for name, index in subsets]
    return base, tuple(subsets)


def face_materials(prim: Usd.Prim, key: MaterialKey, num_faces: int, time: Usd.TimeCode,
                   warnings: WarningLog | None = None) -> np.ndarray:
    """[F] int32 material index per face: the mesh's, overridden by its materialBind subsets.

    Subsets apply in the order UsdShade lists them (a later one wins on a face two
    subsets share).  A subset whose elementType is not ``face`` or whose indices fall
    outside the mesh's faces is warned (the valid faces still apply).
    """
    out = np.full(num_faces, key[0], dtype=np.int32)
    by_name = dict(key[1])
    for subset in UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets():
        name = subset.GetPrim().GetName()
        if name not in by_name:
            continue
        path = str(subset.GetPath())
        element = subset.GetElementTypeAttr().Get()
        if element != UsdGeom.Tokens.face:
            if warnings is not None:
                warnings.add(f"materialBind GeomSubset of elementType {element} ignored (only face binds)", path)
            continue
        faces = np.asarray(subset.GetIndicesAttr().Get(time) or [], dtype=np.int64)
        valid = (faces >= 0) & (faces < num_faces)
        if not np.all(valid) and warnings is not None:
            warnings.add("GeomSubset indices outside the mesh's faces ignored", path)
        out[faces[valid]] = by_name[name]
    return out


# ---------------------------------------------------------------------------
# Mesh -> prototype
# ---------------------------------------------------------------------------


def build_mesh(
    prim: Usd.Prim, time: Usd.TimeCode, key: MaterialKey, warnings: WarningLog, where: str, path: str,
    materials: tuple = (), subdiv_level: int | None = None,
) -> MeshPrototype | None:
    """Triangulate a UsdGeom.Mesh in its local frame.

    Args:
        prim: the mesh (an instance proxy is fine: its attributes are the prototype's).
        time: time code to read at.
        key: from :func:`material_key`.
        warnings: receives subdivision, degenerate-face and normals warnings.
        where: "file: prim" prefix for error messages.
        path: the prim path stored in the prototype and the warnings.
        materials: the material table so far (``scene.Material``; indices of ``key``), to
            read the primvars its primvar readers ask for; () reads none.
        subdiv_level: subdivision surfaces (``subdivisionScheme`` not ``none``) are refined to
            this level (None: ``subdiv.default_level``; 0: the cage) -- see ``warp_rt.geometry.subdiv``.
            Their UVs and primvar-reader values are refined with the surface
            (``SubdividedMesh.primvar``) before they are split into triangle corners.

    Returns:
        The prototype, or None when the mesh has no triangles (warned).
    """
    mesh = UsdGeom.Mesh(prim)
    points = read_points(mesh, time, where)
    counts, indices, holes = read_topology(mesh, time, len(points), where)
    num_faces = len(counts)
    surface = subdiv_mesh.refine_usd_mesh(mesh, time, points, counts, indices, holes, subdiv_level, warnings, path)
    if surface is not None:  # drawn: the refined limit surface, with its limit normals
        points, counts, indices, holes = surface.points, surface.counts, surface.indices, None
    tri = triangulate_faces(points, counts, indices, holes) if surface is None else surface.triangulation()
    if tri.degenerate_faces.size:
        warnings.add("faces with fewer than 3 vertices skipped", path)
    if tri.num_triangles == 0:
        warnings.add("mesh has no faces", path)
        return None
    if mesh.GetOrientationAttr().Get(time) == UsdGeom.Tokens.leftHanded:
        tri = flip_winding(tri)
    normals = None
    authored = read_normals(mesh, time)
    if surface is not None:
        if authored is not None:
            warnings.add("authored normals ignored on a subdivision surface (limit normals used)", path)
        authored = None if surface.normals is None else (surface.normals, FACE_VARYING)
    if authored is not None and not np.all(np.isfinite(authored[0])):
        bad = int(np.nonzero(~np.all(np.isfinite(authored[0]), axis=1))[0][0])
        raise StageError(f"{where}: normals contain NaN or Inf (first at index {bad})")
    if authored is not None:
        normals = expand_to_corners(authored[0], authored[1], tri, len(points), len(counts), len(indices))
        if normals is None:
            warnings.add(f"normals ({authored[1]}, {len(authored[0])} values) do not fit the mesh; faceted", path)
    uvs, uv_name = read_corner_uvs(prim, time, tri, len(points), len(counts), len(indices), warnings, path, surface)
    face_parent = np.arange(num_faces) if surface is None else surface.face_parent
    triangle_materials = face_materials(prim, key, num_faces, time, warnings)[face_parent[tri.face]]
    primvars = None
    if materials:
        def expand(values: np.ndarray, interpolation: str, name: str) -> np.ndarray | None:
            if surface is not None:  # authored on the cage: onto the refined mesh first
                refined = surface.primvar(values, interpolation, _primvar_indices(prim, name, time, interpolation))
                if refined is None:
                    return None
                values, interpolation = refined
            return expand_to_corners(values, interpolation, tri, len(points), len(counts), len(indices))

        primvars = corner_primvars(prim, time, triangle_materials, materials, expand, warnings, path)
    return MeshPrototype(
        path=path,
        points=points.astype(np.float32),
        triangles=tri.triangles.astype(np.int32),
        corner_normals=None if normals is None else normals.astype(np.float32),
        triangle_materials=triangle_materials,
        double_sided=bool(mesh.GetDoubleSidedAttr().Get(time)),
        corner_uvs=uvs,
        uv_primvar=uv_name,
        corner_primvars=primvars,
        subdivision="" if surface is None else surface.description,
    )


def _primvar_indices(prim: Usd.Prim, name: str, time: Usd.TimeCode, interpolation: str) -> np.ndarray | None:
    """[n] indices of an indexed faceVarying primvar (its seams, for ``SubdividedMesh.primvar``), else None."""
    if interpolation != FACE_VARYING:
        return None
    pv = UsdGeom.PrimvarsAPI(prim).FindPrimvarWithInheritance(name)
    indices = pv.GetIndices(time) if pv and pv.IsIndexed() else None
    return np.asarray(indices) if indices else None


def read_corner_uvs(
    prim: Usd.Prim, time: Usd.TimeCode, tri: FaceTriangulation, num_points: int, num_faces: int,
    num_face_vertices: int, warnings: WarningLog, path: str, surface: subdiv_mesh.SubdividedMesh | None = None,
) -> tuple[np.ndarray | None, str]:
    """[T, 3, 2] float32 texture coordinates of the primvar the mesh's textures read, and its name.

    The primvar is the one named by the first UsdPrimvarReader_float2 feeding a texture
    of the bound materials (one set per mesh; a second name is warned and ignored).
    Any interpolation (constant, uniform, vertex, varying, faceVarying) and indexed
    primvars are accepted.  None when no texture reads a primvar or the mesh lacks it
    (the reader's fallback st then applies).
    """
    names = mesh_texcoord_primvars(prim)
    if not names:
        return None, ""
    if len(names) > 1:
        warnings.add(f"several texture coordinate primvars (only {names[0]} used): {', '.join(names)}", path)
    authored = read_texcoords(prim, names[0], time)
    if authored is not None and surface is not None:  # authored on the cage: onto the refined mesh
        indices = UsdGeom.PrimvarsAPI(prim).GetPrimvar(names[0]).GetIndices(time)  # seams of indexed UVs
        refined = surface.primvar(*authored, np.asarray(indices) if indices else None)
        if refined is None:
            warnings.add(f"primvars:{names[0]} ({authored[1]}, {len(authored[0])} values) does not fit the mesh", path)
            return None, ""
        authored = refined
    if authored is None:
        return None, ""
    uvs = expand_to_corners(authored[0], authored[1], tri, num_points, num_faces, num_face_vertices)
    if uvs is None:
        warnings.add(f"primvars:{names[0]} ({authored[1]}, {len(authored[0])} values) does not fit the mesh", path)
        return None, ""
    return uvs.astype(np.float32), names[0]


# ---------------------------------------------------------------------------
# Implicit shapes
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class AnalyticSpec:
    """An implicit shape in canonical form: params per ``AnalyticShapes.params``, frame onto the USD axis."""

    kind: ShapeKind
    params: tuple[float, float, float, float]
    axis_frame: np.ndarray  # [4, 4] canonical -> prim local
    double_sided: bool
    left_handed: bool


def _size(prim: Usd.Prim, name: str, time: Usd.TimeCode, where: str) -> float:
    raw = prim.GetAttribute(name).Get(time)
    try:
        value = float(raw) if raw is not None else 0.0
    except (TypeError, ValueError):
        raise StageError(f"{where}: {name} must be a number, got {type(raw).__name__} {raw!r}") from None
    if not np.isfinite(value):
        raise StageError(f"{where}: {name} is {value}")
    if value < 0.0:
        raise StageError(f"{where}: negative {name} {value:g}")
    return value


def _axis(prim: Usd.Prim, time: Usd.TimeCode) -> str:
    axis = prim.GetAttribute("axis").Get(time)
    return str(axis) if axis in ("X", "Y", "Z") else "Z"


def read_analytic(prim: Usd.Prim, time: Usd.TimeCode, where: str) -> AnalyticSpec:
    """Sphere, Cylinder or Plane -> :class:`AnalyticSpec` (StageError on negative sizes)."""
    kind = ANALYTIC_TYPES[prim.GetTypeName()]
    if kind == ShapeKind.SPHERE:
        params, frame = (_size(prim, "radius", time, where), 0.0, 0.0, 0.0), np.eye(4)
    elif kind == ShapeKind.CYLINDER:
        params = (_size(prim, "radius", time, where), _size(prim, "height", time, where), 0.0, 0.0)
        frame = axis_rotation(_axis(prim, time))
    else:
        params = (_size(prim, "width", time, where), _size(prim, "length", time, where), 0.0, 0.0)
        frame = plane_rotation(_axis(prim, time))
    gprim = UsdGeom.Gprim(prim)
    return AnalyticSpec(
        kind=kind,
        params=params,
        axis_frame=frame,
        double_sided=bool(gprim.GetDoubleSidedAttr().Get(time)),
        left_handed=gprim.GetOrientationAttr().Get(time) == UsdGeom.Tokens.leftHanded,
    )


def tessellated_params(prim: Usd.Prim, time: Usd.TimeCode, where: str) -> tuple:
    """Hashable description of a Cube/Cone/Capsule (type, sizes, axis, orientation, doubleSided)."""
    type_name = prim.GetTypeName()
    gprim = UsdGeom.Gprim(prim)
    common = (str(gprim.GetOrientationAttr().Get(time)), bool(gprim.GetDoubleSidedAttr().Get(time)))
    if type_name == "Cube":
        return (type_name, _size(prim, "size", time, where), "Z") + common
    sizes = (_size(prim, "radius", time, where), _size(prim, "height", time, where))
    return (type_name, *sizes, _axis(prim, time)) + common


def build_tessellated(params: tuple, material: int, path: str) -> MeshPrototype | None:
    """Prototype (prim-local frame, axis baked into the points) from :func:`tessellated_params`.

    Returns None when the shape has no surface (a cone or capsule of radius 0 and no
    height: every triangle collapses), which the caller warns about.
    """
    type_name, orientation, double_sided = params[0], params[-2], params[-1]
    if type_name == "Cube":
        tri_mesh, axis = tessellate.cube(params[1]), params[2]
    elif type_name == "Cone":
        tri_mesh, axis = tessellate.cone(params[1], params[2]), params[3]
    else:
        tri_mesh, axis = tessellate.capsule(params[1], params[2]), params[3]
    if len(tri_mesh.triangles) == 0:
        return None
    rot = axis_rotation(axis)[:3, :3]
    triangles = tri_mesh.triangles
    normals = None if tri_mesh.corner_normals is None else tri_mesh.corner_normals @ rot.T
    if orientation == UsdGeom.Tokens.leftHanded:  # inside-out surface: reverse winding and normals
        triangles = triangles[:, [0, 2, 1]]
        normals = None if normals is None else -normals[:, [0, 2, 1]]
    return MeshPrototype(
        path=path,
        points=(tri_mesh.points @ rot.T).astype(np.float32),
        triangles=triangles.astype(np.int32),
        corner_normals=None if normals is None else normals.astype(np.float32),
        triangle_materials=np.full(len(triangles), material, dtype=np.int32),
        double_sided=double_sided,
    )
