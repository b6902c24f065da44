"""Skinned meshes (UsdSkel) posed at the render time code.

UsdSkel's skinning query does the work (linear blend or dual quaternion skinning, as
the binding says): for every skinning target under a ``SkelRoot``,
``UsdSkelSkinningQuery.ComputeSkinnedPoints`` with the skeleton's skinning
transforms at the time gives the points in skeleton space; they are taken into the
mesh's own frame (skeleton local-to-world, then the mesh's world-to-local) and
written as the default value of ``points`` on the stage's **session layer** (never
on a file: ``UsdSkelBakeSkinning`` would save layers), where they are stronger than
any opinion of the stage's layers.  The importer then reads the posed points like
any other.  Authored normals of a skinned mesh are blocked on the session layer
(they are not skinned here: the mesh is drawn faceted), and blend shapes are not
applied: both are warned once per mesh.
"""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel

from ..core.scene import WarningLog


def pose_skinned_meshes(stage: Usd.Stage, time: Usd.TimeCode, warnings: WarningLog) -> int:
    """Write the posed points of every skinned mesh at ``time`` on the session layer; returns how many."""
    roots = [p for p in stage.Traverse(Usd.TraverseInstanceProxies()) if p.IsA(UsdSkel.Root)]
    if not roots:
        return 0
    cache = UsdSkel.Cache()
    xf = UsdGeom.XformCache(time)
    posed = 0
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        for root_prim in roots:
            root = UsdSkel.Root(root_prim)
            cache.Populate(root, Usd.PrimDefaultPredicate)
            for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate):
                skel = binding.GetSkeleton()
                query = cache.GetSkelQuery(skel)
                xforms = query.ComputeSkinningTransforms(time) if query else None
                if xforms is None:
                    warnings.add("skeleton has no valid skinning transforms: meshes drawn unposed", str(skel.GetPath()))
                    continue
                skel_to_world = np.array(xf.GetLocalToWorldTransform(skel.GetPrim()), np.float64)
                for target in binding.GetSkinningTargets():
                    prim = target.GetPrim()
                    path = str(prim.GetPath())
                    if not prim.IsA(UsdGeom.PointBased) or prim.IsInstanceProxy():
                        warnings.add("skinned prim that is not a plain PointBased gprim drawn unposed", path)
                        continue
                    if target.HasBlendShapes():
                        warnings.add("UsdSkel blend shapes not applied (skinning only)", path)
                    attr = UsdGeom.PointBased(prim).GetPointsAttr()
                    points = attr.Get(time)
                    if points is None or not target.ComputeSkinnedPoints(xforms, points, time):
                        warnings.add("skinning failed (UsdSkel could not skin the points): drawn unposed", path)
                        continue
                    p = np.asarray(points, np.float64).reshape(-1, 3)
                    mesh_to_world = np.array(xf.GetLocalToWorldTransform(prim), np.float64)
                    m = skel_to_world @ np.linalg.inv(mesh_to_world)  # row-vector convention (Gf)
                    local = p @ m[:3, :3] + m[3, :3]
                    attr.Set(local.astype(np.float32))  # session layer, default value: strongest opinion
                    _block_normals(prim, warnings, path)
                    posed += 1
    return posed


def _block_normals(prim: Usd.Prim, warnings: WarningLog, path: str) -> None:
    """Authored normals are not skinned: block them on the session layer (faceted shading)."""
    blocked = False
    for name in ("primvars:normals", "normals"):
        attr = prim.GetAttribute(name)
        if attr and attr.HasAuthoredValue():
            attr.Set(Sdf.ValueBlock())
            blocked = True
    if blocked:
        warnings.add("normals of a skinned mesh are not skinned (drawn faceted)", path)
