"""Issue 19, memory and tiles: oversized renders are refused before allocating; --tile renders equal untiled ones;
long-running use keeps its memory bounded.
"""

from __future__ import annotations

import gc
import time
import weakref
from pathlib import Path

import numpy as np
import pytest
from scene_builders import SPHERE, camera, make_scene, point_light, translate

import warp_rt
from warp_rt.rendering import device_scene, resources
from warp_rt.cli import main
from warp_rt.core.errors import ResourceError
from warp_rt.output.exr import read_exr, read_exr_header
from warp_rt.rendering.resources import GIB, MemoryEstimate, check_estimate, image_estimate
from warp_rt.core.settings import AOV_NAMES

from .helpers import WHITE

ROOT = Path(__file__).resolve().parents[2]
STAGE = str(ROOT / "stages" / "cornell_box.usda")
#: The issue's bound on the time to refuse an oversized render [s] (measured: a few ms after the stage is loaded).
REFUSE_WITHIN_S = 1.0


# --- refusing what cannot fit ----------------------------------------------------------------

def test_oversized_render_is_a_resource_error_on_the_api():
    scene = warp_rt.load_stage(STAGE)
    start = time.perf_counter()
    with pytest.raises(ResourceError) as info:
        warp_rt.render(scene, warp_rt.RenderSettings(width=100000, height=100000))
    assert time.perf_counter() - start < REFUSE_WITHIN_S
    assert isinstance(info.value, warp_rt.WarpRtError) and isinstance(info.value, MemoryError)
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith("--width 100000 --height 100000: the image buffers need ")
    # 1e10 pixels x (beauty 16 + the default AOVs 52 + the shell's squared-luminance sums 4 bytes) on the
    # device, the Film on the host, plus the host's beauty sums / n copy (16 bytes)
    per_pixel = 16 + 4 + 4 + 12 + 12 + 12 + 4 + 4 + 4
    need = 1e10 * (2 * per_pixel + 16) / GIB
    assert f"need {need:.0f} GiB, " in text and "GiB available" in text
    assert scene not in device_scene._DEVICE_SCENES  # refused before the device scene was built


def test_oversized_render_is_refused_on_the_command_line(tmp_path, capfd):
    out = tmp_path / "big.exr"
    start = time.perf_counter()
    code = main(["render", STAGE, "-o", str(out), "--width", "100000", "--height", "100000"])
    elapsed = time.perf_counter() - start
    err = capfd.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("warp-rt: error: --width 100000 --height 100000: the image buffers")
    assert "Traceback" not in err[0]
    assert list(tmp_path.iterdir()) == []
    assert elapsed < REFUSE_WITHIN_S + 2.0  # includes loading the stage (pxr); the refusal itself is the above


def test_image_estimate_closed_form():
    """Device film = beauty vec4 + each AOV's buffer + the shell's squared-luminance sums (the variance
    buffer, always); host = one Film-sized copy + the sums / n copy (every integrator renders in passes)."""
    assert image_estimate(640, 480, ("distance_to_image_plane",)) == (640 * 480 * 24, 640 * 480 * (24 + 16))
    dev, host = image_estimate(100, 10, ("normals", "instance_id", "variance"), keep_partial=True)
    assert dev == 1000 * (16 + 12 + 4 + 4)
    assert host == dev + 1000 * 16 + 1000 * (16 + 4)
    assert image_estimate(640, 480, AOV_NAMES, rows=16)[0] == 640 * 16 * (16 + 52 + 4)  # + the shell's sums


def test_a_32k_depth_map_fits_24_gib_only_in_tiles(monkeypatch):
    """32768 x 32768 distance_to_image_plane: 64 GiB untiled (refused on 24 GiB), one 512-row band 1 GiB."""
    monkeypatch.setattr(resources, "host_available", lambda: 24 * (1 << 30))
    aovs = ("distance_to_image_plane",)
    whole = MemoryEstimate(*image_estimate(32768, 32768, aovs))
    with pytest.raises(ResourceError, match=r"the image buffers need 64 GiB, 24 GiB available \(--tile N"):
        check_estimate(whole, "cpu", 32768, 32768)
    band = MemoryEstimate(*image_estimate(32768, 32768, aovs, rows=512))
    assert band.total <= GIB
    check_estimate(band, "cpu", 32768, 32768)


