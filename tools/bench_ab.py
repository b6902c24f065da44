#!/usr/bin/env python
"""Render time of two (or more) git revisions, measured side by side on a noisy machine.

Each revision is checked out into a temporary ``git worktree`` and gets its own Warp kernel cache
(the module hash does not see every change that matters, e.g. how the code is generated), then
one long-lived worker process per revision loads the stage and compiles once; renders are then
requested round-robin (A, B, A, B, ...) so that slow spells of a shared machine hit every variant
alike (the harness's interleaving, across processes).  ``--pin CPU`` runs every worker on one core (default 0): the two vCPUs of the project's
machine are not alike, and a variant left on the busier one looks slower than it is.

Prints per revision the min and median render time over ``--repeats`` and the ratio to the first
revision (> 1: faster), each image's mean (the same image is expected unless the change
alters sampling), and the split of the median render: ``launches_s`` inside ``launch_samples`` (the kernels),
``host_s`` the rest (plan, film, copies to numpy: the host work per frame).

Usage::

    python tools/bench_ab.py HEAD~1 HEAD                       # Cornell box, path, 128x96, 16 spp
    python tools/bench_ab.py main my-branch --integrator whitted --stage stages/mirror_glass.usda
    python tools/bench_ab.py HEAD HEAD --repeats 9             # noise floor: two copies of one revision
    python tools/bench_ab.py main HEAD --cpu                   # CPU seconds instead of wall (a busy machine)
    python tools/bench_ab.py main HEAD --sphere 1000000 --integrator raycast --spp 1 --width 1024 --height 1024 \
        --aov all --cpu --embree                               # the ray-cast goal: bench_raycast's render vs embree

``--sphere N`` renders ``tools/bench_raycast.py``'s displaced sphere of N triangles and its camera instead of a
stage (each revision's own ``make_scene``); ``--embree`` adds a worker timing ``embreex`` on the same mesh and
pixel-centre rays in the same rounds (one thread; ``--cpu``: CPU seconds), so each revision's rate per core is
given against it (``vs embree``: embree's median over the revision's).
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys

import harness

ROOT = harness.ROOT

def worker_env(tree, **extra: str) -> dict[str, str]:
    """A worker's environment: ``tree``'s warp_rt first on PYTHONPATH, then ``tree``'s tools/ (bench_raycast, harness)."""
    env = harness.child_env(tree, **extra)
    parts = [str(tree), os.path.join(str(tree), "tools"), os.environ.get("PYTHONPATH", "")]
    env["PYTHONPATH"] = os.pathsep.join(p for p in parts if p)
    return env


WORKER = r"""
import json, os, sys, time
import warp as wp
wp.config.quiet = True
wp.config.kernel_cache_dir = os.environ["BENCH_AB_CACHE"]
import numpy as np
import warp_rt
a = json.loads(sys.argv[1])
if a["sphere"]:  # tools/ is on the worker's PYTHONPATH (worker_env)
    import bench_raycast, harness
    scene = bench_raycast.make_scene(*harness.bumpy_sphere(a["sphere"]), a["width"], a["height"])
else:
    scene = warp_rt.load_stage(a["stage"])
aovs = {} if a["aov"] is None else {"aovs": () if a["aov"] == "none" else tuple(warp_rt.RenderSettings().aovs)}
st = warp_rt.RenderSettings(width=a["width"], height=a["height"], integrator=a["integrator"], spp=a["spp"],
                            threads=a["threads"], **aovs)
from warp_rt.rendering.integrators import shell
launched = [0.0, 0.0]  # wall, CPU seconds inside launch_samples (the kernels' launches) in this render
real_launch = shell.launch_samples
def timed_launch(*args, **kw):
    t, c = time.perf_counter(), time.process_time()
    real_launch(*args, **kw)
    launched[0] += time.perf_counter() - t
    launched[1] += time.process_time() - c
shell.launch_samples = timed_launch
t = time.perf_counter()
film = warp_rt.render(scene, st)
print(json.dumps({"first": time.perf_counter() - t, "mean": float(np.mean(film.beauty))}), flush=True)
for _ in sys.stdin:
    launched[:] = [0.0, 0.0]
    t, c = time.perf_counter(), time.process_time()
    warp_rt.render(scene, st)
    print(json.dumps({"wall": time.perf_counter() - t, "cpu": time.process_time() - c, "launch_wall": launched[0],
                      "launch_cpu": launched[1]}), flush=True)
"""

EMBREE_WORKER = r"""
import json, sys, time
import bench_raycast, harness  # tools/ is on the worker's PYTHONPATH (worker_env)
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh
a = json.loads(sys.argv[1])
points, triangles = harness.bumpy_sphere(a["sphere"])
origins, dirs = bench_raycast.make_rays(a["width"], a["height"])
scene = rtcore_scene.EmbreeScene()
TriangleMesh(scene, points, triangles)
t = time.perf_counter()
scene.run(origins, dirs, output=1)  # the first query commits the scene (builds the BVH)
print(json.dumps({"first": time.perf_counter() - t, "mean": 0.0}), flush=True)
for _ in sys.stdin:
    t, c = time.perf_counter(), time.process_time()
    scene.run(origins, dirs, output=1)
    print(json.dumps({"wall": time.perf_counter() - t, "cpu": time.process_time() - c}), flush=True)
"""


