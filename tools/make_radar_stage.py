#!/usr/bin/env python
"""Writes stages/radar_street.usda: a two-lane road for warp-rt radar (Z up, metres, 24 fps, 0..48).

A radar on a parked car's bumper (``/World/Radar``, 0.5 m up, looking down +X); an oncoming car
(10 m/s, metal paint) in the other lane, a lead car pulling away (5 m/s), a cyclist crossing at 8 m
(4 m/s; at t = 24 it is straight ahead and hides the lead car), a steel guardrail, a steel pole, a
steel triangular corner reflector (15 cm edges, boresight on the radar) at 20 m and a concrete wall at
110 m.  The road is asphalt with ``primvars:warp_rt:radarPermittivity = 3.18`` (an assumed dry-asphalt
value: ITU-R P.2040 has no asphalt; published mm-wave values lie around 2.5-3.5).  Usage:
``python tools/make_radar_stage.py`` from the repository root.
"""

from __future__ import annotations

import argparse

from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade

import harness

PATH = str(harness.STAGES / "radar_street.usda")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=PATH, help="the stage to write (default: stages/radar_street.usda)")
    write_stage(parser.parse_args(argv).out)
    return 0


def write_stage(path: str = PATH) -> None:
    st = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(st, "Z")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    st.SetTimeCodesPerSecond(24)
    st.SetStartTimeCode(0)
    st.SetEndTimeCode(48)
    world = UsdGeom.Xform.Define(st, "/World")
    st.SetDefaultPrim(world.GetPrim())
    st.GetRootLayer().documentation = (
        "warp-rt radar demo: a radar on a parked car's bumper (0.5 m up, looking down +X) on a two-lane road; an "
        "oncoming car (10 m/s), a lead car pulling away (5 m/s), a cyclist crossing at 8 m (4 m/s), a guardrail, a "
        "pole, a corner reflector and a concrete wall")

    def mat(name, color, metallic=0.0):
        m = UsdShade.Material.Define(st, f"/World/Looks/{name}")
        s = UsdShade.Shader.Define(st, f"/World/Looks/{name}/PreviewSurface")
        s.CreateIdAttr("UsdPreviewSurface")
        s.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color))
        s.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(metallic)
        s.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.5 if metallic else 1.0)
        m.CreateSurfaceOutput().ConnectToSource(s.ConnectableAPI(), "surface")
        return m

    asphalt, concrete = mat("Asphalt", (0.08, 0.08, 0.08)), mat("Concrete", (0.45, 0.45, 0.42))
    paint, steel = mat("CarPaint", (0.7, 0.1, 0.1), 1.0), mat("Steel", (0.6, 0.6, 0.62), 1.0)

    def bind(prim, m):
        UsdShade.MaterialBindingAPI.Apply(prim).Bind(m)

    road = UsdGeom.Mesh.Define(st, "/World/Road")
    road.CreatePointsAttr([(-20, -10, 0), (120, -10, 0), (120, 10, 0), (-20, 10, 0)])
    road.CreateFaceVertexCountsAttr([4])
    road.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    road.CreateSubdivisionSchemeAttr("none")
    road.CreateExtentAttr([(-20, -10, 0), (120, 10, 0)])
    bind(road.GetPrim(), asphalt)
    UsdGeom.PrimvarsAPI(road).CreatePrimvar("warp_rt:radarPermittivity", Sdf.ValueTypeNames.Float).Set(3.18)
    radar = UsdGeom.Xform.Define(st, "/World/Radar")
    radar.AddTranslateOp().Set(Gf.Vec3d(0, 0, 0.5))

    def box(path, size, samples, m):
        x = UsdGeom.Xform.Define(st, path)
        op = x.AddTranslateOp()
        for tc, v in samples.items():
            op.Set(Gf.Vec3d(*v), tc)
        c = UsdGeom.Cube.Define(st, path + "/Body")
        c.CreateSizeAttr(1.0)
        UsdGeom.Xformable(c).AddScaleOp().Set(Gf.Vec3f(*size))
        bind(c.GetPrim(), m)

    box("/World/OncomingCar", (4.5, 1.8, 1.4), {0: (60.0, -3.0, 0.7), 48: (40.0, -3.0, 0.7)}, paint)
    box("/World/LeadCar", (4.5, 1.8, 1.4), {0: (25.0, 0.0, 0.7), 48: (35.0, 0.0, 0.7)}, paint)
    box("/World/Guardrail", (60.0, 0.1, 0.3), {0: (40.0, 5.0, 0.65)}, steel)
    box("/World/Wall", (0.5, 30.0, 6.0), {0: (110.0, 0.0, 3.0)}, concrete)
    cyc = UsdGeom.Xform.Define(st, "/World/Cyclist")
    op = cyc.AddTranslateOp()
    op.Set(Gf.Vec3d(8.0, -4.0, 0.9), 0)
    op.Set(Gf.Vec3d(8.0, 4.0, 0.9), 48)
    cy = UsdGeom.Cylinder.Define(st, "/World/Cyclist/Body")
    cy.CreateRadiusAttr(0.3)
    cy.CreateHeightAttr(1.8)
    cy.CreateAxisAttr("Z")
    bind(cy.GetPrim(), steel)
    pole = UsdGeom.Cylinder.Define(st, "/World/Pole")
    pole.CreateRadiusAttr(0.1)
    pole.CreateHeightAttr(4.0)
    pole.CreateAxisAttr("Z")
    UsdGeom.Xformable(pole).AddTranslateOp().Set(Gf.Vec3d(6.0, -2.0, 2.0))
    bind(pole.GetPrim(), steel)
    cr = UsdGeom.Xform.Define(st, "/World/CornerReflector")
    cr.AddTranslateOp().Set(Gf.Vec3d(20.0, 2.5, 0.5))
    rot = Gf.Rotation(Gf.Vec3d(1, 1, 1).GetNormalized(), Gf.Vec3d(-1, 0, 0))  # boresight (1, 1, 1) -> -X
    cr.AddOrientOp().Set(Gf.Quatf(rot.GetQuat()))
    tri = UsdGeom.Mesh.Define(st, "/World/CornerReflector/Faces")
    a = 0.15
    tri.CreatePointsAttr([(0, 0, 0), (a, 0, 0), (0, a, 0), (0, 0, a)])
    tri.CreateFaceVertexCountsAttr([3, 3, 3])
    tri.CreateFaceVertexIndicesAttr([0, 1, 2, 0, 2, 3, 0, 3, 1])
    tri.CreateSubdivisionSchemeAttr("none")
    tri.CreateDoubleSidedAttr(True)
    tri.CreateExtentAttr([(0, 0, 0), (a, a, a)])
    bind(tri.GetPrim(), steel)
    st.GetRootLayer().Save()


if __name__ == "__main__":
    raise SystemExit(main())