def test_cuda_estimate_counts_against_the_device(monkeypatch):
    monkeypatch.setattr(resources, "device_available", lambda device: 8 * (1 << 30))
    monkeypatch.setattr(resources, "host_available", lambda: 100 * (1 << 30))
    est = MemoryEstimate(image_device=20 * (1 << 30), image_host=20 * (1 << 30))
    with pytest.raises(ResourceError, match=r"need 20 GiB, 8 GiB available on cuda:0"):
        check_estimate(est, "cuda:0", 1, 1)


# --- tiles -------------------------------------------------------------------------------------

@pytest.mark.parametrize("integrator, spp, aovs", [("raycast", 1, "all"), ("path", 3, "distance_to_camera")])
def test_tiled_render_equals_the_untiled_render(tmp_path, integrator, spp, aovs):
    """Bands of 10 rows (not dividing 48) give the same file content bit for bit: AOVs and beauty (same pixel
    seeds, same pass schedule), written as a tiled EXR."""
    common = [STAGE, "--width", "64", "--height", "48", "--integrator", integrator, "--spp", str(spp),
              "--aov", aovs, "--float"]
    assert main(["render", *common, "-o", str(tmp_path / "whole.exr")]) == 0
    assert main(["render", *common, "-o", str(tmp_path / "tiled.exr"), "--tile", "10"]) == 0
    whole, tiled = read_exr(tmp_path / "whole.exr"), read_exr(tmp_path / "tiled.exr")
    assert sorted(whole) == sorted(tiled)
    for name in whole:
        np.testing.assert_array_equal(tiled[name], whole[name], err_msg=name)
    header = read_exr_header(tmp_path / "tiled.exr")
    assert str(header["type"]).endswith("tiledimage") and header["tileRows"] == 10
    assert header["tiles"].xSize == 10
    if integrator == "path":
        assert header["samplesTaken"] == spp
        assert header["relativeError"] == pytest.approx(read_exr_header(tmp_path / "whole.exr")["relativeError"],
                                                        rel=1e-5)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert not [n for n in names if n.startswith(".")]  # no temporaries, no plane folder


@pytest.mark.parametrize("extra, option", [(["--time-budget", "1"], "--time-budget"), (["--png", "x.png"], "--png"),
                                           (["--tile", "0"], "--tile")])
def test_tile_refuses_what_it_cannot_combine(tmp_path, capfd, extra, option):
    args = ["render", STAGE, "-o", str(tmp_path / "t.exr"), "--integrator", "path", "--tile", "8", *extra]
    assert main(args) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and option in err[0]
    assert list(tmp_path.iterdir()) == []


# --- bounded memory in long-running use ------------------------------------------------------

#: Resident memory may grow by at most this much between the 10th and the 200th render [MiB].
RSS_GROWTH_BOUND_MIB = 16.0


def _rss_mib() -> float:
    with open("/proc/self/statm", encoding="ascii") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def test_resident_memory_stays_bounded_over_200_renders():
    """200 renders, each of a new Scene (its device scene built and released), at 4 image sizes and 2 seeds:
    the resident memory after the 200th render is within RSS_GROWTH_BOUND_MIB of that after the 10th."""
    def scene(i: int):
        return make_scene(shapes=[(SPHERE, translate(0.1 * (i % 7), 0, 0), (1.0,), 0)], materials=(WHITE,),
                          lights=[point_light((2, 2, 4))], cameras=[camera(eye=(0, 0, 5))])

    probes = {}
    refs = []
    for i in range(1, 201):
        s = scene(i)
        w, h = (16, 12) if i % 2 else (24, 16 + 2 * (i % 4))
        film = warp_rt.render(s, warp_rt.RenderSettings(width=w, height=h, seed=i % 2, aovs=("distance_to_camera",)))
        assert np.isfinite(film.aovs["distance_to_camera"]).any()
        if i % 50 == 0:
            refs.append(weakref.ref(device_scene._DEVICE_SCENES[s]["cpu"]))
        del s, film
        if i in (10, 200):
            gc.collect()
            probes[i] = _rss_mib()
    gc.collect()
    assert all(r() is None for r in refs), "a device scene outlived its Scene"
    assert probes[200] - probes[10] < RSS_GROWTH_BOUND_MIB, probes