def main(argv=None) -> int:
    ap = harness.arg_parser(__doc__, repeats=15, repeat_aliases=("--reps",))
    ap.add_argument("revisions", nargs="+", help="git revisions (the first is the baseline)")
    ap.add_argument("--stage", default="stages/cornell_box.usda", help="stage path inside the checkout")
    ap.add_argument("--integrator", default="path")
    ap.add_argument("--width", type=int, default=128)
    ap.add_argument("--height", type=int, default=96)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--sphere", type=int, default=0, metavar="TRIANGLES",
                    help="render bench_raycast.py's displaced sphere of about this many triangles, not --stage")
    ap.add_argument("--aov", choices=("all", "none"), default=None, help="the AOVs rendered (default: the settings')")
    ap.add_argument("--embree", action="store_true",
                    help="with --sphere: time embreex on the same rays in the same rounds (the ray-cast goal's peer)")
    ap.add_argument("--pin", default="0", help="CPU list, e.g. 0 or 0-1 ('' : no pinning)")
    ap.add_argument("--cpu", action="store_true",
                    help="time each render in CPU seconds of its process (user + system, every thread) instead of "
                         "wall seconds: on a shared machine the steadier figure for a one-thread render")
    args = harness.apply_quick(ap.parse_args(argv), width=16, height=12, spp=1)
    if args.embree and not args.sphere:
        ap.error("--embree needs --sphere (embree traces the sphere's pixel-centre rays)")
    job = json.dumps({k: getattr(args, k) for k in ("stage", "integrator", "width", "height", "spp", "threads",
                                                    "sphere", "aov")})
    tmp = harness.scratch("bench_ab")
    pin = harness.parse_cpus(args.pin) if args.pin else None
    trees, workers = [], {}
    try:
        for k, rev in enumerate(args.revisions):
            tree = tmp / f"tree{k}"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(tree), rev], check=True)
            trees.append(tree)
            env = worker_env(tree, BENCH_AB_CACHE=str(tmp / f"cache{k}"))
            name = f"{k}:{rev}"
            with harness.pinned(pin):  # the child inherits this affinity
                workers[name] = subprocess.Popen([sys.executable, "-c", WORKER, job], cwd=tree, env=env, text=True,
                                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        if args.embree:
            with harness.pinned(pin):
                workers["embree"] = subprocess.Popen([sys.executable, "-c", EMBREE_WORKER, job], cwd=trees[0],
                                                     env=worker_env(trees[0]), text=True,
                                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        print(harness.load_line())
        what = f"bench_raycast sphere of {args.sphere:,} triangles" if args.sphere else args.stage
        print(f"{what} {args.integrator} {args.width}x{args.height} {args.spp} spp, aovs {args.aov or 'default'}, "
              f"{args.threads} thread(s), "
              f"pinned to CPU {args.pin or '-'}, {args.repeats} interleaved renders per revision")
        means = {}
        for name, p in workers.items():
            r = json.loads(p.stdout.readline())
            means[name] = r["mean"]
            print(f"  {name}: first render (compile + load) {r['first']:.1f} s")
        times = {name: [] for name in workers}
        launches = {name: [] for name in workers}  # seconds inside launch_samples: the rest is host work
        for _ in range(args.repeats):  # A, B, A, B, ...: each worker times its own render
            for name, p in workers.items():
                p.stdin.write("go\n")
                p.stdin.flush()
                r = json.loads(p.stdout.readline())
                times[name].append(r["cpu" if args.cpu else "wall"])
                launches[name].append(r.get("launch_cpu" if args.cpu else "launch_wall", 0.0))
        unit = "CPU seconds" if args.cpu else "seconds"
        report = harness.Report(f"render {unit} per revision (speedup > 1: faster than the first)", kind="speedup")
        embree = harness.Timing(times.pop("embree")) if args.embree else None
        for name, ts in times.items():
            extra = {"vs_embree": round(embree.median / harness.Timing(ts).median, 3)} if embree else {}
            kernel = statistics.median(launches[name])
            host = statistics.median(t - k for t, k in zip(ts, launches[name]))
            report.add(name, harness.Timing(ts), image_mean=round(means[name], 6), launches_s=round(kernel, 4),
                       host_s=round(host, 4), **extra)
        if embree:
            report.add("embree (embreex, one thread)", embree)
        report.print()
        return harness.finish(args, report.as_dict())
    finally:
        for p in workers.values():
            if p.stdin:
                p.stdin.close()
            p.wait()
        for tree in trees:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=False)
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
