"""Bad dataset job files: one line ``warp-rt: error: ...`` naming the key, stage or camera,
exit code 2, before anything renders (no manifest, no item file)."""

from __future__ import annotations

import pytest
from datasets_helpers import JOB_TOML, write_job

from warp_rt.cli import main

CASES = {
    "unknown top key": (JOB_TOML + "\nframes = 3\n", "unknown key 'frames'"),
    "unknown render key": (JOB_TOML.replace("width = 32", "widht = 32"), "widht"),
    "unknown output key": (JOB_TOML.replace("preview_items = 4", "preview = 4"), "output.'preview'"),
    "missing stage": (JOB_TOML.replace('"b.usda"', '"missing.usda"'), "missing.usda: no such file"),
    "missing camera": (JOB_TOML.replace('"/World/Side"', '"/World/Nope"'), "camera /World/Nope: no such camera"),
    "missing randomized prim": (JOB_TOML.replace('prims = ["/World/Crate"]', 'prims = ["/World/Gone"]'),
                                "prim /World/Gone: no such prim"),
    "light randomizer on a cube": (JOB_TOML.replace('prims = ["/World/Light"]', 'prims = ["/World/Box"]'),
                                   "not a UsdLux light"),
    "unknown writer": (JOB_TOML.replace('"basic", "coco"', '"basic", "kitty"'), "unknown writer 'kitty'"),
    "bad range": (JOB_TOML.replace("intensity = [20, 80]", "intensity = [80, 20]"), "intensity must be [lo, hi]"),
    "unknown randomizer key": (JOB_TOML.replace("translate = 0.3", "translation = 0.3"), "unknown key 'translation'"),
    "no camera at all": (JOB_TOML.replace('cameras = ["/World/Camera", "/World/Side"]', "cameras = []"),
                         "no [camera.orbit]"),
    "invalid toml": ("stages = [", "invalid TOML"),
    "lidar sensor missing": (JOB_TOML + '\n[lidar]\nsensor = "/World/NoLidar"\npreset = "velodyne_vlp16"\n',
                             "lidar.sensor /World/NoLidar: no such prim"),
    "lidar unknown preset": (JOB_TOML + '\n[lidar]\nsensor = "/World/Box"\npreset = "hdl64"\n',
                             "unknown preset"),
    "lidar unknown key": (JOB_TOML + '\n[lidar]\nsensor = "/World/Box"\nchannels = 3\n', "lidar.'channels'"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_job_is_refused_before_rendering(name, tmp_path, capsys):
    text, needle = CASES[name]
    job = write_job(str(tmp_path), text)
    out = tmp_path / "out"
    code = main(["dataset", job, "--out", str(out)])
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if line.startswith("warp-rt: error:")]
    assert code == 2, err
    assert len(errors) == 1 and needle in errors[0], err
    assert "Traceback" not in err
    assert not out.exists()


def test_existing_manifest_needs_resume(tmp_path, capsys):
    job = write_job(str(tmp_path))
    out = tmp_path / "out"
    out.mkdir()
    (out / "manifest.jsonl").write_text('{"index": 0, "status": "done", "files": {}}\n')
    assert main(["dataset", job, "--out", str(out)]) == 2
    assert "use --resume" in capsys.readouterr().err


def test_failing_item_is_retried_then_recorded_and_the_job_goes_on(tmp_path, capsys):
    import json

    write_job(str(tmp_path))
    (tmp_path / "empty.usda").write_text(  # opens and has the camera, but nothing to render
        '#usda 1.0\ndef Xform "World" {\n def Camera "Camera" {\n }\n}\n')
    job = tmp_path / "job.toml"
    job.write_text('''stages = ["a.usda", "empty.usda"]
cameras = ["/World/Camera"]
[render]
width = 16
height = 12
[output]
writers = ["basic"]
''')
    out = tmp_path / "out"
    code = main(["dataset", str(job), "--out", str(out), "--workers", "1", "--retries", "1"])
    assert code == 1
    assert "1 failed" in capsys.readouterr().out
    lines = [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]
    assert [r["status"] for r in lines] == ["done", "failed"]
    assert "empty.usda" in lines[1]["error"] and "no renderable geometry" in lines[1]["error"]
    assert "\n" not in lines[1]["error"] and lines[1]["timing"]["attempts"] == 2
    assert (out / "rgb_0000.png").is_file() and not (out / "rgb_0001.png").exists()
