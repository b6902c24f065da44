"""Placing geometry: the stage walk, instanceable prims and PointInstancers.

Each drawn gprim becomes rows of ``Scene.instances`` (meshes, tessellated shapes)
or ``Scene.shapes`` (analytic shapes).  Triangles are never copied per instance:
a mesh is converted once per *source* and reused by every placement:

* a plain prim is its own source;
* a prim inside an instanceable prim is visited as an instance proxy
  (``Usd.TraverseInstanceProxies``); its source is the prim in the prototype
  (``GetPrimInPrototype``), so all instances share one MeshPrototype;
* a PointInstancer's prototype subtrees are walked once each; every instance
  adds one row per drawn prim of its prototype.

Material bindings and semantic labels are resolved on the prim as drawn: the
instance proxy (so bindings and labels inherited from the instance and its
ancestors apply) or, for PointInstancer prototypes, the prototype prim (labels
fall back to the PointInstancer's own when the prototype has none).  Meshes are
shared only between placements whose material bindings agree.

A shared prototype is named (``MeshPrototype.path``) after the first prim drawn
from it (for instances: the first instance proxy path).  PointInstancer
prototypes are judged visible from their root prim down (the root's ancestors,
often an invisible or ``over`` container, do not hide them).

Instance ids (>= 1) follow traversal order.  One rendered instance is: an
outermost instanceable prim (everything under it, nested instancing included),
else one instance of a top-level PointInstancer (index = its instance index),
else one gprim.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

from ..core.errors import StageError
from ..core.scene import AnalyticShapes, Instances, MeshPrototype, WarningLog
from ..core.scene_checks import FLOAT32_MAX, drawable_transforms
from . import geometry, points_curves, subdiv_lod

#: Purposes that a final-quality render draws by default (``guide`` and ``proxy`` are
#: skipped; ``StageOptions.purposes`` / ``--purpose`` chooses others besides ``default``).
DRAWN_PURPOSES = (UsdGeom.Tokens.default_, UsdGeom.Tokens.render)

#: PointInstancers nested deeper than this inside each other's prototypes are
#: skipped (guards against a prototype that instances itself).
MAX_INSTANCER_NESTING = 8

#: Predicate for walking PointInstancer prototypes: these are often kept out of
#: the default traversal under an ``over`` or a ``class``, so only activity counts.
PROTOTYPE_PREDICATE = Usd.PrimIsActive & Usd.PrimIsLoaded


def to_column(m) -> np.ndarray:
    """Gf.Matrix4d (row-vector convention) -> [4, 4] float64 column convention."""
    return np.array(m, dtype=np.float64).T


def drawable_prims(root: Usd.Prim, time: Usd.TimeCode, predicate,
                   purposes: tuple[str, ...] = DRAWN_PURPOSES) -> Iterator[Usd.Prim]:
    """Gprims and PointInstancers at or under ``root`` that are drawn.

    Equivalent to keeping prims whose ComputeVisibility is not ``invisible`` (an
    invisible prim hides its subtree) and whose ComputePurpose is default or
    render (or one of ``purposes``).  A PointInstancer's subtree is not walked: its prototypes are drawn
    only through it.
    """
    it = iter(Usd.PrimRange(root, Usd.TraverseInstanceProxies(predicate)))
    for prim in it:
        if not prim.IsA(UsdGeom.Imageable):
            continue
        imageable = UsdGeom.Imageable(prim)
        if imageable.GetVisibilityAttr().Get(time) == UsdGeom.Tokens.invisible:
            it.PruneChildren()
            continue
        is_instancer = prim.IsA(UsdGeom.PointInstancer)
        if is_instancer:
            it.PruneChildren()
        if (is_instancer or prim.IsA(UsdGeom.Gprim)) and imageable.ComputePurpose() in purposes:
            yield prim


@dataclass(frozen=True)
class DrawItem:
    """A prim of a PointInstancer prototype and its transform into the prototype root's frame."""

    prim: Usd.Prim
    rel: np.ndarray  # [4, 4] column convention


@dataclass(frozen=True)
class Placed:
    """The result of a walk: Scene fields ``prototypes`` ... ``tessellated``."""

    prototypes: tuple[MeshPrototype, ...]
    instances: Instances
    shapes: AnalyticShapes
    instance_paths: dict[int, tuple[str, int]]  # instance_id -> (prim path, instance index or -1)
    tessellated: tuple[str, ...]


