"""Small USD stages for the radar tests: conductor plates, dihedrals, trihedrals, spheres (pxr)."""

from __future__ import annotations

import math

from pxr import Gf, Sdf, Usd, UsdGeom


def new_stage(path, fps: float = 24.0) -> Usd.Stage:
    st = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(st, "Z")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    st.SetTimeCodesPerSecond(fps)
    UsdGeom.Xform.Define(st, "/World")
    return st


def conductor(prim, eps: float = math.inf) -> None:
    """Author primvars:warp_rt:radarPermittivity (inf: a perfect conductor)."""
    UsdGeom.PrimvarsAPI(prim).CreatePrimvar("warp_rt:radarPermittivity", Sdf.ValueTypeNames.Float).Set(eps)


def mesh(st, path: str, points, faces, eps: float | None = math.inf) -> UsdGeom.Mesh:
    m = UsdGeom.Mesh.Define(st, path)
    m.CreatePointsAttr([Gf.Vec3f(*p) for p in points])
    m.CreateFaceVertexCountsAttr([len(f) for f in faces])
    m.CreateFaceVertexIndicesAttr([i for f in faces for i in f])
    m.CreateSubdivisionSchemeAttr("none")
    m.CreateDoubleSidedAttr(True)
    if eps is not None:
        conductor(m.GetPrim(), eps)
    return m


def plate(st, path: str = "/World/Plate", a: float = 0.2, x: float = 0.0, eps: float | None = math.inf):
    """An a x a square in the plane X = x, centred on the X axis (normal +-X)."""
    h = 0.5 * a
    return mesh(st, path, [(x, -h, -h), (x, h, -h), (x, h, h), (x, -h, h)], [(0, 1, 2, 3)], eps)


def dihedral(st, path: str = "/World/Dihedral", a: float = 0.1, b: float = 0.2, x: float = 0.0):
    """A 90-degree dihedral: seam along Z at (x, 0) (length b), faces of width a opening toward -X."""
    s = a / math.sqrt(2.0)
    h = 0.5 * b
    pts = [(x, 0, -h), (x, 0, h), (x - s, s, h), (x - s, s, -h), (x - s, -s, h), (x - s, -s, -h)]
    return mesh(st, path, pts, [(0, 1, 2, 3), (0, 5, 4, 1)])


def trihedral(st, path: str = "/World/Trihedral", a: float = 0.1, corner=(0.0, 0.0, 0.0)):
    """A triangular trihedral: the corner at ``corner``, edges of length a along +X, +Y, +Z (boresight
    along (1, 1, 1))."""
    cx, cy, cz = corner
    pts = [(cx, cy, cz), (cx + a, cy, cz), (cx, cy + a, cz), (cx, cy, cz + a)]
    return mesh(st, path, pts, [(0, 1, 2), (0, 2, 3), (0, 3, 1)])


def sphere(st, path: str = "/World/Sphere", r: float = 0.1, center=(0.0, 0.0, 0.0)):
    s = UsdGeom.Sphere.Define(st, path)
    s.CreateRadiusAttr(r)
    UsdGeom.Xformable(s).AddTranslateOp().Set(Gf.Vec3d(*center))
    conductor(s.GetPrim())
    return s


def xform(st, path: str, translate=(0.0, 0.0, 0.0), samples: dict | None = None, rotate_z: float | None = None):
    """An Xform; ``samples`` {time code: (x, y, z)} animates its translation."""
    x = UsdGeom.Xform.Define(st, path)
    op = x.AddTranslateOp()
    if samples:
        for tc, v in samples.items():
            op.Set(Gf.Vec3d(*v), tc)
    else:
        op.Set(Gf.Vec3d(*translate))
    if rotate_z is not None:
        x.AddRotateZOp().Set(rotate_z)
    return x
