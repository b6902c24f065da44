"""tools/ on one harness (tools/harness.py): every script imports and answers --help, the harness's
timing, pairing, reports and stage builders, and three of the cheapest benchmarks run end to end with --quick.

No timing thresholds here (speed belongs in tools/): the timing tests drive a fake clock.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from paths import TOOLS

sys.path.insert(0, str(TOOLS))

import harness

SCRIPTS = sorted(p.stem for p in TOOLS.glob("*.py"))  # every script; the harness is the package tools/harness/


# ---------------------------------------------------------------------------
# (a) every tool imports without running, and answers --help
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["harness", *SCRIPTS])
def test_every_tool_imports_without_running(name):
    module = importlib.import_module(name)
    assert module.__doc__, f"tools/{name}.py has no docstring (its --help text)"
    if name != "harness":
        assert callable(getattr(module, "main", None)), f"tools/{name}.py has no main()"
        assert "sys.path.insert" not in Path(module.__file__).read_text(), f"tools/{name}.py edits sys.path"


@pytest.mark.subprocess
def test_every_tool_answers_help():
    """``python tools/X.py --help`` exits 0 for every script (fresh processes, started together), and every
    benchmark's help lists the harness's common options."""
    procs = {name: subprocess.Popen([sys.executable, str(TOOLS / f"{name}.py"), "--help"], stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True, cwd=TOOLS.parent)
             for name in SCRIPTS}
    failed = {}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        if proc.returncode != 0 or "usage:" not in out:
            failed[name] = (proc.returncode, err.strip().splitlines()[-1:] if err.strip() else out[:200])
        elif name.startswith("bench_") or name == "cost_examples":
            missing = [o for o in ("--repeats", "--quick", "--json") if o not in out]
            if missing:
                failed[name] = f"no {missing} in --help"
    assert not failed, failed


# ---------------------------------------------------------------------------
# (b) the harness
# ---------------------------------------------------------------------------


class FakeClock:
    """A clock that only moves when the work says so: ``work(seconds)`` advances it."""

    def __init__(self) -> None:
        self.now = 100.0
        self.calls: list[str] = []

    def __call__(self) -> float:
        return self.now

    def work(self, name: str, seconds: float):
        def run():
            self.calls.append(name)
            self.now += seconds
            return len(self.calls)
        return run


def test_time_it_median_min_and_warmup_on_a_fake_clock():
    clock = FakeClock()
    durations = iter([50.0, 3.0, 1.0, 2.0, 7.0])  # the first is the warm-up (a compile): not timed
    calls = []

    def fn():
        calls.append(1)
        clock.now += next(durations)
        return len(calls)

    t = harness.time_it(fn, repeats=4, warmup=1, clock=clock)
    assert t.times == [3.0, 1.0, 2.0, 7.0]
    assert t.min == 1.0 and t.median == 2.5
    assert t.result == 5 and len(calls) == 5  # the last call's result; 1 warm-up + 4 timed
    work = clock.work("x", 0.5)
    assert harness.time_it(work, repeats=3, warmup=0, clock=clock).times == [0.5] * 3
    assert clock.calls == ["x"] * 3 and work() == 4


def test_interleaved_runs_a_b_a_b_and_times_each_alone():
    clock = FakeClock()
    t = harness.interleaved({"A": clock.work("A", 1.0), "B": clock.work("B", 10.0)}, repeats=3, warmup=1, clock=clock)
    assert clock.calls == ["A", "B"] + ["A", "B"] * 3
    assert t["A"].times == [1.0] * 3 and t["B"].times == [10.0] * 3
    assert t["B"].result == 8  # the 8th call overall was B's last
    assert len(t["A"].wall_times) == 3  # the wall clock is recorded beside the chosen one


def test_interleaved_sync_is_inside_the_timing():
    clock = FakeClock()
    t = harness.interleaved({"A": clock.work("A", 1.0)}, repeats=2, warmup=0, clock=clock,
                            sync=lambda: setattr(clock, "now", clock.now + 0.25))
    assert t["A"].times == [1.25, 1.25]


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="no CPU affinity on this platform")
def test_pinning_to_one_cpu_and_back():
    before = os.sched_getaffinity(0)
    cpu = min(before)
    seen = []
    harness.interleaved({"A": lambda: seen.append(os.sched_getaffinity(0))}, repeats=2, warmup=0, pin={cpu})
    assert seen == [{cpu}] * 2
    assert os.sched_getaffinity(0) == before
    assert harness.parse_cpus("0,2-4") == {0, 2, 3, 4}


def test_report_prints_medians_and_ratios_against_the_peer():
    report = harness.Report("title", peer="base")
    report.add("base", harness.Timing([2.0, 3.0, 1.0]))  # median 2, min 1
    report.add("slow", harness.Timing([4.0, 6.0, 5.0]), note="x")  # median 5, min 4
    lines = report.lines()
    assert lines[0] == "title"
    base_line = next(line for line in lines if line.startswith("base"))
    slow_line = next(line for line in lines if line.startswith("slow"))
    assert "2.0000 s" in base_line and "1.0000 s" in base_line and "1.00x / 1.00x" in base_line
    assert "5.0000 s" in slow_line and "4.0000 s" in slow_line and "2.50x / 4.00x" in slow_line
    assert slow_line.rstrip().endswith("x")  # the extra column
    d = report.as_dict()["rows"]["slow"]
    assert d["ratio_median"] == 2.5 and d["ratio_min"] == 4.0 and d["note"] == "x"
    fast = harness.Report("speedups", kind="speedup", unit="ms")
    fast.add("a", 0.004)
    fast.add("b", 0.002)
    assert fast.peer == "a" and fast.ratio("b") == 2.0
    assert "2.0000 ms" in fast.lines()[-1] and "2.00x / 2.00x" in fast.lines()[-1]
    with pytest.raises(ValueError, match="ratio kind"):
        harness.ratio(1.0, 2.0, "faster")


def test_load_line_and_machine():
    line = harness.load_line()
    words = line.split()
    assert words[:2] == ["load", "average"] and words[-1] == "CPUs"
    assert [float(w.rstrip(",")) for w in words[2:5]] == pytest.approx(list(os.getloadavg()), abs=0.5)
    assert int(words[5]) == harness.cpu_count() >= 1
    assert harness.machine()["cpus"] == harness.cpu_count()


def test_common_options_quick_and_json(tmp_path, capsys):
    parser = harness.arg_parser("Title line.\n\nMore text.", repeats=7, repeat_aliases=("--reps",))
    parser.add_argument("--width", type=int, default=640)
    assert parser.description == "Title line."
    args = parser.parse_args([])
    assert (args.repeats, args.quick, args.json) == (7, False, None)
    assert parser.parse_args(["--reps", "4"]).repeats == 4
    with pytest.raises(SystemExit) as err:
        parser.parse_args(["--repeats", "0"])
    assert err.value.code == 2
    quick = harness.apply_quick(parser.parse_args(["--quick", "--json", str(tmp_path / "r.json")]), width=16)
    assert (quick.repeats, quick.width) == (1, 16)
    assert harness.apply_quick(parser.parse_args([]), width=16).width == 640  # not quick: untouched
    assert parser.parse_args(["--quick", "--repeats", "3"]).repeats == 3  # an explicit --repeats wins
    assert harness.finish(quick, {"rows": {"a": harness.Timing([1.0, 3.0])}}) == 0
    data = json.loads((tmp_path / "r.json").read_text())
    assert data["rows"]["a"] == {"min_s": 1.0, "median_s": 2.0, "times_s": [1.0, 3.0]}
    assert data["machine"]["cpus"] == harness.cpu_count()
    assert f"wrote {tmp_path / 'r.json'}" in capsys.readouterr().out


def test_paths_and_tests_module():
    assert (harness.ROOT / "warp_rt" / "__init__.py").is_file()
    assert (harness.STAGES / "cornell_box.usda").is_file()
    assert sys.path[0] == str(harness.ROOT) or str(harness.ROOT) in sys.path
    import warp_rt

    assert Path(warp_rt.__file__).resolve().parent == harness.ROOT / "warp_rt"  # this checkout's warp_rt
    bridge = harness.tests_module("mitsuba_bridge")
    assert callable(bridge.mitsuba_scene_dict)
    env = harness.child_env(Path("/x"), EXTRA="1")
    assert env["PYTHONPATH"].split(os.pathsep)[0] == "/x" and env["EXTRA"] == "1"
    folder = harness.scratch("test_tools")
    assert folder.is_dir() and folder.name.startswith("test_tools_")
    folder.rmdir()


@pytest.mark.parametrize("target", [100, 10_000, 60_000])
def test_bumpy_sphere_is_closed_outward_and_near_its_size(target):
    points, tris = harness.bumpy_sphere(target)
    n = max(3, round((1 + math.sqrt(1 + target)) / 2))
    assert len(tris) == 4 * n * (n - 1) and abs(len(tris) - target) <= 0.05 * target + 24
    assert points.dtype == np.float32 and tris.dtype == np.int32 and tris.min() == 0 and tris.max() == len(points) - 1
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    _, uses = np.unique(edges, axis=0, return_counts=True)
    assert (uses == 2).all()  # closed: every edge shared by exactly two triangles
    p = points[tris].astype(np.float64)
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (np.einsum("ij,ij->i", normal, p.mean(1)) > 0).all()  # wound outward
    r = np.linalg.norm(points, axis=1)
    assert r.min() >= 1 - harness.BUMP_AMPLITUDE - 1e-6 and r.max() <= 1 + harness.BUMP_AMPLITUDE + 1e-6


def test_pinhole_rays_match_the_field_of_view():
    o, d = harness.pinhole_rays(5, 3, eye_distance=3.0, vertical_fov_deg=30.0)
    assert o.shape == d.shape == (15, 3) and np.allclose(o, [0, 0, 3])
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-6)
    assert np.allclose(d[7], [0, 0, -1])  # the centre pixel of a 5 x 3 image
    # the top-left pixel centre: (-(5/3) tan15 * 4/5, tan15 * 2/3, -1) normalised
    t = math.tan(math.radians(15))
    expect = np.array([-(5 / 3) * t * 4 / 5, t * 2 / 3, -1.0])
    assert np.allclose(d[0], expect / np.linalg.norm(expect), atol=1e-6)


def test_sphere_lights_and_grid_placements():
    lights = harness.sphere_lights(10, 200.0, height=(0.5, 3.0), seed=4)
    assert len(lights) == 10 and sum(light.radiance[0] for light in lights) == pytest.approx(200.0)
    pos = np.array([light.object_to_world[:3, 3] for light in lights])
    assert (np.abs(pos[:, [0, 2]]) <= 4).all() and ((pos[:, 1] >= 0.5) & (pos[:, 1] <= 3.0)).all()
    # a fixed height draws x, z exactly as one rng.uniform(-4, 4, 2) per light (bench_scaling's scenes unchanged)
    rng = np.random.default_rng(1)
    old = [rng.uniform(-4, 4, 2) for _ in range(6)]
    new = harness.sphere_lights(6, 10.0, height=2.0, seed=1)
    for (x, z), light in zip(old, new):
        assert np.allclose(light.object_to_world[:3, 3], [x, 2.0, z])
    placements, side = harness.grid_placements(10, 2.5)
    assert side == 4 and len(placements) == 10
    assert np.allclose(placements[9][1][:3, 3], [2.5, 5.0, 0.0])


def test_instances_scene_renders_what_pinhole_rays_trace():
    """The shared builders agree: a raycast render of the bumpy sphere seen by pinhole_camera has the depth
    that warp_rt's ray-cast API finds along pinhole_rays (the bench_raycast comparison, small)."""
    import warp_rt
    from warp_rt.rendering.raycast_api import cast_rays

    w, h = 24, 16
    points, tris = harness.bumpy_sphere(2_000)
    camera = harness.pinhole_camera((0, 0, 3.0), (0, 0, 0), 30.0, w / h, (1e-3, 1e6))
    scene = harness.instances_scene([harness.mesh_prototype("/S", points, tris)], [(0, np.eye(4))],
                                    cameras=[camera], render_resolution=(w, h))
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=w, height=h, spp=1, integrator="raycast",
                                                        aovs=("distance_to_camera",)))
    o, d = harness.pinhole_rays(w, h, 3.0, 30.0)
    t = np.asarray(cast_rays(points, tris, o, d)["t"], np.float64)
    depth = np.asarray(film.aovs["distance_to_camera"], np.float64).reshape(-1)
    hit = np.isfinite(t)
    assert hit.mean() > 0.5 and (np.isfinite(depth) & (depth < 1e9) == hit).mean() > 0.98
    assert np.allclose(depth[hit], t[hit], rtol=1e-4)


