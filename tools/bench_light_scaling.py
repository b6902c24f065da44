"""Path-tracing time per sample against the number of UsdLux lights (the light sampler's scaling).

n small SphereLights (total power fixed) scattered over a floor; one path kernel for every n
(only scene data changes), a warm-up render first, then the best of ``--repeat`` timed
renders.  Prints seconds per sample and the ratio to the 1-light run of the same script.

    PYTHONPATH=. python tools/bench_light_scaling.py [--counts 1,10,100,1000] [--size 64x48] [--spp 4]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import warp_rt  # noqa: E402
from scene_builders import camera, make_scene, quad_prototype, translate  # noqa: E402
from warp_rt.core.scene import Light, LightKind, Material  # noqa: E402


def lights_scene(n: int, seed: int = 1) -> warp_rt.Scene:
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-4, 4, n), rng.uniform(0.5, 3.0, n)])
    radiance = 200.0 / n
    lights = [Light(f"/L{i}", LightKind.SPHERE, translate(*p), (radiance,) * 3, radius=0.05) for i, p in enumerate(pos)]
    mat = Material(diffuse_color=(0.6, 0.6, 0.6), roughness=0.5)
    return make_scene(prototypes=[quad_prototype(20.0)], placements=[(0, np.eye(4))], lights=lights,
                      materials=(mat,), cameras=[camera(eye=(0, -6, 5), target=(0, 0, 0), focal=25.0)])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", default="1,10,100,1000")
    ap.add_argument("--size", default="64x48")
    ap.add_argument("--spp", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    settings = warp_rt.RenderSettings(width=w, height=h, spp=args.spp, integrator="path", max_depth=4, seed=3)
    base = None
    print(f"{'lights':>7} {'s/sample':>10} {'ratio to 1':>10}")
    for n in (int(c) for c in args.counts.split(",")):
        scene = lights_scene(n)
        warp_rt.render(scene, settings)  # compile / upload
        best = min(_timed(scene, settings) for _ in range(args.repeat))
        per_sample = best / args.spp
        base = base or per_sample
        print(f"{n:>7} {per_sample:>10.4f} {per_sample / base:>10.2f}", flush=True)
    return 0


def _timed(scene, settings) -> float:
    t = time.perf_counter()
    warp_rt.render(scene, settings)
    return time.perf_counter() - t


if __name__ == "__main__":
    raise SystemExit(main())
