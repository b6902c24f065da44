"""The package layout's rules, checked on the source and on what a process actually imports.

The layout is by pipeline stage (see warp_rt/rendering/__init__.py and the architecture page):
``core`` (plain host data) <- ``geometry`` (numpy geometry) <- ``usd`` (the only pxr code);
``core`` <- ``rendering`` (the render core, one folder per concept) <- the applications (``sensors``,
``datasets``, ``cost``, ``debug``) <- ``cli``; ``output`` (writers) knows only ``core``.

- Device code lives in a ``device`` folder or a ``device.py`` module: ``@wp.func``, ``@wp.struct``,
  ``@wp.kernel`` and the ``make_*`` factories that build them, nothing that runs on the host.
- No import circle anywhere in ``warp_rt``, imports inside functions included.
- No back edges: device code knows nothing of ``Features``; the Film knows no writer; rendering a Scene
  built in Python never loads ``pxr`` (nor the writers).
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from paths import REPO

ROOT = REPO
PKG = ROOT / "warp_rt"

#: Top-level host functions allowed in device code: Warp's one-time initialisation, the generator of
#: the Sobol direction numbers the sampler embeds as a constant (run once at import), and the named tuple
#: of the scene query's three functions (make_scene_query returns it).
DEVICE_HOST_EXCEPTIONS = {("__init__.py", "init_warp"), ("sobol.py", "sobol_directions"), ("query.py", "SceneQuery")}

#: Which top-level parts of warp_rt each part may import (itself always).  ``warp_rt`` is the facade, which
#: only ``cli`` may import.  Among the applications, the cost study runs the camera sensor and the lidar's
#: view draws with the ray debugger's scene meshes.
ALLOWED = {
    "core": set(),
    "geometry": {"core"},
    "usd": {"core", "geometry"},
    "output": {"core"},
    "io": {"core", "output"},  # robotics formats (ROS 2 MCAP, KITTI): writers like output's, named by the API
    "rendering": {"core", "geometry", "output"},
    "sensors": {"core", "geometry", "usd", "rendering", "output", "debug", "io"},
    "datasets": {"core", "geometry", "usd", "rendering", "output", "sensors", "io"},
    "cost": {"core", "geometry", "usd", "rendering", "output", "sensors", "io"},
    "debug": {"core", "geometry", "usd", "rendering", "output", "io"},
    "live": {"core", "geometry", "usd", "rendering", "output", "io", "sensors"},
    "cli": {"core", "geometry", "usd", "rendering", "output", "io", "sensors", "datasets", "cost", "debug", "live"},
}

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


def _device_files() -> list[Path]:
    """Every device module: a file in a ``device`` folder or named ``device.py``."""
    return sorted(p for p in PKG.rglob("*.py")
                  if "device" in p.relative_to(PKG).parts[:-1] or p.name == "device.py")


def test_device_holds_only_device_code():
    offenders = []
    files = _device_files()
    assert len(files) >= 20, files  # the rule sees the device code
    for path in files:
        for node in _tree(path).body:
            if not isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                continue
            decorated = any(ast.unparse(d).startswith(WP_DECORATORS) for d in node.decorator_list)
            factory = isinstance(node, ast.FunctionDef) and node.name.startswith("make_")
            if not (decorated or factory or (path.name, node.name) in DEVICE_HOST_EXCEPTIONS):
                offenders.append(f"{path.relative_to(PKG)}:{node.lineno} {node.name}")
    assert offenders == [], f"host code in device modules (move it beside them, to an upload module): {offenders}"


def _module_name(path: Path, root: Path = ROOT) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """Module -> the warp_rt modules it imports, lazy imports included.  ``from pkg import a`` counts the
    submodule ``pkg.a`` when there is one, else ``pkg``; a module's own ancestor packages are implied by
    Python and not counted."""
    pkg = root / "warp_rt"
    modules = {_module_name(p, root): p for p in pkg.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        is_pkg = path.name == "__init__.py"
        here = name.split(".") if is_pkg else name.split(".")[:-1]
        targets = set()
        for node in ast.walk(_tree(path)):
            if isinstance(node, ast.ImportFrom):
                mod = ".".join(here[: len(here) - node.level + 1] + ([node.module] if node.module else [])) \
                    if node.level else (node.module or "")
                for a in node.names:
                    targets.add(f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod)
            elif isinstance(node, ast.Import):
                targets.update(a.name for a in node.names)
        ancestors = {".".join(name.split(".")[:k]) for k in range(1, name.count(".") + 1)}
        graph[name] = {t for t in targets if t in modules} - ancestors - {name}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle():
    cycles = _cycles(_import_graph())
    assert cycles == [], cycles


def test_cycle_checker_finds_a_lazy_circle(tmp_path):
    """The checker above can fail: a circle closed by an import inside a function is found."""
    pkg = tmp_path / "warp_rt"
    (pkg / "core").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "core" / "__init__.py").write_text("")
    (pkg / "core" / "a.py").write_text("from . import b\n")
    (pkg / "core" / "b.py").write_text("def f():\n    from .a import x\n")
    assert _cycles(_import_graph(tmp_path)) == [["warp_rt.core.a", "warp_rt.core.b"]]


def test_import_directions():
    """core <- geometry <- usd; core <- rendering <- applications <- cli (ALLOWED), lazy imports included."""
    offenders = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG).parts
        if len(rel) == 1:  # the facade (warp_rt/__init__.py)
            continue
        part = rel[0]
        assert part in ALLOWED, f"{part}: a new top-level part of warp_rt needs its place in ALLOWED"
        for n in _imported_modules(path):
            other = n.split(".")[1] if n.count(".") else None
            if other is None:
                if part != "cli":  # the commands may use the facade; nothing below them does
                    offenders.append(f"{'/'.join(rel)} imports the facade warp_rt")
            elif other != part and other not in ALLOWED[part] and other in ALLOWED:
                offenders.append(f"{'/'.join(rel)} -> {n}")
    assert offenders == [], offenders
    device_files = _device_files()
    assert all(not _imports(p, "warp_rt.rendering.features") for p in device_files), \
        [p.name for p in device_files if _imports(p, "warp_rt.rendering.features")]
    film = PKG / "core" / "film.py"
    assert not _imports(film, "warp_rt.output")
    assert _imports(PKG / "output" / "exr.py", "warp_rt.core.film")
    assert _imports(PKG / "output" / "png.py", "warp_rt.core.film")


@pytest.mark.parametrize("line", ["    from .exr import write_exr", "    from . import png",
                                  "    import warp_rt.output.exr", "    from .upload import film"])
def test_import_checker_sees_lazy_and_relative_imports(tmp_path, line):
    """The checker above can fail: a lazy import inside a method, relative or absolute, is found."""
    probe = tmp_path / "warp_rt" / "output" / "probe.py"
    probe.parent.mkdir(parents=True)
    probe.write_text("class Film:\n    def write(self):\n    " + line + "\n")
    target = "warp_rt.output.upload" if "upload" in line else ("warp_rt.output.png" if "png" in line else "warp_rt.output.exr")
    assert _imports(probe, target, tmp_path)
    assert not _imports(probe, "warp_rt.rendering.features", tmp_path)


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
                                   or m in ("warp_rt.usd", "warp_rt.output.exr", "warp_rt.output.png"))}))
"""