@dataclass
class _Rows:
    """Accumulated placement rows (lists of per-call arrays)."""

    prototype: list
    matrix: list
    handle: list
    semantic: list


class Placer:
    """Walks a stage and accumulates prototypes, placements and analytic shapes."""

    def __init__(self, source: str, time: Usd.TimeCode, xform_cache: UsdGeom.XformCache, materials, semantics,
                 warnings: WarningLog, purposes: tuple[str, ...] = DRAWN_PURPOSES, subdiv_level: int | None = None,
                 subdiv_view=None):
        self.source = source
        self.purposes = tuple(purposes)
        self.time = time
        self.xf = xform_cache
        self.materials = materials
        self.semantics = semantics
        self.warnings = warnings
        self.subdiv_level = subdiv_level  # refinement of subdivision surfaces (see geometry.build_mesh)
        self.subdiv_view = subdiv_view  # subdiv_lod.SubdivView: level per mesh when subdiv_level is None
        self.prototypes: list[MeshPrototype] = []
        self._prototype_cache: dict[tuple, int | None] = {}
        self._items_cache: dict[str, list[DrawItem]] = {}
        self._mesh_rows = _Rows([], [], [], [])
        self._shape_rows = _Rows([], [], [], [])
        self._shape_info: list[tuple] = []  # (kind, params, material, double_sided, path) per shape call
        self._keys: dict[tuple[str, int], int] = {}
        self._tessellated: dict[str, None] = {}
        self._warned: set[tuple[str, str]] = set()

    # -- public ----------------------------------------------------------

    def place_stage(self, stage: Usd.Stage) -> None:
        """Draw every visible, renderable prim of the composed stage."""
        for prim in drawable_prims(stage.GetPseudoRoot(), self.time, Usd.PrimDefaultPredicate, self.purposes):
            world = to_column(self.xf.GetLocalToWorldTransform(prim))
            unit = _enclosing_instance(prim)
            if prim.IsA(UsdGeom.PointInstancer):
                self._place_instancer(prim, world, unit)
            else:
                handle = self._handle(unit or (str(prim.GetPath()), -1))
                self.draw(prim, world[None], np.array([handle]), fallback=None)

    def draw(self, prim: Usd.Prim, worlds: np.ndarray, handles: np.ndarray, fallback: Usd.Prim | None) -> None:
        """Add one placement of ``prim`` per row of ``worlds`` [N, 4, 4] (instance handles [N])."""
        type_name = prim.GetTypeName()
        path = str(prim.GetPath())
        if not np.all(np.isfinite(worlds)):
            raise StageError(f"{self.source}: {path}: transform contains NaN or Inf")
        # the prim's own data is read (and refused if invalid) whether or not a placement is drawn
        spec = None
        shape_rows = None
        if prim.IsA(UsdGeom.Mesh):
            index = self._mesh_prototype(prim, path, worlds)
        elif prim.IsA(UsdGeom.Points):
            shape_rows = points_curves.points_shapes(prim, self.time, f"{self.source}: {path}")
        elif prim.IsA(UsdGeom.BasisCurves):
            index, why = self._ribbon_prototype(prim, path)  # authored normals: oriented ribbons
            if why:  # no usable normals: round tubes of their widths (the schema's widths-only curves)
                shape_rows, normals = points_curves.curves_shapes(prim, self.time, f"{self.source}: {path}",
                                                                  lambda reason: self._warn_once(reason, path))
                if normals:
                    self._warn_once(f"BasisCurves {why}: drawn as round tubes", path)
        elif type_name in geometry.TESSELLATED_TYPES:
            index = self._tessellated_prototype(prim, path)
        elif type_name in geometry.ANALYTIC_TYPES:
            spec = geometry.read_analytic(prim, self.time, f"{self.source}: {path}")
        else:
            self._warn_once(f"unsupported prim type {type_name}", path)
            return
        drawable = drawable_transforms(worlds)
        if not np.all(drawable):
            self._warn_once("degenerate transform (zero scale, or beyond float32 range): not drawn", path)
            worlds, handles = worlds[drawable], handles[drawable]
            if not len(worlds):
                return
        if spec is not None:
            self._add_shapes(prim, spec, path, worlds, handles, fallback)
            return
        if shape_rows is not None:
            self._add_shape_rows(prim, shape_rows, path, worlds, handles, fallback)
            return
        if index is not None:
            rows = self._mesh_rows
            rows.prototype.append(np.full(len(worlds), index, np.int32))
            rows.matrix.append(worlds)
            rows.handle.append(handles)
            rows.semantic.append(np.full(len(worlds), self._semantic(prim, fallback), np.uint32))

    def finish(self) -> Placed:
        """Everything placed, with instance ids assigned in traversal order."""
        mesh_handles = _cat(self._mesh_rows.handle, np.int64)
        shape_handles = _cat(self._shape_rows.handle, np.int64)
        used = np.unique(np.concatenate([mesh_handles, shape_handles]))  # creation (= traversal) order
        ids = np.zeros(len(self._keys), dtype=np.uint32)
        ids[used] = np.arange(1, len(used) + 1, dtype=np.uint32)
        keys = list(self._keys)
        instance_paths = {int(ids[h]): keys[h] for h in used}
        instances = Instances(
            prototype=_cat(self._mesh_rows.prototype, np.int32),
            object_to_world=_cat(self._mesh_rows.matrix, np.float64, (0, 4, 4)),
            instance_id=ids[mesh_handles],
            semantic_id=_cat(self._mesh_rows.semantic, np.uint32),
        )
        return Placed(tuple(self.prototypes), instances, self._shapes(ids[shape_handles]), instance_paths,
                      tuple(self._tessellated))

    # -- instances -------------------------------------------------------

    def _handle(self, key: tuple[str, int]) -> int:
        return self._keys.setdefault(key, len(self._keys))

    def _place_instancer(self, prim: Usd.Prim, world: np.ndarray, unit: tuple[str, int] | None) -> None:
        """Draw a PointInstancer's instances (one row per prototype prim per instance)."""
        resolved = self._instances_of(prim)
        if resolved is None:
            return
        xforms, proto_index, protos = resolved
        items = [self._prototype_items(p, 0) for p in protos]
        has_items = np.array([bool(x) for x in items], dtype=bool)
        drawn = np.nonzero((proto_index >= 0) & has_items[np.maximum(proto_index, 0)])[0]
        path = str(prim.GetPath())
        handles = np.full(len(proto_index), -1, np.int64)
        for i in drawn:
            handles[i] = self._handle(unit or (path, int(i)))
        worlds = world @ xforms
        for k, proto_items in enumerate(items):
            sel = np.nonzero(proto_index == k)[0]
            for item in proto_items if sel.size else ():
                self.draw(item.prim, worlds[sel] @ item.rel, handles[sel], fallback=prim)

    def _instances_of(self, prim: Usd.Prim):
        """(instance transforms [M, 4, 4] relative to the instancer, prototype index [M], prototype prims),
        keeping only visible instances with a valid prototype; None when nothing is drawn."""
        pi = UsdGeom.PointInstancer(prim)
        path = str(prim.GetPath())
        stage = prim.GetStage()
        protos = [stage.GetPrimAtPath(t) for t in pi.GetPrototypesRel().GetForwardedTargets()]
        proto_index = np.asarray(pi.GetProtoIndicesAttr().Get(self.time) or [], dtype=np.int64)
        if not protos or not proto_index.size:
            return None
        xforms = pi.ComputeInstanceTransformsAtTime(
            self.time, self.time, UsdGeom.PointInstancer.IncludeProtoXform, UsdGeom.PointInstancer.IgnoreMask
        )
        if len(xforms) != len(proto_index):
            self._warn_once("PointInstancer positions/orientations/scales do not match protoIndices; skipped", path)
            return None
        mask = np.asarray(pi.ComputeMaskAtTime(self.time) or [True] * len(proto_index), dtype=bool)
        valid = (proto_index >= 0) & (proto_index < len(protos))
        if not np.all(valid):
            self._warn_once("PointInstancer protoIndices out of range (instances skipped)", path)
        proto_index = np.where(mask & valid, proto_index, -1)
        return np.transpose(np.array(xforms, dtype=np.float64), (0, 2, 1)), proto_index, protos

    def _prototype_items(self, root: Usd.Prim, depth: int) -> list[DrawItem]:
        """Drawn prims of one PointInstancer prototype subtree, relative to its root (walked once)."""
        key = str(root.GetPath())
        if key in self._items_cache:
            return self._items_cache[key]
        self._items_cache[key] = []  # a prototype that contains itself yields nothing
        items = []
        if root.IsValid():
            for prim in drawable_prims(root, self.time, PROTOTYPE_PREDICATE, self.purposes):
                rel = np.eye(4) if prim == root else to_column(self.xf.ComputeRelativeTransform(prim, root)[0])
                if prim.IsA(UsdGeom.PointInstancer):
                    items.extend(self._nested_items(prim, rel, depth + 1))
                else:
                    items.append(DrawItem(prim, rel))
        self._items_cache[key] = items
        return items

    def _nested_items(self, prim: Usd.Prim, rel: np.ndarray, depth: int) -> list[DrawItem]:
        """A PointInstancer inside a prototype, flattened into items of the outer prototype."""
        if depth > MAX_INSTANCER_NESTING:
            self._warn_once("PointInstancer nesting too deep (skipped)", str(prim.GetPath()))
            return []
        resolved = self._instances_of(prim)
        if resolved is None:
            return []
        xforms, proto_index, protos = resolved
        out = []
        for i in np.nonzero(proto_index >= 0)[0]:
            for item in self._prototype_items(protos[proto_index[i]], depth):
                out.append(DrawItem(item.prim, rel @ xforms[i] @ item.rel))
        return out

    # -- prototypes ------------------------------------------------------

    def _mesh_prototype(self, prim: Usd.Prim, path: str, worlds: np.ndarray) -> int | None:
        level, auto = self.subdiv_level, None
        if level is None and self.subdiv_view is not None:  # one prototype per level the placements need
            level = auto = subdiv_lod.mesh_level(prim, self.time, worlds, self.subdiv_view, f"{self.source}: {path}")
        key = ("mesh", _source_path(prim), geometry.material_key(prim, self.materials, self.time), level)
        if key not in self._prototype_cache:
            proto = geometry.build_mesh(prim, self.time, key[2], self.warnings, f"{self.source}: {path}", path,
                                        materials=self.materials.materials, subdiv_level=level)
            if proto is not None and auto is not None and proto.subdivision:
                proto = dataclasses.replace(proto, subdivision=f"{proto.subdivision} ({self.subdiv_view.describe()})")
            self._prototype_cache[key] = self._add_prototype(proto)
        return self._prototype_cache[key]

    def _ribbon_prototype(self, prim: Usd.Prim, path: str) -> tuple[int | None, str]:
        """(prototype index or None, "") of a BasisCurves' oriented ribbons, or (None, why not) for tubes."""
        key = ("ribbon", _source_path(prim))
        if key in self._prototype_cache:
            return self._prototype_cache[key], ""
        ribbon, why = points_curves.ribbon_mesh(prim, self.time, f"{self.source}: {path}",
                                                lambda reason: self._warn_once(reason, path))
        if ribbon is None:
            return None, why
        proto = None
        if len(ribbon.triangles):
            per_element = {int(e): self.materials.index_for_constant(prim, self.time, int(e))
                           for e in np.unique(ribbon.element)}
            proto = MeshPrototype(
                path=path, points=np.clip(ribbon.points, -FLOAT32_MAX, FLOAT32_MAX).astype(np.float32), triangles=ribbon.triangles.astype(np.int32),
                corner_normals=ribbon.corner_normals.astype(np.float32),
                triangle_materials=np.array([per_element[int(e)] for e in ribbon.element], np.int32),
                double_sided=True)  # a ribbon is a flat sheet: both sides are its surface
        else:
            self._warn_once("BasisCurves has nothing to draw (no points, or zero widths)", path)
        self._prototype_cache[key] = self._add_prototype(proto)
        return self._prototype_cache[key], ""

    def _tessellated_prototype(self, prim: Usd.Prim, path: str) -> int | None:
        params = geometry.tessellated_params(prim, self.time, f"{self.source}: {path}")
        material = self.materials.index_for_constant(prim, self.time)
        key = ("tess", _source_path(prim), params, material)
        if key not in self._prototype_cache:
            self._prototype_cache[key] = self._add_prototype(geometry.build_tessellated(params, material, path))
        if self._prototype_cache[key] is None:
            self._warn_once(f"{prim.GetTypeName()} of zero size has no surface (skipped)", path)
            return None
        self._tessellated.setdefault(path, None)
        return self._prototype_cache[key]

    def _add_prototype(self, proto: MeshPrototype | None) -> int | None:
        if proto is None:
            return None
        self.prototypes.append(proto)
        return len(self.prototypes) - 1

    # -- analytic shapes -------------------------------------------------

    def _add_shapes(self, prim: Usd.Prim, spec: geometry.AnalyticSpec, path: str, worlds: np.ndarray,
                    handles: np.ndarray, fallback: Usd.Prim | None) -> None:
        if spec.left_handed:
            self._warn_once(f"orientation leftHanded ignored on implicit {prim.GetTypeName()}", path)
        rows = self._shape_rows
        rows.matrix.append(worlds @ spec.axis_frame)
        rows.handle.append(handles)
        rows.semantic.append(np.full(len(worlds), self._semantic(prim, fallback), np.uint32))
        rows.prototype.append(np.full(len(worlds), len(self._shape_info), np.int64))  # index into _shape_info
        self._shape_info.append((int(spec.kind), spec.params, self.materials.index_for_constant(prim, self.time),
                                 spec.double_sided, path))

    def _add_shape_rows(self, prim: Usd.Prim, shapes: points_curves.ShapeRows, path: str, worlds: np.ndarray,
                        handles: np.ndarray, fallback: Usd.Prim | None) -> None:
        """Points / curves: K analytic shapes in the prim's frame, placed N times."""
        k = len(shapes.kind)
        if k == 0:
            self._warn_once(f"{prim.GetTypeName()} has nothing to draw (no points, or zero widths)", path)
            return
        double_sided = bool(UsdGeom.Gprim(prim).GetDoubleSidedAttr().Get(self.time))
        materials = {}
        base = len(self._shape_info)
        for kind, params, element in zip(shapes.kind, shapes.params, shapes.element):
            e = int(element)
            if e not in materials:
                materials[e] = self.materials.index_for_constant(prim, self.time, e)
            self._shape_info.append((int(kind), tuple(float(x) for x in params), materials[e], double_sided, path))
        n = len(worlds)
        matrix = (worlds[:, None] @ shapes.frame[None]).reshape(n * k, 4, 4)
        keep = drawable_transforms(matrix)  # a far point with a tiny width: its inverse leaves float32
        if not np.all(keep):
            self._warn_once(f"{prim.GetTypeName()} elements whose placement is beyond the float32 range (or of zero "
                            "size): not drawn", path)
        rows = self._shape_rows
        rows.matrix.append(matrix[keep])
        rows.handle.append(np.repeat(handles, k)[keep])
        rows.semantic.append(np.full(int(keep.sum()), self._semantic(prim, fallback), np.uint32))
        rows.prototype.append(np.tile(np.arange(base, base + k, dtype=np.int64), n)[keep])

    def _shapes(self, instance_ids: np.ndarray) -> AnalyticShapes:
        if not self._shape_info:
            return AnalyticShapes.empty()
        info = _cat(self._shape_rows.prototype, np.int64)
        kinds, params, materials, double_sided, paths = zip(*self._shape_info)
        return AnalyticShapes(
            kind=np.asarray(kinds, np.int32)[info],
            object_to_world=_cat(self._shape_rows.matrix, np.float64, (0, 4, 4)),
            params=np.asarray(params, np.float32)[info],
            material=np.asarray(materials, np.int32)[info],
            double_sided=np.asarray(double_sided, bool)[info],
            instance_id=instance_ids,
            semantic_id=_cat(self._shape_rows.semantic, np.uint32),
            path=tuple(paths[i] for i in info),
        )

    # -- helpers ---------------------------------------------------------

    def _semantic(self, prim: Usd.Prim, fallback: Usd.Prim | None) -> int:
        sid = self.semantics.id_for(prim)
        if sid == 0 and fallback is not None:
            sid = self.semantics.id_for(fallback)
        return int(sid)

    def _warn_once(self, reason: str, path: str) -> None:
        if (reason, path) not in self._warned:
            self._warned.add((reason, path))
            self.warnings.add(reason, path)


def _enclosing_instance(prim: Usd.Prim) -> tuple[str, int] | None:
    """Instance key of the outermost instanceable prim above an instance proxy, else None."""
    if not prim.IsInstanceProxy():
        return None
    p = prim
    while p.IsInstanceProxy():
        p = p.GetParent()
    return (str(p.GetPath()), -1)


def _source_path(prim: Usd.Prim) -> str:
    """What a prim's geometry is read from: the prim in the prototype for instance proxies."""
    return str(prim.GetPrimInPrototype().GetPath()) if prim.IsInstanceProxy() else str(prim.GetPath())


def _cat(parts: list, dtype, empty_shape: tuple = (0,)) -> np.ndarray:
    return np.concatenate(parts).astype(dtype, copy=False) if parts else np.zeros(empty_shape, dtype)
