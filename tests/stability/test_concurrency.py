"""Issue 19, concurrency: two processes compiling into one empty kernel cache, two threads rendering different
scenes in one process.  Both must give exactly the images of a lone render.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from scene_builders import SPHERE, camera, make_scene, point_light, translate

import warp_rt
from warp_rt.output.exr import read_exr

from .helpers import WHITE

ROOT = Path(__file__).resolve().parents[2]
STAGE = str(ROOT / "stages" / "cornell_box.usda")
ARGS = ["--width", "32", "--height", "24", "--aov", "distance_to_camera,instance_id", "--float"]


@pytest.mark.subprocess
@pytest.mark.slow  # each process compiles every module into the empty cache: minutes of wall time on 2 busy cores
def test_two_processes_sharing_an_empty_kernel_cache(tmp_path):
    cache = tmp_path / "kernels"
    cache.mkdir()
    env = dict(os.environ, PYTHONPATH=str(ROOT), WARP_CACHE_PATH=str(cache))
    outs = [tmp_path / f"p{i}.exr" for i in range(2)]
    procs = [subprocess.Popen([sys.executable, "-m", "warp_rt.cli", "render", STAGE, "-o", str(out), *ARGS],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE) for out in outs]
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err.decode()
        # nothing on stderr but the compile notices of a cold cache (warp_rt.rendering.compile_notice)
        other = [line for line in err.decode().splitlines() if not line.startswith("warp-rt: compil")]
        assert other == [], err.decode()
    assert any(cache.rglob("*")), "the processes did not use the shared cache"
    ref = warp_rt.render(warp_rt.load_stage(STAGE), warp_rt.RenderSettings(
        width=32, height=24, aovs=("distance_to_camera", "instance_id")))
    for out in outs:
        img = read_exr(out)
        for i, c in enumerate("RGBA"):
            np.testing.assert_array_equal(img[c], ref.beauty[..., i])
        np.testing.assert_array_equal(img["distance_to_camera.Z"], ref.aovs["distance_to_camera"])
        np.testing.assert_array_equal(img["instance_id.I"], ref.aovs["instance_id"])


def test_two_threads_render_different_scenes():
    cornell = warp_rt.load_stage(STAGE)
    ball = make_scene(shapes=[(SPHERE, translate(0.2, 0, 0), (1.0,), 0)], materials=(WHITE,),
                      lights=[point_light((2, 2, 4))], cameras=[camera(eye=(0, 0, 5))])
    jobs = {"cornell": (cornell, warp_rt.RenderSettings(width=48, height=32, integrator="path", spp=2,
                                                        aovs=("distance_to_camera",), threads=2)),
            "ball": (ball, warp_rt.RenderSettings(width=40, height=30, aovs=("distance_to_camera",), threads=2))}
    lone = {name: warp_rt.render(scene, settings) for name, (scene, settings) in jobs.items()}
    results, errors = {}, []

    def work(name: str) -> None:
        try:
            scene, settings = jobs[name]
            for _ in range(3):
                results.setdefault(name, []).append(warp_rt.render(scene, settings))
        except BaseException as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(name,)) for name in jobs]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert not errors, errors
    for name, films in results.items():
        assert len(films) == 3
        for film in films:
            np.testing.assert_array_equal(film.beauty, lone[name].beauty, err_msg=name)
            np.testing.assert_array_equal(film.aovs["distance_to_camera"], lone[name].aovs["distance_to_camera"])
