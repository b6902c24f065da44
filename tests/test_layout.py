"""The package layout's rules, checked on the source and on what a process actually imports.

- ``warp_rt/device/`` holds device code only (``@wp.func``, ``@wp.struct``, ``@wp.kernel`` and the
  ``make_*`` factories that build them); host upload code lives in ``warp_rt/upload/``, which may
  import ``device`` but not the other way round.
- No back edges: ``device/materials.py`` knows nothing of ``Features``; the Film knows no writer
  (``exr``/``png`` import ``film``, never the reverse); rendering a Scene built in Python never loads
  ``pxr`` (nor the writers).
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "warp_rt"

#: Top-level host functions allowed in device/: Warp's one-time initialisation, and the generator of
#: the Sobol direction numbers the sampler embeds as a constant (run once at import), and the named tuple
#: of the scene query's three functions (device.query.make_scene_query returns it).
DEVICE_HOST_EXCEPTIONS = {("__init__.py", "init_warp"), ("sobol.py", "sobol_directions"), ("query.py", "SceneQuery")}

WP_DECORATORS = ("wp.func", "wp.kernel", "wp.struct")


def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(), filename=str(path))


def _imported_modules(path: Path, root: Path = ROOT) -> set[str]:
    """Absolute names of the warp_rt modules a file under ``root`` imports (at any depth, lazy imports
    included)."""
    pkg_parts = path.relative_to(root).with_suffix("").parts[:-1]  # the file's package
    names = set()
    for node in ast.walk(_tree(path)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(pkg_parts[: len(pkg_parts) - node.level + 1])
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names.add(mod)
            names.update(f"{mod}.{a.name}" for a in node.names)  # `from . import exr` imports a module
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return {n for n in names if n == "warp_rt" or n.startswith("warp_rt.")}


def _imports(path: Path, module: str, root: Path = ROOT) -> bool:
    return any(n == module or n.startswith(module + ".") for n in _imported_modules(path, root))


def test_device_holds_only_device_code():
    offenders = []
    for path in sorted((PKG / "device").glob("*.py")):
        for node in _tree(path).body:
            if not isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                continue
            decorated = any(ast.unparse(d).startswith(WP_DECORATORS) for d in node.decorator_list)
            factory = isinstance(node, ast.FunctionDef) and node.name.startswith("make_")
            if not (decorated or factory or (path.name, node.name) in DEVICE_HOST_EXCEPTIONS):
                offenders.append(f"{path.name}:{node.lineno} {node.name}")
    assert offenders == [], f"host code in warp_rt/device (move it to warp_rt/upload): {offenders}"


def test_import_directions():
    device_files = sorted((PKG / "device").glob("*.py"))
    assert device_files and all(not _imports(p, "warp_rt.upload") for p in device_files), \
        [p.name for p in device_files if _imports(p, "warp_rt.upload")]
    assert all(not _imports(p, "warp_rt.features") for p in device_files), \
        [p.name for p in device_files if _imports(p, "warp_rt.features")]
    film = PKG / "film.py"
    assert not _imports(film, "warp_rt.exr") and not _imports(film, "warp_rt.png")
    assert _imports(PKG / "exr.py", "warp_rt.film") and _imports(PKG / "png.py", "warp_rt.film")
    assert not _imports(PKG / "renderer.py", "warp_rt.usd")


@pytest.mark.parametrize("line", ["    from ..exr import write_exr", "    from .. import png",
                                  "    import warp_rt.exr", "    from ..upload import film"])
def test_import_checker_sees_lazy_and_relative_imports(tmp_path, line):
    """The checker above can fail: a lazy import inside a method, relative or absolute, is found."""
    probe = tmp_path / "warp_rt" / "device" / "probe.py"
    probe.parent.mkdir(parents=True)
    probe.write_text("class Film:\n    def write(self):\n    " + line + "\n")
    target = "warp_rt.upload" if "upload" in line else ("warp_rt.png" if "png" in line else "warp_rt.exr")
    assert _imports(probe, target, tmp_path)
    assert not _imports(probe, "warp_rt.features", tmp_path)


_RENDER_PY_SCENE = r"""
import json, sys
sys.path.insert(0, sys.argv[1])
import numpy as np
import warp_rt
from scene_builders import make_scene, point_light, quad_prototype, translate
scene = make_scene(prototypes=[quad_prototype(4.0)], placements=[(0, translate(0, 0, -1))],
                   lights=[point_light((0, 0, 3))])  # no camera: the automatic one frames the bounds
film = warp_rt.render(scene, warp_rt.RenderSettings(width=8, height=6, spp=1, integrator="raycast"))
print(json.dumps({"mean": float(film.beauty[..., :3].mean()),
                  "loaded": sorted(m for m in sys.modules if m.split(".")[0] in ("pxr", "OpenEXR")
                                   or m in ("warp_rt.usd", "warp_rt.exr", "warp_rt.png"))}))
"""


def test_rendering_a_python_scene_loads_no_pxr():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", _RENDER_PY_SCENE, str(ROOT / "tests")], env=env,
                         capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["mean"] > 0.0  # it rendered the lit quad
    assert result["loaded"] == []


def test_loading_a_stage_loads_no_warp():
    """Mitsuba's LLVM backend must not share a process with Warp: a stage loads without it."""
    code = ("import sys, warp_rt; s = warp_rt.load_stage('stages/cornell_box.usda'); "
            "print(len(s.instances.prototype), sorted(m for m in sys.modules if m.split('.')[0] == 'warp'))")
    out = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=str(ROOT)),
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "8 []"


@pytest.mark.parametrize("module", ["warp_rt.upload", "warp_rt.raycast_api"])
def test_upload_modules_import_without_pxr(module):
    code = f"import sys, {module}; print(sorted(m for m in sys.modules if m.split('.')[0] == 'pxr'))"
    out = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=str(ROOT)),
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "[]"


def test_ggx_albedo_literals_are_the_generators_output():
    """device.ggx_albedo embeds B_UP_AVG as a literal; upload.ggx_albedo derives it from B_UP_TABLE."""
    import numpy as np

    from warp_rt.device.ggx_albedo import B_UP_AVG, B_UP_TABLE
    from warp_rt.upload.ggx_albedo import row_averages, row_averages_f32

    assert B_UP_AVG.dtype == np.float32
    np.testing.assert_array_equal(B_UP_AVG, row_averages_f32(B_UP_TABLE))
    # the average of a constant table 1 is int_0^1 2 mu dmu = 1 (the Simpson rule is exact here)
    np.testing.assert_allclose(row_averages(np.ones_like(B_UP_TABLE)), 1.0, rtol=1e-12)
    assert np.all(B_UP_AVG <= row_averages(B_UP_TABLE))  # rounded down, never more than the true average
