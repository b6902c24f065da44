#!/usr/bin/env python
"""Process time of ``warp-rt`` commands with the start-up's garbage-collector pause (warp_rt.core.startup) and without.

Each repetition runs the command twice in fresh processes, alternating: once as the command runs
(``cli.main()`` reading ``sys.argv``: the collector is paused until the kernels load, then what
start-up made is frozen) and once through ``cli.main(argv)`` as a Python program would call it
(the collector untouched).  The kernel cache should be warm (run the command once before), so the
figure is the start-up and the render, not compilation.  Prints the medians, minima and ratios.

    python tools/bench_startup.py                      # warp-rt info, a 64x64 1-spp render, the README render
    python tools/bench_startup.py --repeats 9 --only info
"""

from __future__ import annotations

import sys

import harness

CORNELL = str(harness.STAGES / "cornell_box.usda")

COMMANDS = {
    "info": ["info", CORNELL],
    "small render": ["render", CORNELL, "-o", "/tmp/bench_startup.exr", "--width", "64", "--height", "64",
                     "--integrator", "path", "--spp", "1"],
    "README render": ["render", CORNELL, "-o", "/tmp/bench_startup.exr", "--png", "/tmp/bench_startup.png",
                      "--width", "256", "--height", "256", "--integrator", "path", "--spp", "64"],
}

CHILD = """
import sys
paused, argv = sys.argv[1] == "paused", sys.argv[2:]
from warp_rt.cli import main
if paused:
    sys.argv = ["warp-rt", *argv]
    rc = main()
else:
    rc = main(argv)
sys.exit(rc)
"""


def run(variant: str, argv: list[str]) -> None:
    """One fresh process running ``warp-rt argv`` as ``variant`` ("paused" or "usual")."""
    import subprocess

    subprocess.run([sys.executable, "-c", CHILD, variant, *argv], check=True, capture_output=True, cwd=harness.ROOT,
                   env=harness.child_env())


def main(argv: list[str] | None = None) -> int:
    ap = harness.arg_parser(__doc__, repeats=5, repeat_aliases=("--reps",))
    ap.add_argument("--only", choices=sorted(COMMANDS), action="append", help="measure only these commands")
    args = harness.apply_quick(ap.parse_args(argv), only=["info"])
    print(f"{harness.load_line()}; {args.repeats} alternating runs per variant, fresh processes")
    print("| command | collector as usual: median / min [s] | paused at start-up: median / min [s] | ratio median / min |")
    print("|---|---|---|---|")
    results = {}
    for name, cmd in COMMANDS.items():
        if args.only and name not in args.only:
            continue
        # one warm-up each (kernel cache, file system), then usual, paused, usual, paused, ...
        t = harness.interleaved({v: lambda v=v, cmd=cmd: run(v, cmd) for v in ("usual", "paused")}, args.repeats)
        results[name] = t
        usual, paused = t["usual"], t["paused"]
        print(f"| {name} | {usual.median:.2f} / {usual.min:.2f} | {paused.median:.2f} / {paused.min:.2f} | "
              f"{usual.median / paused.median:.2f}x / {usual.min / paused.min:.2f}x |")
    return harness.finish(args, {"commands": results})


if __name__ == "__main__":
    raise SystemExit(main())
