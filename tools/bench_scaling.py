#!/usr/bin/env python
"""Scaling study: how build time, memory and trace rate grow with the size of the work.

Five series, each point measured in its own Python process (so its memory is its
own; the Warp kernel cache is warm after the first point), medians of
``--repeats`` timed runs after one untimed warm-up:

* ``triangles``: one bumpy sphere of 10k ... 10M triangles (``--max-triangles``),
  raycast 256x256 with no AOVs: device-scene build time, the resident memory the
  build adds, camera rays per second.
* ``instances``: 1 ... 1,000 instances of one 2k-triangle prototype on a grid (one
  shared ``wp.Mesh``, a top-level BVH over the instances): the same measures.
* ``lights``: 1 ... 1,000 small sphere lights over a floor; path 64x64 at 4 spp and
  whitted 64x64: time per camera sample.  The path tracer picks one light per
  vertex from a power table, Whitted shades every light at every hit.
* ``resolution``: raycast of the 100k-triangle sphere at 64^2 ... 1024^2 pixels.
* ``spp``: path tracing of the Cornell box at 1 ... 64 spp, 64x64.

For each series the script prints the table, fits the log-log slope (the exponent
``k`` of cost ~ size^k) and writes ``docs/scaling.json`` and the log-log plots
``docs/scaling_*.png`` (matplotlib, the ``cost`` extra).

What is expected (the slope a series must not exceed): build time and memory grow
linearly with triangles (k = 1; an SAH build is O(n log n), visible as k slightly
above 1) and with instances; trace time per ray grows logarithmically with
triangles (k close to 0); time grows linearly with pixels and with spp (k = 1);
path time per sample is independent of the number of lights (k = 0) and Whitted's is
linear in it (k = 1, by design: it shades every light).

Usage::

    python tools/bench_scaling.py                  # up to 1M triangles, ~5 minutes here
    python tools/bench_scaling.py --max-triangles 10000000
    python tools/bench_scaling.py --series lights spp --repeats 3
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import harness
import numpy as np
from harness import bumpy_sphere, instances_scene, mesh_prototype, pinhole_camera, quad_prototype

ROOT = harness.ROOT

SERIES = ("triangles", "instances", "lights", "resolution", "spp")
TRIANGLE_COUNTS = (10_000, 30_000, 100_000, 300_000, 1_000_000, 3_000_000, 10_000_000)
INSTANCE_COUNTS = (1, 10, 100, 1000)
LIGHT_COUNTS = (1, 10, 100, 1000)
RESOLUTIONS = (64, 128, 256, 512, 1024)
SPPS = (1, 4, 16, 64)


# ---------------------------------------------------------------------------
# Scenes (host data, no USD: the harness's builders)
# ---------------------------------------------------------------------------


def make_scene(prototypes, placements, lights=(), eye=(0, 0, 3.0), target=(0, 0, 0)):
    """A Scene of mesh instances seen by one perspective camera (40 deg vertical field of view)."""
    return instances_scene(prototypes, placements, lights, [pinhole_camera(eye, target, 40.0)],
                           source="<bench_scaling>")


def sphere_prototype(triangles: int, path: str = "/Sphere"):
    return mesh_prototype(path, *bumpy_sphere(triangles))


def scene_for(series: str, size: int):
    """The scene and RenderSettings fields of one point of a series."""
    if series == "triangles":
        return make_scene([sphere_prototype(size)], [(0, np.eye(4))]), dict(width=256, height=256)
    if series == "resolution":
        return make_scene([sphere_prototype(100_000)], [(0, np.eye(4))]), dict(width=size, height=size)
    if series == "instances":
        placements, side = harness.grid_placements(size, 2.5)
        c = 1.25 * (side - 1)
        dist = 3.0 + 2.5 * side / (2.0 * math.tan(math.radians(20.0)))
        scene = make_scene([sphere_prototype(2_000)], placements, eye=(c, c, dist), target=(c, c, 0.0))
        return scene, dict(width=256, height=256)
    if series == "lights":
        lights = harness.sphere_lights(size, 10.0, height=2.0, seed=1)
        scene = make_scene([quad_prototype(10.0)], [(0, np.eye(4))], lights, eye=(0, 4, 6), target=(0, 0, 0))
        return scene, dict(width=64, height=64)
    if series == "spp":
        import warp_rt

        return warp_rt.load_stage(str(ROOT / "stages" / "cornell_box.usda")), dict(width=64, height=64, spp=size)
    raise ValueError(series)


# ---------------------------------------------------------------------------
# One point, in a child process
# ---------------------------------------------------------------------------


def measure_point(series: str, size: int, repeats: int) -> dict:
    """Build time, build memory and trace times of one point (run in a fresh process)."""
    import gc

    import warp_rt
    from warp_rt.rendering import device_scene

    scene, fields = scene_for(series, size)
    # Warp's initialisation and its first allocations are not the build's: warm them on a 2-triangle scene.
    device_scene.device_scene_for(make_scene([quad_prototype(1.0)], [(0, np.eye(4))]), "cpu")
    runs = {"raycast": dict(integrator="raycast", aovs=())}
    if series == "lights":
        runs = {"path": dict(integrator="path", spp=4, aovs=()), "whitted": dict(integrator="whitted", aovs=())}
    elif series == "spp":
        runs = {"path": dict(integrator="path", aovs=())}
    gc.collect()
    rss0 = harness.rss_bytes()
    build_s, _ = harness.once(lambda: device_scene.device_scene_for(scene, "cpu"))
    build_bytes = harness.rss_bytes() - rss0
    out = {"series": series, "size": size, "build_s": build_s, "build_bytes": build_bytes}
    for name, extra in runs.items():
        settings = warp_rt.RenderSettings(**{**fields, **extra})
        timing = harness.time_it(lambda settings=settings: warp_rt.render(scene, settings), repeats)  # 1 warm-up
        samples = settings.width * settings.height * settings.spp
        out[f"{name}_s"] = timing.median
        out[f"{name}_samples"] = samples
    return out


def run_point(series: str, size: int, repeats: int) -> dict:
    cmd = [sys.executable, __file__, "--point", series, str(size), "--repeats", str(repeats)]
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True, env=harness.child_env())
    if proc.returncode != 0:
        raise SystemExit(f"bench_scaling: {series} {size} failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------------------
# Study
# ---------------------------------------------------------------------------


def slope(xs, ys) -> float:
    """Least-squares exponent k of y ~ x^k over the points with y > 0."""
    pts = [(math.log(x), math.log(y)) for x, y in zip(xs, ys) if y > 0 and x > 0]
    if len(pts) < 2:
        return float("nan")
    return float(np.polyfit(*zip(*pts), 1)[0])


def sizes_of(series: str, max_triangles: int, quick: bool = False) -> tuple[int, ...]:
    if quick:
        return {"triangles": (1_000, 3_000), "instances": (1, 4), "lights": (1, 4), "resolution": (16, 32),
                "spp": (1, 2)}[series]
    return {
        "triangles": tuple(n for n in TRIANGLE_COUNTS if n <= max_triangles),
        "instances": INSTANCE_COUNTS,
        "lights": LIGHT_COUNTS,
        "resolution": RESOLUTIONS,
        "spp": SPPS,
    }[series]


def report(results: dict[str, list[dict]]) -> dict:
    """Print each series' table and slopes; return the slopes."""
    slopes = {}
    for series, rows in results.items():
        sizes = [r["size"] for r in rows]
        cols = [k[:-2] for k in rows[0] if k.endswith("_s") and k != "build_s"]
        print(f"\n## {series}")
        head = f"| {series} | build s | build MiB | " + " | ".join(f"{c} s | {c} Msamples/s" for c in cols) + " |"
        print(head)
        print("|" + "---|" * (head.count("|") - 1))
        for r in rows:
            vals = [f"{r['build_s']:.3f}", f"{r['build_bytes'] / 2**20:.1f}"]
            for c in cols:
                vals += [f"{r[c + '_s']:.3f}", f"{r[c + '_samples'] / r[c + '_s'] / 1e6:.2f}"]
            print(f"| {r['size']} | " + " | ".join(vals) + " |")
        s = {"build_s": slope(sizes, [r["build_s"] for r in rows]),
             "build_bytes": slope(sizes, [max(r["build_bytes"], 1) for r in rows])}
        for c in cols:
            s[f"{c}_s"] = slope(sizes, [r[c + "_s"] for r in rows])
            s[f"{c}_per_sample"] = slope(sizes, [r[c + "_s"] / r[c + "_samples"] for r in rows])
        slopes[series] = s
        print("log-log slopes (cost ~ size^k): " + ", ".join(f"{k} {v:.2f}" for k, v in s.items()))
    return slopes


