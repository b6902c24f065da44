"""Bad input to the robotics outputs (warp_rt.io: MCAP recordings, KITTI files): one line naming the path,
writer or camera, exit code 2 from the command line, no output file and no temporary left behind."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from datasets_helpers import HEIGHT, WIDTH, stage_text

from warp_rt import SettingsError
from warp_rt.cli import main

ROOT = Path(__file__).resolve().parents[2]
LIDAR = ["lidar", str(ROOT / "stages" / "lidar_demo.usda"), "--sensor", "/World/Car/Lidar", "--preset",
         "velodyne_vlp16"]


def refused(argv, capsys, needle: str) -> None:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if line.startswith("warp-rt: error:")]
    assert code == 2, err
    assert len(errors) == 1 and needle in errors[0], err
    assert "Traceback" not in err


@pytest.mark.parametrize("name", ["scan.mcap", "scan.bin", "scan.ply"])
def test_lidar_output_in_a_missing_folder(tmp_path, capsys, name):
    out = tmp_path / "nope" / name
    refused([*LIDAR, "-o", out], capsys, f"-o {out}: folder")
    assert list(tmp_path.iterdir()) == []


def test_lidar_unknown_suffix_lists_the_formats(tmp_path, capsys):
    refused([*LIDAR, "-o", tmp_path / "scan.pcd"], capsys, "must end in .ply, .bin, .mcap")
    assert list(tmp_path.iterdir()) == []


def test_render_mcap_refusals(tmp_path, capsys):
    stage = tmp_path / "s.usda"
    stage.write_text(stage_text())
    base = ["render", stage, "--width", "8", "--height", "6", "--spp", "1", "--integrator", "raycast"]
    refused([*base, "-o", tmp_path / "missing" / "f.mcap"], capsys, "f.mcap: folder")
    refused([*base, "-o", tmp_path / "f.mcapx"], capsys, "must end in .exr, .mcap")
    refused([*base, "--tile", "2", "-o", tmp_path / "f.mcap"], capsys, "--tile and --keep-partial write EXR")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.usda"]


def test_recorder_bad_paths(tmp_path):
    from warp_rt.io import McapRecorder

    with pytest.raises(SettingsError, match=r"x\.bag: a ROS 2 recording must end in \.mcap"):
        McapRecorder(tmp_path / "x.bag")
    with pytest.raises(SettingsError, match="does not exist") as err:
        McapRecorder(tmp_path / "missing" / "x.mcap")
    assert "\n" not in str(err.value)
    (tmp_path / "dir.mcap").mkdir()
    with pytest.raises(SettingsError, match="is a directory"):
        McapRecorder(tmp_path / "dir.mcap")


def test_recorder_bad_arrays_name_themselves(tmp_path):
    """A wrong image or pose is one SettingsError; the recording is then discarded by the with block."""
    from warp_rt.io import McapRecorder

    with pytest.raises(SettingsError, match=r"image: expected \[H, W, 3\] uint8"):
        with McapRecorder(tmp_path / "a.mcap") as rec:
            rec.add_capture(np.zeros((4, 4, 3), np.float64), 0.0, "/Cam")
    with pytest.raises(SettingsError, match="pose of Lidar: needs a finite 4x4"):
        with McapRecorder(tmp_path / "a.mcap") as rec:
            rec.add_scan(np.zeros(3, [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]), 0.0, "/Lidar",
                         np.full((4, 4), np.nan))
    assert list(tmp_path.iterdir()) == []


def test_kitti_writer_refuses_a_fisheye_camera(tmp_path):
    """KITTI needs rectified pinhole images: the item fails with one line naming the camera and its lens."""
    from warp_rt.datasets import job_from_dict, render_item

    text = stage_text().replace(
        "float focalLength = 35.0", 'float focalLength = 35.0\n        token omni:lensdistortion:model = "opencvFisheye"\n'
        "        float omni:lensdistortion:opencvFisheye:fx = 20\n        float omni:lensdistortion:opencvFisheye:fy = 20\n"
        "        float omni:lensdistortion:opencvFisheye:cx = 15.5\n        float omni:lensdistortion:opencvFisheye:cy = 11.5\n"
        f"        int2 omni:lensdistortion:opencvFisheye:imageSize = ({WIDTH}, {HEIGHT})", 1)
    stage = tmp_path / "s.usda"
    stage.write_text(text)
    job = job_from_dict({"stages": [str(stage)], "cameras": ["/World/Camera"],
                         "render": {"width": WIDTH, "height": HEIGHT, "integrator": "raycast"},
                         "output": {"writers": ["kitti"], "preview_items": 0}}, source="test", base_dir=str(tmp_path))
    with pytest.raises(SettingsError, match="kitti writer: camera /World/Camera is not an undistorted pinhole "
                                            r"\(opencvFisheye\)") as err:
        render_item(job, 0, str(tmp_path / "out"))
    assert "\n" not in str(err.value)


@pytest.mark.subprocess
def test_signal_mid_sequence_leaves_no_recording(tmp_path):
    """SIGINT while `render --time 0:500 -o seq.mcap` renders its second frame (the first one already in
    the open recording): exit 130 with one line, and neither seq.mcap nor a temporary is left."""
    import os
    import re
    import signal
    import subprocess
    import sys

    from stability.test_interruption import _Lines

    stage = tmp_path / "s.usda"
    stage.write_text(stage_text().replace('double3 xformOp:translate = (-1.5, 0.0, 0.0)',
                                          'double3 xformOp:translate.timeSamples = {0: (-1.5, 0, 0), 500: (1.5, 0, 0)}'))
    out = tmp_path / "seq.mcap"
    cmd = [sys.executable, "-m", "warp_rt.cli", "render", str(stage), "--width", "48", "--height", "32",
           "--integrator", "path", "--spp", "64", "--time", "0:500", "--log-progress", "-o", str(out)]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                            env=dict(os.environ, PYTHONPATH=str(ROOT)))
    reader = _Lines(proc.stderr)
    try:
        last = -1
        while True:
            line = reader.line()
            assert line is not None, "the sequence ended before its second frame"
            m = re.match(r"warp-rt: progress: (\d+) of", line)
            if m is None:
                continue
            if int(m.group(1)) < last:  # a new frame's render began: frame 0 is in the recording
                break
            last = int(m.group(1))
        proc.send_signal(signal.SIGINT)
        rest = [x for x in reader.rest() if not x.startswith("warp-rt: progress:")]
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, rest
    assert len(rest) == 1 and rest[0].startswith("warp-rt: interrupted"), rest
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.usda"]  # no recording, no temporary
