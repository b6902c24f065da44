"""Count the camera kernels a test run asks for and the ones it builds (``WARP_RT_TEST_KERNEL_COUNTS=DIR``).

Each distinct ``Features`` value is its own camera kernel (4-18 s to compile on a CPU).  The suite renders
with the general kernel of each test's Features (``warp_rt.rendering.features.ALL_EFFECTS_ENV``, set in conftest),
so it builds fewer kernels than its tests ask for.  With ``WARP_RT_TEST_KERNEL_COUNTS=DIR`` every pytest
process (each xdist worker) writes ``DIR/<worker>.json``: the distinct Features values asked for (what the
suite compiled before the all-effects kernel) and built; ``python tests/kernel_counts.py DIR`` sums them.
Renders in subprocesses (CLI, dataset workers) are not counted here; the kernel cache counts them.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import threading
from pathlib import Path

COUNTS_ENV = "WARP_RT_TEST_KERNEL_COUNTS"
_LOCK = threading.Lock()
_ASKED: set = set()
_BUILT: set = set()


def install() -> None:
    """Wrap ``warp_rt.rendering.integrators.shell.camera_kernel`` (renderer and tiles look it up at each render)."""
    from warp_rt.rendering.features import general_kernel_features, general_kernels
    from warp_rt.rendering.integrators import shell

    if getattr(shell.camera_kernel, "_counting", False):
        return
    original = shell.camera_kernel

    def camera_kernel(features):
        built = general_kernel_features(features) if general_kernels() else features
        with _LOCK:
            _ASKED.add(features)
            _BUILT.add(built)
        return original(features)

    camera_kernel._counting = True
    camera_kernel.__wrapped__ = original
    shell.camera_kernel = camera_kernel


def _rows(values) -> list[str]:
    return sorted(json.dumps({f.name: getattr(v, f.name) for f in dataclasses.fields(v) if f.compare}, sort_keys=True)
                  for v in values)


def write(directory: str | os.PathLike, worker: str) -> None:
    """Write this process's distinct Features values asked for and built to ``directory/worker.json``."""
    Path(directory).mkdir(parents=True, exist_ok=True)
    Path(directory, f"{worker}.json").write_text(json.dumps({"asked": _rows(_ASKED), "built": _rows(_BUILT)}))


def summary(directory: str | os.PathLike) -> dict[str, int]:
    """Distinct camera kernels asked for and built over every process's file in ``directory``."""
    asked, built = set(), set()
    for path in Path(directory).glob("*.json"):
        data = json.loads(path.read_text())
        asked.update(data["asked"])
        built.update(data["built"])
    return {"asked": len(asked), "built": len(built)}


if __name__ == "__main__":
    print(summary(sys.argv[1]))