# ---------------------------------------------------------------------------
# (c) the cheapest benchmarks, end to end (--quick: tiny sizes, one repeat)
# ---------------------------------------------------------------------------


def run_bench(name: str, tmp_path: Path, *args: str) -> dict:
    out = tmp_path / f"{name}.json"
    proc = subprocess.run([sys.executable, str(TOOLS / f"{name}.py"), "--quick", "--json", str(out), *args],
                          check=False, capture_output=True, text=True, timeout=300, cwd=TOOLS.parent)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "load average" in proc.stdout
    return json.loads(out.read_text())


@pytest.mark.subprocess
@pytest.mark.slow
def test_bench_watertight_quick(tmp_path):
    data = run_bench("bench_watertight", tmp_path)
    assert data["lost"]["padded"] == 0 and data["lost"]["scene"] == 0  # the padded BVH loses no edge ray
    assert set(data["trace"]) == {"plain", "padded", "scene", "pad x 16"}
    assert all(len(t["times_s"]) == 1 for t in data["trace"].values())  # --quick: one repeat


@pytest.mark.subprocess
@pytest.mark.slow
def test_bench_light_scaling_quick(tmp_path):
    data = run_bench("bench_light_scaling", tmp_path)
    rows = data["rows"]
    assert list(rows) == ["1 lights", "10 lights"] and data["peer"] == "1 lights"
    assert rows["1 lights"]["ratio_median"] == 1.0
    assert rows["10 lights"]["ratio_median"] == pytest.approx(rows["10 lights"]["median_s"] / rows["1 lights"]["median_s"])


@pytest.mark.subprocess
@pytest.mark.slow
def test_bench_raycast_quick(tmp_path):
    pytest.importorskip("embreex")
    data = run_bench("bench_raycast", tmp_path, "--skip-render")
    assert [r["engine"] for r in data["rows"]] == ["embree (embreex)", "warp_rt cast_rays"]
    note = next(n for n in data["notes"] if n.startswith("cast_rays vs embree"))
    agree = float(note.split("agree on ")[1].split("%")[0])
    assert agree > 99.0  # the same rays hit the same sphere in both engines
