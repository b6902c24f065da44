"""The cost study (warp_rt.cost), its advisor and outputs, and tessellate_analytic.

One small USD stage written here (an analytic sphere, cylinder and plane, Lambert
materials, a large SphereLight and a constant DomeLight: a bounded integrand, so
path-tracing noise behaves as textbook Monte Carlo) is studied once per module at
16 x 12 pixels; every test reads that table or renders the stage again.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math
import shlex
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("flip_evaluator")
pytest.importorskip("matplotlib")

import warp_rt
from warp_rt import RenderSettings
from warp_rt.cost import advise, command_line, metrics, study, write_outputs
from warp_rt.cost.table import COLUMNS, CostTable
from warp_rt.output.exr import write_exr
from warp_rt.rendering.features import compute_features
from warp_rt.core.scene import ShapeKind
from warp_rt.geometry.implicit_shapes import cylinder_mesh, sagitta, sphere_mesh, tessellate_analytic

#: Study size [px]: 192 pixels average enough pixel noises for a stable RMSE.
WIDTH, HEIGHT = 16, 12
#: Reference samples: its noise adds (1024 / 16384) = 6 % to the squared error of the
#: 1024-spp point, which tilts the fitted slope by < 0.01.
REF_SPP = 16384
#: Monte Carlo rate of the RMSE in samples per pixel, and the allowed deviation of the
#: fitted slope (its spread over seeds on this stage is about +-0.04).
MC_SLOPE, SLOPE_TOL = -0.5, 0.1


def _lambert(stage, name: str, color):
    from pxr import Sdf, UsdShade

    mat = UsdShade.Material.Define(stage, f"/World/Looks/{name}")
    sh = UsdShade.Shader.Define(stage, f"/World/Looks/{name}/PreviewSurface")
    sh.CreateIdAttr("UsdPreviewSurface")
    sh.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(color)
    sh.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
    sh.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set((0.0, 0.0, 0.0))
    sh.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(1.0)
    mat.CreateSurfaceOutput().ConnectToSource(sh.ConnectableAPI(), "surface")
    return mat


def write_stage(path: str) -> str:
    """Sphere, Y-axis cylinder and Y-axis plane floor, SphereLight + DomeLight, one camera."""
    from pxr import Gf, Usd, UsdGeom, UsdLux, UsdShade

    stage = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    floor = UsdGeom.Plane.Define(stage, "/World/Floor")
    floor.CreateAxisAttr("Y")
    floor.CreateWidthAttr(8.0)
    floor.CreateLengthAttr(8.0)
    ball = UsdGeom.Sphere.Define(stage, "/World/Ball")
    ball.CreateRadiusAttr(0.5)
    ball.AddTranslateOp().Set(Gf.Vec3d(-0.6, 0.5, 0.0))
    can = UsdGeom.Cylinder.Define(stage, "/World/Can")
    can.CreateAxisAttr("Y")
    can.CreateRadiusAttr(0.35)
    can.CreateHeightAttr(0.8)
    can.AddTranslateOp().Set(Gf.Vec3d(0.7, 0.4, 0.2))
    for prim, (name, color) in zip((floor, ball, can), (("Floor", (0.6, 0.6, 0.6)), ("Red", (0.7, 0.3, 0.2)),
                                                         ("Blue", (0.2, 0.4, 0.7)))):
        UsdShade.MaterialBindingAPI.Apply(prim.GetPrim()).Bind(_lambert(stage, name, color))
    sun = UsdLux.SphereLight.Define(stage, "/World/Sun")
    sun.CreateRadiusAttr(0.8)
    sun.CreateIntensityAttr(6.0)
    sun.AddTranslateOp().Set(Gf.Vec3d(1.5, 3.0, 1.5))
    dome = UsdLux.DomeLight.Define(stage, "/World/Sky")
    dome.CreateColorAttr(Gf.Vec3f(0.4, 0.45, 0.5))
    cam = UsdGeom.Camera.Define(stage, "/World/Camera")
    cam.CreateVerticalApertureAttr(15.2908)
    eye, target = Gf.Vec3d(0.0, 1.6, 4.0), Gf.Vec3d(0.0, 0.4, 0.0)
    view = Gf.Matrix4d().SetLookAt(eye, target, Gf.Vec3d(0.0, 1.0, 0.0))
    cam.AddTransformOp().Set(view.GetInverse())
    stage.GetRootLayer().Save()
    return path


@pytest.fixture(scope="module")
def stage_path(tmp_path_factory) -> str:
    return write_stage(str(tmp_path_factory.mktemp("cost") / "shapes.usda"))


@pytest.fixture(scope="module")
def scene(stage_path):
    return warp_rt.load_stage(stage_path)


@pytest.fixture(scope="module")
def table(scene) -> CostTable:
    knobs = {"spp": (4, 16, 64, 256, 1024), "fresnel": None, "tessellation": (0, 1, 2, 3)}
    return study(scene, width=WIDTH, height=HEIGHT, ref_spp=REF_SPP, knobs=knobs, repeats=2, progress=False)


def test_stage_is_what_the_tests_assume(scene):
    kinds = sorted(int(k) for k in scene.shapes.kind)
    assert kinds == sorted([ShapeKind.SPHERE, ShapeKind.CYLINDER, ShapeKind.PLANE])
    assert all(m.opacity == 1.0 for m in scene.materials)  # no dielectric: Fresnel cannot matter


def test_path_error_falls_at_the_monte_carlo_rate(table):
    """log-log slope of rel RMSE against spp, independent sampler, 16..1024 spp: -1/2."""
    rows = [r for r in table.knob("spp x sampler") if r.value.endswith("independent") and 16 <= r.spp <= 1024]
    assert [r.spp for r in rows] == [16, 64, 256, 1024]
    spp = np.array([r.spp for r in rows], float)
    err = np.array([r.rel_rmse for r in rows])
    assert np.all(np.diff(err) < 0.0)
    slope = np.polyfit(np.log(spp), np.log(err), 1)[0]
    print("Monte Carlo slope", slope, err)
    assert abs(slope - MC_SLOPE) < SLOPE_TOL, (slope, err)
    rmse_slope = np.polyfit(np.log(spp), np.log([r.rmse for r in rows]), 1)[0]
    assert abs(rmse_slope - MC_SLOPE) < SLOPE_TOL
    # the reference's own noise is far below the smallest error measured
    assert table.reference["rel_error"] < 0.5 * err[-1]


def test_rows_record_their_timing_and_settings(table):
    """Every row's timing is a measurement (no timing threshold here: speed belongs in tools/) and its
    settings render what the row says.  This replaced an assertion that 1024 spp took > 4x the time
    of 64 spp, which failed by 0.5% with a second test process on the two cores."""
    import math

    from warp_rt import RenderSettings

    rows = [r for r in table.knob("spp x sampler") if r.value.endswith("independent")]
    assert [r.spp for r in rows] == sorted(r.spp for r in rows) and len(rows) >= 4
    for r in rows:
        assert math.isfinite(r.wall_s) and 0.0 < r.wall_min_s <= r.wall_s and r.repeats >= 1
        assert RenderSettings(**r.settings).spp == r.spp
        assert f"{r.spp} " in r.value


def test_fresnel_mode_changes_nothing_without_a_dielectric(table, scene):
    exact, schlick = table.find("fresnel", "exact path"), table.find("fresnel", "schlick path")
    assert schlick.settings.get("fresnel") == "schlick"
    for metric in ("rmse", "rel_rmse", "flip", "depth_rmse", "normal_err_deg"):
        assert getattr(exact, metric) == getattr(schlick, metric), metric
    assert schlick.same_kernel_as_base
    wx, ws = table.find("fresnel", "exact whitted"), table.find("fresnel", "schlick whitted")
    assert (wx.rmse, wx.rel_rmse, wx.flip) == (ws.rmse, ws.rel_rmse, ws.flip)
    # ... while with glass the same knob selects other kernel code (the study would then see it)
    glass = scene.replace(materials=scene.materials[:-1] + (dataclasses.replace(scene.materials[-1], opacity=0.2),))
    base = RenderSettings(integrator="path")
    assert compute_features(glass, base) != compute_features(glass, base.replace(fresnel="schlick"))
    assert compute_features(scene, base) == compute_features(scene, base.replace(fresnel="schlick"))


def test_advisor_choice_meets_its_target_when_rendered_again(table, tmp_path, monkeypatch):
    """The advised command line, run through the CLI to an EXR, meets the target against the reference."""
    from warp_rt.cli import commands as cli
    from warp_rt.output.exr import read_exr

    target = 1.5 * table.find("spp x sampler", "64 sobol").rel_rmse
    advice = advise(table, target_error=target)
    assert advice is not None and advice.row.rel_rmse <= target
    distinct = [(table.rows[i], wall) for i, wall in table.distinct() if table.rows[i].cli]
    assert len(distinct) < len(table)  # twins (same image under several knobs) count once
    assert all(wall >= advice.wall_s for r, wall in distinct if r.rel_rmse <= target)  # the cheapest
    out = tmp_path / "advised.exr"
    argv = shlex.split(advice.command)[1:]
    argv[argv.index("-o") + 1] = str(out)
    assert cli.main(argv + ["--float", "--aov", "none"]) == 0
    ch = read_exr(out)
    beauty = np.stack([ch[c] for c in "RGB"], axis=-1)
    error = metrics.rel_rmse(beauty, table.reference_beauty)
    assert error <= target
    assert error == pytest.approx(advice.row.rel_rmse, rel=1e-5)  # same seed, same image

    budget = table.find("spp x sampler", "256 sobol").wall_s * 1.01
    best = advise(table, time_budget=budget)
    assert best.wall_s <= budget
    from warp_rt.cost.advisor import ERROR_TIE

    within = [(r, wall) for r, wall in distinct if wall <= budget]
    assert all(r.rel_rmse * (1.0 + ERROR_TIE) >= best.row.rel_rmse for r, _ in within)  # the most accurate
    assert all(wall >= best.wall_s for r, wall in within if r.rel_rmse <= best.row.rel_rmse)  # ... and cheapest
    assert advise(table, target_error=1e-9) is None


def test_command_line_round_trips_through_the_parser():
    from warp_rt.cli.commands import build_parser

    settings = {"width": 32, "height": 24, "integrator": "path", "spp": 64, "sampler": "independent",
                "russian_roulette": False, "min_weight": 0.01, "shadows": False, "camera": "/World/Cam era"}
    args = build_parser().parse_args(shlex.split(command_line("my stage.usda", settings))[1:])
    assert (args.stage, args.width, args.height, args.integrator, args.spp) == ("my stage.usda", 32, 24, "path", 64)
    assert (args.sampler, args.no_russian_roulette, args.min_weight, args.no_shadows) == ("independent", True,
                                                                                          0.01, True)
    assert args.camera == "/World/Cam era" and not args.no_reflection


def test_outputs_are_written_and_well_formed(table, scene, tmp_path):
    from PIL import Image

    from warp_rt.cost.equal_time import equal_time_renders

    seconds, renders = equal_time_renders(table, scene)
    assert {r.label for r in renders} >= {"path sobol", "path independent"}
    written = write_outputs(table, tmp_path / "out", equal_time=(seconds, renders),
                            advice=[advise(table, time_budget=seconds)])
    with open(written["csv"], newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(table) and tuple(rows[0]) == COLUMNS
    for got, row in zip(rows, table.rows):
        assert (got["knob"], got["value"]) == (row.knob, row.value)
        assert float(got["wall_s"]) == row.wall_s and float(got["rel_rmse"]) == row.rel_rmse
        assert json.loads(got["settings"]) == row.settings
    for kind in ("plot", "strip"):
        with Image.open(written[kind]) as im:
            im.verify()
        with Image.open(written[kind]) as im:
            assert im.format == "PNG" and im.width > 200 and im.height > 100
    data = json.loads(Path(written["json"]).read_text())
    assert [r for r in data["rows"]] == [r.as_dict() for r in table.rows]
    assert data["width"] == WIDTH and data["height"] == HEIGHT and data["reference"]["spp"] == REF_SPP
    assert len(data["equal_time"]["renders"]) == len(renders) and data["advice"][0]["command"].startswith("warp-rt")
    md = Path(written["markdown"]).read_text().splitlines()
    assert sum(1 for line in md if line.startswith("| ") and "knob" not in line) == len(table)


def test_tessellation_rows_converge_in_depth_and_normals(table):
    rows = [table.find("tessellation", f"level {lv}") for lv in range(4)]
    analytic = table.find("tessellation", "analytic")
    assert analytic.depth_rmse == 0.0 and analytic.normal_err_deg == 0.0
    depth = [r.depth_rmse for r in rows]
    normal = [r.normal_err_deg for r in rows]
    assert all(b < a for a, b in itertools.pairwise(depth)), depth
    assert all(b < a for a, b in itertools.pairwise(normal)), normal
    assert not rows[0].cli and analytic.cli


def test_tessellate_analytic_converges_to_the_analytic_depth(scene):
    """Raycast depth of the tessellated stage approaches the analytic one ~4x per level (sagitta ~ 1/n^2)."""
    s = RenderSettings(width=48, height=36, aovs=("distance_to_camera", "instance_id", "semantic_id"))
    ref = warp_rt.render(scene, s)
    d_ref = ref.aovs["distance_to_camera"]
    errors = []
    for level in range(5):
        tess = tessellate_analytic(scene, level)
        assert len(tess.shapes) == 0 and len(tess.prototypes) == len(scene.prototypes) + len(scene.shapes)
        film = warp_rt.render(tess, s)
        d = film.aovs["distance_to_camera"]
        both = np.isfinite(d) & np.isfinite(d_ref)
        gap = np.abs(d[both] - d_ref[both])
        errors.append(float(np.median(gap) + np.mean(gap)))  # interior (median) and silhouettes (mean)
        if level == 4:
            same = np.mean(film.aovs["instance_id"] == ref.aovs["instance_id"])
            assert same > 0.97  # ids kept
            assert np.mean(film.aovs["semantic_id"] == ref.aovs["semantic_id"]) > 0.97
    ratios = [a / b for a, b in itertools.pairwise(errors)]
    print("tessellation depth errors", errors)
    assert all(r > 2.0 for r in ratios), (errors, ratios)
    assert errors[-1] < 2.0 * sagitta(0.5, 4) + 1e-4


@pytest.mark.parametrize("level", [0, 2])
def test_tessellated_meshes_are_inscribed_outward_and_smooth(level):
    r, h = 0.7, 1.3
    for points, tris, normals, radial in (
        (*sphere_mesh(r, level), lambda p: p / np.linalg.norm(p, axis=-1, keepdims=True)),
        (*cylinder_mesh(r, h, level), None),
    ):
        p = points[tris]
        ng = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        centroid = p.mean(axis=1)
        assert np.all(np.einsum("ij,ij->i", ng, centroid) > 0.0)  # CCW seen from outside (convex, about the origin)
        assert np.allclose(np.linalg.norm(normals, axis=-1), 1.0)
        if radial is not None:
            assert np.allclose(np.linalg.norm(points, axis=1), r)
            assert np.allclose(normals, radial(p))
            # closed: every edge is shared by exactly two triangles
            edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
            _, counts = np.unique(edges, axis=0, return_counts=True)
            assert np.all(counts == 2)
            area = 0.5 * np.linalg.norm(ng, axis=1).sum()
            assert area < 4.0 * math.pi * r * r
        else:
            side = np.abs(normals[..., 2]) < 0.5
            rho = np.linalg.norm(p[..., :2], axis=-1)
            assert np.allclose(rho[side], r) and np.allclose(normals[side][:, :2], (p[..., :2] / r)[side])
            assert np.allclose(np.abs(p[..., 2][~side]), 0.5 * h)


def test_tessellation_level_is_checked(scene):
    with pytest.raises(warp_rt.SettingsError, match="tessellation level"):
        tessellate_analytic(scene, -1)


def test_metrics_known_answers():
    ref = np.zeros((2, 2, 4), np.float32)
    ref[..., :3] = 0.5
    test = ref.copy()
    test[0, 0, :3] = 1.0
    assert metrics.rmse(test, ref) == pytest.approx(math.sqrt(0.25 / 4))
    assert metrics.rel_rmse(test, ref) == pytest.approx(math.sqrt(0.25 / 4) / 0.5)
    assert metrics.rmse(ref, ref) == 0.0 and metrics.flip(ref, ref) == 0.0
    d_ref = np.array([[1.0, 2.0], [np.inf, 4.0]])
    d = np.array([[1.5, 2.0], [3.0, 4.0]])
    n = np.zeros((2, 2, 3))
    n[..., 2] = 1.0
    tilted = n.copy()
    tilted[0, 0] = (0.0, math.sin(math.radians(30)), math.cos(math.radians(30)))
    g = metrics.geometry_errors(d, d_ref, tilted, n)
    assert g["coverage_err"] == 0.25
    assert g["depth_rmse"] == pytest.approx(math.sqrt(0.25 / 3))
    assert g["normal_err_deg"] == pytest.approx(10.0)


def test_unknown_knob_and_bad_reference_size_are_user_errors(scene, tmp_path):
    with pytest.raises(warp_rt.SettingsError, match="unknown cost knob 'bogus'"):
        study(scene, width=4, height=4, knobs=["bogus"], progress=False)
    film = warp_rt.render(scene, RenderSettings(width=6, height=4, aovs=()))
    write_exr(film, str(tmp_path / "ref.exr"))
    with pytest.raises(warp_rt.SettingsError, match="is 6x4"):
        study(scene, width=8, reference=str(tmp_path / "ref.exr"), knobs=["fresnel"], progress=False)


def test_budget_skips_what_would_overrun(scene):
    table = study(scene, width=WIDTH, height=HEIGHT, budget=2.0, knobs={"spp": (1, 65536)}, repeats=1,
                  progress=False)
    skipped = {s["value"] for s in table.skipped}
    assert {"65536 sobol", "65536 independent"} <= skipped  # ~12M samples: far more than the budget
    assert {r.value for r in table.rows} == {"1 sobol", "1 independent"}
    assert table.reference["spp"] <= 1024


def test_cost_command_end_to_end_with_a_reference_exr(stage_path, tmp_path, capsys):
    from warp_rt.cli import commands as cli

    ref = tmp_path / "ref.exr"
    assert cli.main(["render", stage_path, "-o", str(ref), "--width", "16", "--height", "12", "--integrator", "path",
                     "--spp", "256", "--seed", "99", "--float", "--aov", "distance_to_camera,normals"]) == 0
    out = tmp_path / "study"
    code = cli.main(["cost", stage_path, "--out", str(out), "--reference", str(ref), "--knob", "spp", "--knob",
                     "tessellation", "--target-error", "0.5", "--time-budget", "1", "--repeats", "1"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "--target-error 0.5: cheapest settings" in printed and "warp-rt render" in printed
    for name in ("table.csv", "table.md", "error_vs_time.png", "equal_time.png", "results.json"):
        assert (out / name).stat().st_size > 0
    data = json.loads((out / "results.json").read_text())
    assert data["reference"]["source"] == str(ref) and (data["width"], data["height"]) == (16, 12)
    rows = {r["value"]: r for r in data["rows"]}
    assert rows["analytic"]["depth_rmse"] == 0.0 and rows["level 0"]["depth_rmse"] > rows["level 3"]["depth_rmse"]
    assert len(data["advice"]) == 2


def test_missing_optional_package_names_the_install():
    with pytest.raises(warp_rt.WarpRtError, match=r"pip install 'warp_rt\[cost\]'"):
        metrics.require("no_such_module_for_warp_rt")