@pytest.mark.subprocess
def test_rendering_a_python_scene_loads_no_pxr():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", _RENDER_PY_SCENE, str(ROOT / "tests")], env=env,
                         capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["mean"] > 0.0  # it rendered the lit quad
    assert result["loaded"] == []


@pytest.mark.subprocess
def test_loading_a_stage_loads_no_warp():
    """Mitsuba's LLVM backend must not share a process with Warp: a stage loads without it."""
    code = ("import sys, warp_rt; s = warp_rt.load_stage('stages/cornell_box.usda'); "
            "print(len(s.instances.prototype), sorted(m for m in sys.modules if m.split('.')[0] == 'warp'))")
    out = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=str(ROOT)),
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "8 []"


@pytest.mark.subprocess
@pytest.mark.parametrize("module", ["warp_rt.rendering.device_scene", "warp_rt.rendering.raycast_api"])
def test_upload_modules_import_without_pxr(module):
    code = f"import sys, {module}; print(sorted(m for m in sys.modules if m.split('.')[0] == 'pxr'))"
    out = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=str(ROOT)),
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "[]"


def test_ggx_albedo_literals_are_the_generators_output():
    """device.ggx_albedo embeds B_UP_AVG as a literal; upload.ggx_albedo derives it from B_UP_TABLE."""
    import numpy as np

    from warp_rt.rendering.materials.device.ggx_albedo import B_UP_AVG, B_UP_TABLE
    from warp_rt.rendering.materials.ggx_albedo import row_averages, row_averages_f32

    assert B_UP_AVG.dtype == np.float32
    np.testing.assert_array_equal(B_UP_AVG, row_averages_f32(B_UP_TABLE))
    # the average of a constant table 1 is int_0^1 2 mu dmu = 1 (the Simpson rule is exact here)
    np.testing.assert_allclose(row_averages(np.ones_like(B_UP_TABLE)), 1.0, rtol=1e-12)
    assert np.all(B_UP_AVG <= row_averages(B_UP_TABLE))  # rounded down, never more than the true average


#: Test folders that do not mirror a package: the repository's own rules (layout, docs, tools, assets,
#: stages) and the stability suite, whose hard cases and bad inputs cut across every package.
CROSS_CUTTING_TESTS = ("project", "stability")


def test_tests_mirror_the_package_tree():
    """A test of ``warp_rt/a/b/...`` lives in ``tests/a/b/``: a newcomer finds a module's tests by its path.
    Only shared helpers (imported by bare name) sit at the root of tests/."""
    tests = ROOT / "tests"
    misplaced = []
    for path in sorted(tests.rglob("test_*.py")):
        folder = path.parent.relative_to(tests)
        if folder.parts and folder.parts[0] in CROSS_CUTTING_TESTS:
            continue
        if not folder.parts or not (PKG / folder).is_dir() or not (PKG / folder / "__init__.py").exists():
            misplaced.append(str(path.relative_to(ROOT)))
    assert not misplaced, f"test files outside a folder that mirrors a warp_rt package: {misplaced}"
    no_init = [str(d.relative_to(ROOT)) for d in tests.rglob("*") if d.is_dir() and d.name != "__pycache__"
               and d.name != "data" and "data" not in d.relative_to(tests).parts and any(d.glob("test_*.py"))
               and not (d / "__init__.py").exists()]
    assert not no_init, f"test folders without __init__.py (two test_x.py files would clash): {no_init}"


#: The longest a module of warp_rt may grow: past it, a module holds more than one concept.
MAX_MODULE_LINES = 800


def test_no_module_is_over_800_lines():
    long = {str(p.relative_to(ROOT)): n for p in sorted(PKG.rglob("*.py"))
            if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}
    assert not long, f"modules over {MAX_MODULE_LINES} lines (split them by concept): {long}"
