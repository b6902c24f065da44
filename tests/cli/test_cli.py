"""The warp-rt command end to end: stages, real assets, EXR round trip, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from conftest import ASSET_STAGES, ASSETS, STAGES, require_asset

from warp_rt.cli import main


def read_exr(path: Path) -> dict[str, np.ndarray]:
    """Every channel of an EXR, read with OpenImageIO (independent of the writer)."""
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    spec = inp.spec()
    pixels = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
    inp.close()
    names = list(spec.channelnames)
    return {name: pixels[..., i] for i, name in enumerate(names)}


def run(args: list[str], capsys) -> tuple[int, str, str]:
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("stage", ["cornell_box.usda", "primitives.usda", "instancing.usda"])
def test_render_example_stages(stage, tmp_path, capsys):
    out = tmp_path / "out.exr"
    png = tmp_path / "out.png"
    code, stdout, err = run([
        "render", str(STAGES / stage), "-o", str(out), "--png", str(png), "--width", "48", "--height", "36",
    ], capsys)
    assert code == 0, err
    ch = read_exr(out)
    expected = {"R", "G", "B", "A", "distance_to_image_plane.Z", "distance_to_camera.Z", "normals.X", "normals.Y",
                "normals.Z", "albedo.R", "albedo.G", "albedo.B", "position.X", "position.Y", "position.Z",
                "instance_id.I", "semantic_id.I"}
    assert set(ch) == expected
    for name in ("R", "G", "B", "normals.X", "albedo.R", "position.X"):
        assert np.all(np.isfinite(ch[name])), name
    hit = ch["instance_id.I"] > 0
    assert hit.mean() > 0.3
    assert np.all(np.isfinite(ch["distance_to_camera.Z"][hit]))
    assert np.all(np.isinf(ch["distance_to_camera.Z"][~hit]))
    n = np.stack([ch["normals.X"], ch["normals.Y"], ch["normals.Z"]], -1)[hit]
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-4)
    assert png.exists()
    sidecar = json.loads((tmp_path / "out.instance_id.json").read_text())
    ids = set(np.unique(ch["instance_id.I"]).astype(int)) - {0}
    assert ids <= {int(k) for k in sidecar}
    assert all(v["prim"].startswith("/") for v in sidecar.values())


def test_uint_ids_exact_through_exr(tmp_path, capsys):
    out = tmp_path / "i.exr"
    code, _, err = run(["render", str(STAGES / "instancing.usda"), "-o", str(out), "--width", "40", "--height", "30",
                        "--aov", "instance_id,semantic_id"], capsys)
    assert code == 0, err
    inp = oiio.ImageInput.open(str(out))
    spec = inp.spec()
    names = list(spec.channelnames)
    i = names.index("instance_id.I")
    assert spec.channelformat(i) == oiio.TypeDesc(oiio.UINT)
    ids = inp.read_image(0, 0, i, i + 1, oiio.UINT)[..., 0]
    inp.close()
    assert len(np.unique(ids)) > 20  # many distinct instances of the PointInstancer are seen
    labels = json.loads((tmp_path / "i.semantic_id.json").read_text())
    assert set(labels.values()) >= {"torus", "ball"} or len(labels) >= 2


def test_threads_do_not_change_the_image(tmp_path, capsys):
    outs = []
    for threads in (1, 2):
        out = tmp_path / f"t{threads}.exr"
        code, _, err = run(["render", str(STAGES / "primitives.usda"), "-o", str(out), "--width", "40", "--height",
                            "30", "--spp", "3", "--threads", str(threads), "--float"], capsys)
        assert code == 0, err
        outs.append(read_exr(out))
    for name in outs[0]:
        np.testing.assert_array_equal(outs[0][name], outs[1][name])


@pytest.mark.parametrize("asset", ASSET_STAGES)
def test_real_assets_render(asset, tmp_path, capsys):
    path = ASSETS / asset
    require_asset(path)
    out = tmp_path / "a.exr"
    code, _, err = run(["render", str(path), "-o", str(out), "--width", "32", "--height", "24", "--float"], capsys)
    assert code == 0, err
    ch = read_exr(out)
    for name in ("R", "G", "B", "A"):
        assert np.all(np.isfinite(ch[name])), name
    assert "Traceback" not in err


def test_info_reports(capsys):
    code, out, _ = run(["info", str(STAGES / "primitives.usda")], capsys)
    assert code == 0
    assert "metersPerUnit: 1" in out and "upAxis: Y" in out
    assert "/World/Camera" in out
    assert "analytic shapes:" in out and "sphere" in out


# --- bad input: one line, exit 2, no traceback, no output file -----------------------


def _bad(args, capsys, tmp_path, needle):
    out = tmp_path / "bad.exr"
    code, _, err = run(["render", *args, "-o", str(out)], capsys)
    assert code == 2
    lines = [line for line in err.strip().splitlines() if line.startswith("warp-rt: error")]
    assert len(lines) == 1, err
    assert needle in lines[0]
    assert "Traceback" not in err
    assert not out.exists()
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind


def test_missing_file(capsys, tmp_path):
    _bad([str(tmp_path / "nope.usda")], capsys, tmp_path, "nope.usda")


def test_corrupt_file(capsys, tmp_path):
    bad = tmp_path / "garbage.usda"
    bad.write_text("#usda 1.0\n(\n def Xform \"x\" {{{{ \n")
    _bad([str(bad)], capsys, tmp_path, "garbage.usda")


def test_truncated_usdc(capsys, tmp_path):
    from pxr import Usd, UsdGeom

    good = tmp_path / "good.usdc"
    stage = Usd.Stage.CreateNew(str(good))
    UsdGeom.Sphere.Define(stage, "/s")
    stage.Save()
    data = good.read_bytes()
    cut = tmp_path / "cut.usdc"
    cut.write_bytes(data[: len(data) // 2])
    _bad([str(cut)], capsys, tmp_path, "cut.usdc")


def test_no_geometry(capsys, tmp_path):
    empty = tmp_path / "empty.usda"
    empty.write_text('#usda 1.0\ndef Xform "World" {}\n')
    _bad([str(empty)], capsys, tmp_path, "no renderable geometry")


@pytest.mark.parametrize(
    "option, value, needle",
    [("--width", "0", "--width"), ("--height", "-5", "--height"), ("--spp", "0", "--spp"),
     ("--max-depth", "0", "--max-depth"), ("--aov", "depth", "--aov"), ("--camera", "/Nope", "/Nope"),
     ("--integrator", "magic", "--integrator"), ("--threads", "0", "--threads")],
)
def test_bad_options(option, value, needle, capsys, tmp_path):
    _bad([str(STAGES / "primitives.usda"), option, value], capsys, tmp_path, needle)


def test_unknown_option_is_one_line(capsys, tmp_path):
    code, _, err = run(["render", str(STAGES / "primitives.usda"), "-o", str(tmp_path / "x.exr"), "--bogus"], capsys)
    assert code == 2 and "--bogus" in err and "Traceback" not in err


def test_nan_points(capsys, tmp_path):
    bad = tmp_path / "nan.usda"
    bad.write_text(
        '#usda 1.0\ndef Mesh "m" {\n int[] faceVertexCounts = [3]\n int[] faceVertexIndices = [0, 1, 2]\n'
        ' point3f[] points = [(0, 0, 0), (1, nan, 0), (0, 1, 0)]\n uniform token subdivisionScheme = "none"\n}\n'
    )
    _bad([str(bad)], capsys, tmp_path, "/m")


def test_negative_radius(capsys, tmp_path):
    bad = tmp_path / "neg.usda"
    bad.write_text('#usda 1.0\ndef Sphere "ball" {\n double radius = -1\n}\n')
    _bad([str(bad)], capsys, tmp_path, "/ball")


@pytest.mark.subprocess
def test_console_script_exit_code(tmp_path):
    """The installed entry point: a user mistake exits 2 with one line and no traceback."""
    proc = subprocess.run([sys.executable, "-m", "warp_rt.cli", "render", str(tmp_path / "none.usda"), "-o",
                           str(tmp_path / "o.exr")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "none.usda" in proc.stderr