def plot(results: dict[str, list[dict]], out_dir: Path) -> list[Path]:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib missing (pip install -e '.[cost]'): no plots")
        return []
    paths = []
    for series, rows in results.items():
        sizes = np.array([r["size"] for r in rows], float)
        fig, ax = plt.subplots(figsize=(5, 3.6))
        ax.loglog(sizes, [r["build_s"] for r in rows], "o-", label="device-scene build [s]")
        ax.loglog(sizes, [max(r["build_bytes"], 1) / 2**30 for r in rows], "s-", label="build memory [GiB]")
        for c in [k[:-2] for k in rows[0] if k.endswith("_s") and k != "build_s"]:
            ax.loglog(sizes, [r[c + "_s"] for r in rows], "^-", label=f"{c} render [s]")
        ref = sizes / sizes[0]
        ax.loglog(sizes, rows[0]["build_s"] * ref, "k:", lw=0.8, label="linear (k = 1)")
        ax.set_xlabel(series)
        ax.set_title(f"warp_rt scaling: {series}")
        ax.legend(fontsize=7)
        ax.grid(True, which="both", lw=0.3)
        fig.tight_layout()
        path = out_dir / f"scaling_{series}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def main(argv=None) -> int:
    parser = harness.arg_parser(__doc__, repeats=3)
    parser.add_argument("--series", nargs="+", choices=SERIES, default=list(SERIES))
    parser.add_argument("--max-triangles", type=int, default=1_000_000)
    parser.add_argument("--out", type=Path, default=None,
                        help="folder of scaling.json and the plots (default docs/; with --quick a scratch folder)")
    parser.add_argument("--point", nargs=2, metavar=("SERIES", "SIZE"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.point:
        import warp as wp

        wp.config.quiet = True
        print(json.dumps(measure_point(args.point[0], int(args.point[1]), args.repeats)))
        return 0
    print(f"bench_scaling: {harness.load_line()}")
    args.out = args.out or (harness.scratch("bench_scaling") if args.quick else harness.DOCS)
    results = {}
    for series in args.series:
        results[series] = []
        for size in sizes_of(series, args.max_triangles, args.quick):
            row = run_point(series, size, args.repeats)
            results[series].append(row)
            print(f"  {series} {size}: build {row['build_s']:.3f} s, "
                  + ", ".join(f"{k} {v:.3f}" for k, v in row.items() if k.endswith("_s") and k != "build_s"),
                  flush=True)
    slopes = report(results)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "scaling.json").write_text(json.dumps({"results": results, "slopes": slopes}, indent=1))
    for path in plot(results, args.out):
        print(f"wrote {path}")
    return harness.finish(args, {"results": results, "slopes": slopes})


if __name__ == "__main__":
    sys.exit(main())
