"""A small stage for the live-scene tests (pxr), written with any prim's transform authored as a 4x4 matrix."""

from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

#: Prims the tests move, with their load-time local-to-world (USD row convention).
BODY_AT = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [4.0, 0.0, 0.5, 1]])
BALL_AT = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [6.0, 2.0, 1.0, 1]])


def _mesh(st, path, points, counts, indices, color):
    m = UsdGeom.Mesh.Define(st, path)
    m.CreatePointsAttr([Gf.Vec3f(*p) for p in points])
    m.CreateFaceVertexCountsAttr(counts)
    m.CreateFaceVertexIndicesAttr(indices)
    m.CreateSubdivisionSchemeAttr("none")
    mat = UsdShade.Material.Define(st, path + "Look")
    sh = UsdShade.Shader.Define(st, path + "Look/S")
    sh.CreateIdAttr("UsdPreviewSurface")
    sh.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color))
    sh.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.6)
    mat.CreateSurfaceOutput().ConnectToSource(sh.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(m.GetPrim()).Bind(mat)
    return m


def _cube(half):
    h = half
    pts = [(-h, -h, -h), (h, -h, -h), (h, h, -h), (-h, h, -h), (-h, -h, h), (h, -h, h), (h, h, h), (-h, h, h)]
    idx = [0, 3, 2, 1, 4, 5, 6, 7, 0, 1, 5, 4, 2, 3, 7, 6, 1, 2, 6, 5, 0, 4, 7, 3]
    return pts, [4] * 6, idx


def _place(prim, m):
    xf = UsdGeom.Xformable(prim)
    xf.ClearXformOpOrder()
    xf.AddTransformOp().Set(Gf.Matrix4d(*np.asarray(m, np.float64).reshape(-1).tolist()))


def write_stage(path, body=BODY_AT, ball=BALL_AT, emissive_body: bool = False) -> str:
    """Ground, a body Xform holding a box mesh and a child cube, an analytic sphere, a camera, a lidar, a sun."""
    st = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(st, "Z")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    UsdGeom.Xform.Define(st, "/World")
    s = 30.0
    _mesh(st, "/World/Ground", [(-s, -s, 0), (s, -s, 0), (s, s, 0), (-s, s, 0)], [4], [0, 1, 2, 3], (0.5, 0.5, 0.5))
    b = UsdGeom.Xform.Define(st, "/World/Body")
    _place(b.GetPrim(), body)
    _mesh(st, "/World/Body/Box", *_cube(0.5), (0.8, 0.2, 0.1))
    top = _mesh(st, "/World/Body/Top", *_cube(0.25), (0.1, 0.7, 0.2))
    UsdGeom.Xformable(top).AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, 0.75))
    if emissive_body:
        sh = UsdShade.Shader.Get(st, "/World/Body/TopLook/S")
        sh.CreateInput("emissiveColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(4.0, 4.0, 3.0))
    ball_prim = UsdGeom.Sphere.Define(st, "/World/Ball")
    ball_prim.CreateRadiusAttr(0.6)
    _place(ball_prim.GetPrim(), ball)
    cam = UsdGeom.Camera.Define(st, "/World/Camera")
    cam.CreateFocalLengthAttr(18.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 1000.0))
    # at (-4, 0, 2) looking along +X (camera -Z), Z up
    _place(cam.GetPrim(), np.array([[0, -1, 0, 0], [0, 0, 1, 0], [-1, 0, 0, 0], [-4.0, 0.0, 2.0, 1]]))
    lid = UsdGeom.Xform.Define(st, "/World/Lidar")
    lid.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, 1.2))
    sun = UsdLux.DistantLight.Define(st, "/World/Sun")
    sun.CreateIntensityAttr(3.0)
    UsdGeom.Xformable(sun).AddRotateXYZOp().Set(Gf.Vec3f(30.0, 20.0, 0.0))
    st.GetRootLayer().Save()
    return str(path)


def translation(x: float, y: float, z: float, yaw_deg: float = 0.0, scale: float = 1.0) -> np.ndarray:
    """A USD row-convention 4x4: scale, yaw about Z, then translate."""
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    m = np.eye(4)
    m[:3, :3] = scale * np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
    m[3, :3] = (x, y, z)
    return m
