#!/usr/bin/env python
"""Process time of ``warp-rt`` commands with the start-up's garbage-collector pause (warp_rt.core.startup) and without.

Each repetition runs the command twice in fresh processes, alternating: once as the command runs
(``cli.main()`` reading ``sys.argv``: the collector is paused until the kernels load, then what
start-up made is frozen) and once through ``cli.main(argv)`` as a Python program would call it
(the collector untouched).  The kernel cache should be warm (run the command once before), so the
figure is the start-up and the render, not compilation.  Prints the medians, minima and ratios.

    python tools/bench_startup.py                      # warp-rt info, a 64x64 1-spp render, the README render
    python tools/bench_startup.py --reps 9 --only info
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORNELL = str(ROOT / "stages" / "cornell_box.usda")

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


def run(variant: str, argv: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", CHILD, variant, *argv], check=True, capture_output=True, cwd=ROOT)
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--only", choices=sorted(COMMANDS), action="append", help="measure only these commands")
    args = ap.parse_args()
    import os

    print(f"load average {os.getloadavg()[0]:.2f}; {args.reps} alternating runs per variant, fresh processes")
    print("| command | collector as usual: median / min [s] | paused at start-up: median / min [s] | ratio median / min |")
    print("|---|---|---|---|")
    for name, argv in COMMANDS.items():
        if args.only and name not in args.only:
            continue
        run("paused", argv)  # warm the kernel cache and the file system
        usual, paused = [], []
        for _ in range(args.reps):
            usual.append(run("usual", argv))
            paused.append(run("paused", argv))
        mu, mp = statistics.median(usual), statistics.median(paused)
        print(f"| {name} | {mu:.2f} / {min(usual):.2f} | {mp:.2f} / {min(paused):.2f} | "
              f"{mu / mp:.2f}x / {min(usual) / min(paused):.2f}x |")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
