"""Cost-study knobs of the physical camera (issue 13 item 8): samples for a converged motion blur, sensor
noise on/off; rows appear with positive, finite figures and the effect they measure shows."""

from __future__ import annotations

import math
import shlex

import pytest

pytest.importorskip("pxr")
pytest.importorskip("flip_evaluator")

from tests.rendering.motion.test_motion import make_stage  # noqa: E402
from warp_rt import load_stage  # noqa: E402


@pytest.fixture(scope="module")
def moving(tmp_path_factory):
    path = make_stage(tmp_path_factory.mktemp("cost") / "m.usda", translate_keys={0.0: (-2.0, 0, 0), 1.0: (2.0, 0, 0)})
    return load_stage(path, time=0.0)


@pytest.fixture(scope="module")
def table(moving):
    from warp_rt.cost.study import study

    return study(moving, width=24, height=16, knobs={"motion_blur": (1, 4), "sensor_noise": ("sony_imx174",)},
                 repeats=1, progress=False, ref_spp=32, base_spp=4)


def test_01_knobs_apply_only_where_they_mean_something(moving, tmp_path):
    from warp_rt.cost.knobs import sweep_points

    points = sweep_points(moving, None, 16)
    mb = [p for p in points if p.knob == "motion_blur spp"]
    assert [p.value for p in mb] == ["sharp 16", "1", "4", "16", "64", "256"]
    assert mb[0].settings["motion_blur"] is False and [p.baseline for p in mb].count(True) == 1
    sensor = [p for p in points if p.knob == "sensor_noise"]
    assert [p.settings["sensor_noise"] for p in sensor] == [False, True] and sensor[0].baseline
    static = load_stage(make_stage(tmp_path / "s.usda"), time=0.0)  # nothing moves: no motion-blur knob
    assert not [p for p in sweep_points(static, None, 16) if p.knob == "motion_blur spp"]


@pytest.mark.slow  # two path kernels (timed and static) compiled cold: ~100 s on a loaded 2-core CPU
def test_02_rows_have_positive_finite_figures(table):
    rows = [r for r in table.rows if r.knob in ("motion_blur spp", "sensor_noise")]
    assert [(r.knob, r.value) for r in rows] == [
        ("motion_blur spp", "sharp 4"), ("motion_blur spp", "1"), ("motion_blur spp", "4"),
        ("sensor_noise", "sony_imx174 off"), ("sensor_noise", "sony_imx174 on")]
    for r in rows:
        for name in ("wall_s", "wall_min_s", "compile_s", "rmse", "rel_rmse", "flip"):
            v = getattr(r, name)
            assert v is not None and math.isfinite(v) and v > 0.0, (r.knob, r.value, name, v)


@pytest.mark.slow
def test_03_figures_show_the_effect(table):
    by = {(r.knob, r.value): r for r in table.rows}
    # the sharp frame is wrong where the square moves; blurred samples converge towards the reference
    assert by[("motion_blur spp", "sharp 4")].rmse > 1.5 * by[("motion_blur spp", "4")].rmse
    assert by[("motion_blur spp", "1")].rmse > by[("motion_blur spp", "4")].rmse
    # sensor noise adds to the render's own error in the ISP image
    assert by[("sensor_noise", "sony_imx174 on")].rmse > by[("sensor_noise", "sony_imx174 off")].rmse


@pytest.mark.slow
def test_04_rows_are_warp_rt_commands(table):
    from warp_rt.cli.commands import build_parser
    from warp_rt.cost.advisor import advise, command_line

    by = {(r.knob, r.value): r for r in table.rows}
    args = build_parser().parse_args(shlex.split(command_line("s.usda", by[("motion_blur spp", "sharp 4")]
                                                              .settings))[1:])
    assert args.motion_blur is False
    args = build_parser().parse_args(shlex.split(command_line("s.usda", by[("sensor_noise", "sony_imx174 off")]
                                                              .settings))[1:])
    assert args.sensor == "sony_imx174" and args.no_noise
    advice = advise(table, time_budget=1e9)  # sensor rows (another reference) are never advised
    assert advice is not None and advice.row.settings.get("sensor") is None
