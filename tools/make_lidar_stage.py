#!/usr/bin/env python
"""Writes stages/lidar_demo.usda: a street corner for warp-rt lidar (Z up, metres, a moving lidar).

Usage::

    python tools/make_lidar_stage.py              # rewrite stages/lidar_demo.usda (the README screenshot comes from it)
    python tools/make_lidar_stage.py --out X.usda
"""

from __future__ import annotations

import argparse
import sys

import harness


def make_lidar_stage(path: str) -> None:
    """Write the demo stage to ``path`` (a new file)."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

    st = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(st, "Z"); UsdGeom.SetStageMetersPerUnit(st, 1.0)
    st.SetTimeCodesPerSecond(24); st.SetStartTimeCode(0); st.SetEndTimeCode(48)
    world = UsdGeom.Xform.Define(st, "/World"); st.SetDefaultPrim(world.GetPrim())
    def material(name, rgb):
        m = UsdShade.Material.Define(st, f"/World/Looks/{name}")
        s = UsdShade.Shader.Define(st, f"/World/Looks/{name}/PreviewSurface")
        s.CreateIdAttr("UsdPreviewSurface")
        s.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*rgb))
        s.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(1.0)
        m.CreateSurfaceOutput().ConnectToSource(s.ConnectableAPI(), "surface")
        return m
    asphalt, concrete, paint = material("Asphalt", (0.08, 0.08, 0.08)), material("Concrete", (0.45, 0.45, 0.42)), material("Paint", (0.7, 0.1, 0.1))
    def label(prim, text):
        prim.CreateAttribute("semantics:labels:class", Sdf.ValueTypeNames.TokenArray).Set([text])
    g = UsdGeom.Mesh.Define(st, "/World/Road")
    s = 60.0
    g.CreatePointsAttr([(-s, -s, 0), (s, -s, 0), (s, s, 0), (-s, s, 0)]); g.CreateFaceVertexCountsAttr([4])
    g.CreateFaceVertexIndicesAttr([0, 1, 2, 3]); g.CreateSubdivisionSchemeAttr("none")
    UsdShade.MaterialBindingAPI.Apply(g.GetPrim()).Bind(asphalt); label(g.GetPrim(), "road")
    for i, (x, y, w, l, h) in enumerate([(12, 8, 6, 10, 9), (-10, 12, 8, 6, 14), (14, -10, 5, 5, 6), (-12, -9, 10, 4, 4)]):
        c = UsdGeom.Cube.Define(st, f"/World/Building{i}")
        c.CreateSizeAttr(1.0)
        x_ = c.AddTranslateOp(); x_.Set(Gf.Vec3d(x, y, h / 2)); c.AddScaleOp().Set(Gf.Vec3f(w, l, h))
        UsdShade.MaterialBindingAPI.Apply(c.GetPrim()).Bind(concrete); label(c.GetPrim(), "building")
    for i, (x, y) in enumerate([(4, 3), (5, -3), (-4, 3.5), (-6, -2.5)]):
        p = UsdGeom.Cylinder.Define(st, f"/World/Pole{i}")
        p.CreateRadiusAttr(0.15); p.CreateHeightAttr(4.0); p.CreateAxisAttr("Z")
        p.AddTranslateOp().Set(Gf.Vec3d(x, y, 2.0))
        UsdShade.MaterialBindingAPI.Apply(p.GetPrim()).Bind(paint); label(p.GetPrim(), "pole")
        UsdGeom.PrimvarsAPI(p).CreatePrimvar("warp_rt:lidarReflectance", Sdf.ValueTypeNames.Float).Set(0.9)
    b = UsdGeom.Sphere.Define(st, "/World/Ball"); b.CreateRadiusAttr(0.6); b.AddTranslateOp().Set(Gf.Vec3d(2.5, -1.5, 0.6))
    UsdShade.MaterialBindingAPI.Apply(b.GetPrim()).Bind(paint); label(b.GetPrim(), "ball")
    car = UsdGeom.Xform.Define(st, "/World/Car")
    op = car.AddTranslateOp(); op.Set(Gf.Vec3d(-8, 0, 0), 0); op.Set(Gf.Vec3d(8, 0, 0), 48)  # 8 m/s along +X
    lidar = UsdGeom.Xform.Define(st, "/World/Car/Lidar"); lidar.AddTranslateOp().Set(Gf.Vec3d(0, 0, 1.9))
    sun = UsdLux.DistantLight.Define(st, "/World/Sun")  # for camera renders of the demo (a lidar needs no light)
    sun.CreateIntensityAttr(3.0); sun.CreateAngleAttr(0.53); sun.AddRotateXYZOp().Set(Gf.Vec3f(40, 0, 30))
    st.GetRootLayer().documentation = "warp-rt lidar demo: a car (8 m/s) with a roof lidar at a street corner"
    st.GetRootLayer().Save()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=str(harness.STAGES / "lidar_demo.usda"), help="output .usda")
    args = parser.parse_args(argv)
    make_lidar_stage(args.out)
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
