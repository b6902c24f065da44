#!/usr/bin/env python
"""Where a camera kernel's CPU time goes, by warp_rt function: ``perf`` samples mapped onto Warp's JIT code.

Warp loads a CPU module's object file into memory it maps itself, so ``perf report`` sees only
anonymous addresses.  This script makes them readable:

1. the child process (this script under ``perf record -F FREQ``) adds
   ``-debug-info-kind=line-tables-only -dwarf-version=4`` to ``wp.config.cpu_compiler_flags`` (line tables
   only: the same machine code; a separate kernel-cache entry), renders the stage once to load the kernels,
   then ``--renders`` more times on one thread;
2. it records where the camera kernel's module sits: the address of the module's global ``*_cpu_forward``
   symbol (Warp's ``wp_lookup``) minus that symbol's offset in the ``.o`` (``nm``); the module's local
   functions (the scene query, the path loop, ...) lie at their ``nm`` offsets from the same base;
3. the parent maps every sample inside the module onto the ``.o`` and asks ``addr2line -f -i`` for its
   inline chain, then sums the samples by the chain's warp_rt functions (outermost first, cut at
   ``--depth``; Warp's own ``wp::`` helpers are left out of the chain).

Shares are of the samples inside the camera kernel's module (the rest of the process, Python and
the stage load included, is left out).  Needs Linux ``perf`` and binutils (``nm``, ``addr2line``).

Usage::

    python tools/profile_kernel.py                                  # Cornell box, path, 128x96, 16 spp
    python tools/profile_kernel.py --depth 4 --top 40
    python tools/profile_kernel.py --stage stages/mirror_glass.usda --integrator whitted --spp 4
"""

from __future__ import annotations

import collections
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import harness

#: cc1 options for line tables (Warp's in-process clang takes cc1 flags, not the driver's ``-g``).
LINE_TABLES = " -debug-info-kind=line-tables-only -dwarf-version=4"
#: Inline-chain entries that are Warp's or the C++ library's helpers, not warp_rt functions.
NOT_WARP_RT = re.compile(r"^(wp::|operator|std::|__)|<")  # templates: Warp's builtins (max<3U, float>, load<...>)

CHILD = r"""
import ctypes, gc, json, subprocess, sys, time
import warp as wp
wp.config.cpu_compiler_flags += LINE_TABLES
import warp_rt
from warp._src import context
a = json.loads(sys.argv[1])
scene = warp_rt.load_stage(a["stage"])
st = warp_rt.RenderSettings(width=a["width"], height=a["height"], integrator=a["integrator"], spp=a["spp"],
                            threads=1, aovs=(), progress=False)
warp_rt.render(scene, st)
lookup = context.runtime.llvm.wp_lookup
lookup.restype = ctypes.c_uint64
best = None
for obj in gc.get_objects():
    if isinstance(obj, context.ModuleExec) and obj.device.is_cpu and obj.handle and obj.binary_path:
        if "camera_shell_kernel" not in obj.binary_path:
            continue
        symbols = [x.split() for x in subprocess.run(["nm", "-S", "--defined-only", obj.binary_path],
                                                     capture_output=True, text=True).stdout.splitlines()]
        functions = [x for x in symbols if len(x) == 4 and x[2] in "tT"]  # offset, size, kind, name
        extent = max((int(x[0], 16) + int(x[1], 16) for x in functions), default=0)
        for offset, _, kind, name in functions:
            if kind == "T" and name.endswith("_cpu_forward"):
                address = lookup(obj.handle.encode(), name.encode())
                if address:
                    best = {"object": obj.binary_path, "base": address - int(offset, 16), "size": extent}
if best is None:
    sys.exit("profile_kernel: the camera kernel's module was not found among the loaded CPU modules")
t = time.process_time()
for _ in range(a["renders"]):
    warp_rt.render(scene, st)
best["cpu_s"] = time.process_time() - t
best["samples"] = a["width"] * a["height"] * a["spp"] * a["renders"]
print("PROFILE" + json.dumps(best), flush=True)
""".replace("LINE_TABLES", repr(LINE_TABLES))


