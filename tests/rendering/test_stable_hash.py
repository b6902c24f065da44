"""Kernel-cache keys that do not depend on what the process built before, and warm runs that compile nothing.

The camera kernel of a stage with lights calls the light dispatch.  Its chains once held ``wp.static``
expressions inside unrolled loops, which Warp (1.20.1) hashes only once code has been generated for them, so a
kernel's cache key depended on what the process had built before; the chains are now links that name each kind's
function by closure (``warp_rt.rendering.lights.registry``).  Each check runs in fresh processes, since the order
of what a process builds is the subject.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MIRROR = ROOT / "stages" / "mirror_glass.usda"
CORNELL = ROOT / "stages" / "cornell_box.usda"

#: Prints the cache identifier (name and module hash) of each integrator's camera kernel, after
#: generating the code of the kernel named first (Warp's ModuleBuilder: code generation, no compile).
KEYS = r"""
import json, sys
import warp as wp
wp.config.quiet = True
from warp._src import context as C
from warp_rt import load_stage
from warp_rt.core.settings import RenderSettings, parse_aov_list
from warp_rt.rendering.features import compute_features
from warp_rt.rendering.integrators.shell import camera_kernel
scene = load_stage(sys.argv[2])
def kernel(integrator):
    s = RenderSettings(width=4, height=4, spp=1, integrator=integrator, aovs=parse_aov_list("all"))
    return camera_kernel(compute_features(scene, s))
first = sys.argv[3]
if first != "none":
    m = kernel(first).module
    C.ModuleBuilder(m, m.resolve_options(wp.config, block_dim=1) | {"output_arch": None, "block_dim": 1})
keys = {i: kernel(i).module.get_module_identifier(1) for i in sys.argv[4:]}
# no function those kernels call (transitively) holds a wp.static that only code generation can evaluate
seen, todo, unresolved = set(), [kernel(i).adj for i in sys.argv[4:]], set()
while todo:
    adj = todo.pop()
    for func in adj.get_references()[2]:
        if func not in seen:
            seen.add(func)
            todo.append(func.adj)
            if func.adj.has_unresolved_static_expressions:
                unresolved.add(func.key)
keys["unresolved"] = sorted(unresolved)
keys["callees"] = len(seen)
print(json.dumps(keys))
"""


def _keys(stage: Path, first: str, *integrators: str) -> dict[str, str]:
    proc = subprocess.run([sys.executable, "-c", KEYS, "-", str(stage), first, *integrators], capture_output=True,
                          text=True, check=True, env=dict(os.environ, WARP_RT_ALL_EFFECTS_KERNEL="0"))
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.subprocess
def test_camera_kernel_key_is_the_same_whatever_was_built_before():
    fresh = _keys(MIRROR, "none", "path", "raycast")
    assert fresh["unresolved"] == [] and fresh["callees"] > 100  # the walk did reach the light dispatch
    for first in ("whitted", "path"):
        assert _keys(MIRROR, first, "path", "raycast") == fresh


def _cache_entries(cache: Path) -> set[str]:
    return {p.name for p in cache.glob("*/*") if p.is_dir()}


def _cli(cache: Path, *argv: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, WARP_CACHE_PATH=str(cache), WARP_RT_ALL_EFFECTS_KERNEL="0")
    return subprocess.run([sys.executable, "-m", "warp_rt.cli", *argv], capture_output=True, text=True, env=env,
                          cwd=ROOT, check=True)


def _readme_render(cache: Path, out: Path) -> subprocess.CompletedProcess:
    """The README's render command (its kernels: path, every AOV), at a small size and sample count."""
    return _cli(cache, "render", str(CORNELL), "-o", str(out / "cornell.exr"), "--png", str(out / "cornell.png"),
                "--width", "24", "--height", "16", "--integrator", "path", "--spp", "2")


@pytest.mark.slow
@pytest.mark.subprocess
def test_second_render_and_render_after_warmup_compile_nothing(tmp_path):
    cache = tmp_path / "cache"
    first = _readme_render(cache, tmp_path)
    assert "compiling kernels" in first.stderr  # an empty cache: the first run compiles
    entries = _cache_entries(cache)
    assert entries
    second = _readme_render(cache, tmp_path)
    assert "compiling kernels" not in second.stderr and _cache_entries(cache) == entries
    # `warp-rt warmup` (no stage: the bundled Cornell box) into an empty cache warms the README's render
    warm_cache = tmp_path / "warm_cache"
    warmed = _cli(warm_cache, "warmup")
    assert "warmed" in warmed.stdout and "cornell_box.usda --integrator path" in warmed.stdout
    assert "lidar_demo.usda lidar --sensor /World/Car/Lidar --preset ouster_os1_32" in warmed.stdout
    entries = _cache_entries(warm_cache)
    after = _readme_render(warm_cache, tmp_path)
    assert "compiling kernels" not in after.stderr and _cache_entries(warm_cache) == entries
    # ... and the README's lidar scan (its files; the 3D screenshot left out)
    _cli(warm_cache, "lidar", str(ROOT / "stages" / "lidar_demo.usda"), "--sensor", "/World/Car/Lidar", "--preset",
         "ouster_os1_32", "--time", "12", "-o", str(tmp_path / "cloud.ply"), "--range-image", str(tmp_path / "r.exr"))
    assert (tmp_path / "cloud.ply").stat().st_size > 1000 and _cache_entries(warm_cache) == entries