def chains_of(obj: str, offsets: list[int]) -> dict[int, list[str]]:
    """The inline chain (innermost first: function names) of each offset in ``obj``, by ``addr2line -f -i``."""
    out = subprocess.run(["addr2line", "-a", "-f", "-i", "-C", "-e", obj] + [hex(o) for o in offsets],
                         capture_output=True, text=True, check=True).stdout.splitlines()
    chains: dict[int, list[str]] = {}
    current = None
    lines: list[str] = []
    for line in out:
        if line.startswith("0x"):
            if current is not None:
                chains[current] = lines[0::2]
            current, lines = int(line, 16), []
        else:
            lines.append(re.sub(r"\(.*", "", line))
    if current is not None:
        chains[current] = lines[0::2]
    return chains


def main(argv: list[str] | None = None) -> int:
    ap = harness.arg_parser(__doc__, repeats=1)
    ap.add_argument("--stage", default=str(harness.STAGES / "cornell_box.usda"))
    ap.add_argument("--integrator", default="path")
    ap.add_argument("--width", type=int, default=128)
    ap.add_argument("--height", type=int, default=96)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--renders", type=int, default=20, help="profiled renders after the first (default 20)")
    ap.add_argument("--freq", type=int, default=4000, help="perf sampling frequency [Hz]")
    ap.add_argument("--depth", type=int, default=2, help="warp_rt functions of each chain kept, outermost first")
    ap.add_argument("--top", type=int, default=30, help="rows printed")
    args = ap.parse_args(argv)
    for tool in ("perf", "nm", "addr2line"):
        if shutil.which(tool) is None:
            print(f"profile_kernel: error: '{tool}' is not installed (Linux perf and binutils are needed)",
                  file=sys.stderr)
            return 2
    job = json.dumps({"stage": args.stage, "integrator": args.integrator, "width": args.width,
                      "height": args.height, "spp": args.spp, "renders": args.renders})
    with tempfile.TemporaryDirectory(prefix="profile_kernel_") as tmp:
        data = Path(tmp) / "perf.data"
        proc = subprocess.run(["perf", "record", "-q", "-F", str(args.freq), "-o", str(data), "--",
                               sys.executable, "-c", CHILD, job], capture_output=True, text=True,
                              env=harness.child_env())
        line = next((x for x in proc.stdout.splitlines() if x.startswith("PROFILE")), None)
        if proc.returncode != 0 or line is None:
            print(f"profile_kernel: error: the profiled render failed:\n{proc.stdout}\n{proc.stderr}",
                  file=sys.stderr)
            return 1
        info = json.loads(line[len("PROFILE"):])
        ips = subprocess.run(["perf", "script", "-i", str(data), "-F", "ip"], capture_output=True, text=True,
                             check=True).stdout.split()
    base, end = info["base"], info["base"] + info["size"]  # the module's functions, end to end
    samples = collections.Counter(int(x, 16) - base for x in ips if base <= int(x, 16) < end)
    inside = sum(samples.values())
    if inside == 0:
        print("profile_kernel: error: no perf sample fell inside the camera kernel's module", file=sys.stderr)
        return 1
    chains = chains_of(info["object"], sorted(samples))
    by_chain: collections.Counter[str] = collections.Counter()
    for offset, count in samples.items():
        names = [n for n in reversed(chains.get(offset, ["?"])) if not NOT_WARP_RT.search(n)]
        by_chain[" > ".join(names[:args.depth]) or "?"] += count
    print(harness.load_line())
    print(f"{args.stage}: {args.integrator} {args.width}x{args.height}, {args.spp} spp, {args.renders} renders on "
          f"one thread: {info['cpu_s'] / info['samples'] * 1e9:.0f} ns CPU per sample (perf running)")
    print(f"{inside} of {len(ips)} perf samples inside the camera kernel's module ({info['object']})")
    print(f"{'share':>7}  function chain (outermost first, {args.depth} deep)")
    for chain, count in by_chain.most_common(args.top):
        print(f"{100.0 * count / inside:6.1f}%  {chain}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
