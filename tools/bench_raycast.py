#!/usr/bin/env python
"""Ray-casting benchmark: warp_rt against Embree on the same triangles and the same rays.

A displaced UV sphere of ``--triangles`` triangles is seen by a pinhole camera of
``--width`` x ``--height`` pixels (one ray through each pixel centre; most rays
hit).  Timed, in one run:

* Embree (PyPI ``embreex``): BVH build (geometry upload + scene commit) and
  ``EmbreeScene.run``.  embreex traces on one thread (its ``run`` holds the GIL;
  its BVH build uses all cores through TBB).
* warp_rt's ray-cast API (``--api``, default ``warp_rt.rendering.raycast_api``):
  ``build_mesh(points, triangles)`` and ``cast_rays_prebuilt(handle, origins,
  dirs, threads)``, timed apart.  Skipped with a note when the module is absent.
* ``warp_rt.render`` of a hand-built Scene holding the mesh, with
  ``RenderSettings(integrator="raycast", spp=1)`` and every AOV; its rate is given
  in camera pixels per second (with spp 1 the raycast kernel traces one ray per
  pixel, the pixel-centre ray, and shades the beauty and all AOVs from it).

Trace times are medians over ``--repeats`` runs after one untimed warm-up (which
compiles Warp kernels).  Hits are cross-checked: hit/miss agreement and the
fraction of common hits with ``|t_warp - t_embree| > 1e-4 t``.

Usage::

    python tools/bench_raycast.py                       # 1M triangles, 1024 x 1024
    python tools/bench_raycast.py --triangles 100000 --width 256 --height 256 --repeats 3
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import resource
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: Camera distance from the sphere's centre [scene units] and vertical field of view [deg]:
#: the sphere (radius ~1) spans ~39 deg, so it covers all but the image corners.
EYE_DISTANCE = 3.0
VERTICAL_FOV_DEG = 30.0
#: Amplitude of the radial bumps (fraction of the radius): the BVH sees a non-trivial surface.
BUMP_AMPLITUDE = 0.03
#: Focal length of the warp_rt Camera [tenths of a scene unit]; only its ratio to the aperture matters.
FOCAL_LENGTH = 35.0
#: Distances agree when |t_a - t_b| <= T_RELATIVE_TOLERANCE * t (float32 intersection round-off).
T_RELATIVE_TOLERANCE = 1e-4
#: Geometric normals agree within this angle [deg] (both come from the same triangle's edges).
NORMAL_TOLERANCE_DEG = 0.1
#: Module providing warp_rt's build_mesh / cast_rays_prebuilt (written by the renderer).
DEFAULT_API = "warp_rt.rendering.raycast_api"
#: Embree reports a miss as tfar = 1e37 (the ray's initial far distance) and primID = -1.
EMBREE_MISS_PRIM = -1


# ---------------------------------------------------------------------------
# Inputs: mesh and rays
# ---------------------------------------------------------------------------


def make_mesh(target_triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """A bumpy UV sphere of radius ~1 with close to ``target_triangles`` triangles.

    ``n`` latitude bands and ``2n`` longitudes give ``4 n (n - 1)`` triangles (fans at
    the poles, two triangles per quad elsewhere), counter-clockwise seen from outside.

    Returns:
        points [V, 3] float32, triangles [T, 3] int32.
    """
    n = max(3, round((1.0 + math.sqrt(1.0 + target_triangles)) / 2.0))
    n_lon = 2 * n
    theta = np.pi * np.arange(1, n) / n  # interior rings, from the north pole (+Y)
    phi = 2.0 * np.pi * np.arange(n_lon) / n_lon
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    r = 1.0 + BUMP_AMPLITUDE * np.sin(7.0 * th) * np.cos(5.0 * ph)
    ring = np.stack([r * np.sin(th) * np.cos(ph), r * np.cos(th), -r * np.sin(th) * np.sin(ph)], -1)
    points = np.concatenate([[[0.0, 1.0, 0.0]], ring.reshape(-1, 3), [[0.0, -1.0, 0.0]]])
    south = len(points) - 1

    def vid(k: np.ndarray, j: np.ndarray) -> np.ndarray:  # ring k in [0, n-2], longitude j
        return 1 + k * n_lon + j % n_lon

    j = np.arange(n_lon)
    north_cap = np.stack([np.zeros(n_lon, int), vid(0, j), vid(0, j + 1)], -1)
    south_cap = np.stack([np.full(n_lon, south), vid(n - 2, j + 1), vid(n - 2, j)], -1)
    k, jj = np.meshgrid(np.arange(n - 2), j, indexing="ij")
    k, jj = k.ravel(), jj.ravel()
    a, b, c, d = vid(k, jj), vid(k + 1, jj), vid(k + 1, jj + 1), vid(k, jj + 1)
    bands = np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)])
    triangles = np.concatenate([north_cap, bands, south_cap]).astype(np.int32)
    return points.astype(np.float32), _orient_outward(points, triangles)


def _orient_outward(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Flip any triangle whose geometric normal points toward the centre (star-shaped mesh)."""
    p = points[triangles]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    inward = np.einsum("ij,ij->i", normal, p.mean(1)) < 0
    out = triangles.copy()
    out[inward] = out[inward][:, [0, 2, 1]]
    return np.ascontiguousarray(out)


def window(width: int, height: int) -> tuple[float, float]:
    """Half extents (x, y) of the image on the camera's z = -1 plane (tangents)."""
    half_y = math.tan(math.radians(VERTICAL_FOV_DEG) / 2.0)
    return half_y * width / height, half_y


def make_rays(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole rays through pixel centres, row-major from the top-left pixel.

    The eye is at (0, 0, EYE_DISTANCE) looking down -Z with +Y up (USD's camera frame,
    translated); pixel (i, j) maps to camera-space (sx, sy, -1) as in warp_rt.core.camera_model.

    Returns:
        origins [W*H, 3] float32, unit directions [W*H, 3] float32.
    """
    half_x, half_y = window(width, height)
    sx = -half_x + (np.arange(width) + 0.5) / width * 2.0 * half_x
    sy = half_y - (np.arange(height) + 0.5) / height * 2.0 * half_y
    gx, gy = np.meshgrid(sx, sy)  # [H, W]
    dirs = np.stack([gx, gy, -np.ones_like(gx)], -1).reshape(-1, 3)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    origins = np.tile(np.array([0.0, 0.0, EYE_DISTANCE]), (dirs.shape[0], 1))
    return np.ascontiguousarray(origins, np.float32), np.ascontiguousarray(dirs, np.float32)


# ---------------------------------------------------------------------------
# Measurement helpers
# ---------------------------------------------------------------------------


def current_rss_bytes() -> int | None:
    """Resident set size now (Linux /proc), or None where unavailable."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return None


def peak_rss_bytes() -> int:
    """High-water mark of the resident set size (ru_maxrss is KiB on Linux, bytes on macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak if sys.platform == "darwin" else peak * 1024)


def timed(fn: Callable[[], object]) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def median_time(fn: Callable[[], object], repeats: int) -> tuple[float, object]:
    """Median wall time [s] of ``repeats`` calls, and the last result."""
    times, out = [], None
    for _ in range(repeats):
        t, out = timed(fn)
        times.append(t)
    return statistics.median(times), out


@dataclass
class Row:
    """One line of the results table."""

    engine: str
    build_s: float | None
    trace_s: float
    items: int  # rays (or pixels) per trace
    unit: str  # "rays" or "pixels"
    threads: str
    build_rss_bytes: int | None = None


def normal_mismatch(ref: dict, other: dict, both: np.ndarray) -> float:
    """Fraction of common hits whose geometric normals differ by more than NORMAL_TOLERANCE_DEG.

    Orientation is ignored (engines differ in the sign convention of Ng).
    """
    if not both.any() or "normal" not in other:
        return 0.0
    a = np.asarray(ref["normal"], np.float64)[both]
    b = np.asarray(other["normal"], np.float64)[both]
    cos = np.abs(np.einsum("ij,ij->i", a, b)) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-30)
    return float(np.mean(cos < math.cos(math.radians(NORMAL_TOLERANCE_DEG))))


def agreement(t_ref: np.ndarray, t_other: np.ndarray) -> tuple[float, float, int]:
    """(hit/miss agreement, fraction of common hits with |dt| > tol * t, common hits)."""
    hit_ref, hit_other = np.isfinite(t_ref), np.isfinite(t_other)
    both = hit_ref & hit_other
    dt = np.abs(t_ref[both] - t_other[both])
    bad = dt > T_RELATIVE_TOLERANCE * t_ref[both]
    return float(np.mean(hit_ref == hit_other)), float(bad.mean()) if both.any() else 0.0, int(both.sum())


# ---------------------------------------------------------------------------
# Engines
# ---------------------------------------------------------------------------


def bench_embree(points, triangles, origins, dirs, repeats) -> tuple[Row, dict]:
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    def build():
        scene = rtcore_scene.EmbreeScene()
        TriangleMesh(scene, points, triangles)
        scene.run(origins[:1], dirs[:1])  # the first query commits the scene (builds the BVH)
        return scene

    rss0 = current_rss_bytes()
    build_s, scene = timed(build)
    rss1 = current_rss_bytes()
    scene.run(origins[:1024], dirs[:1024], output=1)  # warm-up
    trace_s, res = median_time(lambda: scene.run(origins, dirs, output=1), repeats)
    hit = res["primID"] != EMBREE_MISS_PRIM
    out = {
        "t": np.where(hit, res["tfar"], np.inf).astype(np.float32),
        "prim": res["primID"].astype(np.int32),
        "normal": res["Ng"],
    }
    delta = rss1 - rss0 if rss0 is not None and rss1 is not None else None
    return Row("embree (embreex)", build_s, trace_s, len(origins), "rays", "1 (build: all)", delta), out


def init_warp() -> None:
    """Load Warp (quietly) before any RSS baseline, so its runtime is not counted as BVH memory."""
    try:
        import warp as wp
    except ImportError:
        return
    wp.config.quiet = True
    wp.init()


def bench_warp_api(module_name, points, triangles, origins, dirs, repeats, threads) -> tuple[Row, dict] | str:
    """warp_rt's ray-cast API; returns a one-line reason instead when it is unavailable."""
    try:
        api = importlib.import_module(module_name)
    except ImportError as err:
        return f"{module_name} not importable ({err}); warp_rt cast_rays row skipped"
    init_warp()
    missing = [n for n in ("build_mesh", "cast_rays_prebuilt") if not hasattr(api, n)]
    if missing:
        return f"{module_name} lacks {', '.join(missing)}; warp_rt cast_rays row skipped"
    rss0 = current_rss_bytes()
    build_s, handle = timed(lambda: api.build_mesh(points, triangles))
    rss1 = current_rss_bytes()
    warm_s, _ = timed(lambda: api.cast_rays_prebuilt(handle, origins[:1024], dirs[:1024], threads))
    print(f"  warp_rt cast_rays warm-up (1024 rays, includes kernel compile/load): {warm_s:.2f} s")
    trace_s, res = median_time(lambda: api.cast_rays_prebuilt(handle, origins, dirs, threads), repeats)
    out = {k: np.asarray(v) for k, v in res.items()}
    delta = rss1 - rss0 if rss0 is not None and rss1 is not None else None
    label = "warp_rt cast_rays" + ("" if module_name == DEFAULT_API else f" ({module_name})")
    return Row(label, build_s, trace_s, len(origins), "rays", str(threads or "all"), delta), out


def make_scene(points: np.ndarray, triangles: np.ndarray, width: int, height: int):
    """A warp_rt Scene with the mesh drawn once and a camera matching ``make_rays``."""
    from warp_rt.core.scene import (
        DEFAULT_MATERIAL,
        AnalyticShapes,
        Camera,
        Instances,
        MeshPrototype,
        Scene,
        StageMetrics,
        WarningLog,
    )

    half_x, half_y = window(width, height)
    camera_to_world = np.eye(4)
    camera_to_world[2, 3] = EYE_DISTANCE
    camera = Camera(
        path="/Bench/Camera",
        camera_to_world=camera_to_world,
        focal_length=FOCAL_LENGTH,
        horizontal_aperture=2.0 * half_x * FOCAL_LENGTH,
        vertical_aperture=2.0 * half_y * FOCAL_LENGTH,
        clipping_range=(1e-3, 1e6),
    )
    mesh = MeshPrototype(
        path="/Bench/Sphere",
        points=points,
        triangles=triangles,
        corner_normals=None,
        triangle_materials=np.zeros(len(triangles), np.int32),
    )
    instances = Instances(
        prototype=np.zeros(1, np.int32),
        object_to_world=np.eye(4)[None],
        instance_id=np.ones(1, np.uint32),
        semantic_id=np.zeros(1, np.uint32),
    )
    return Scene(
        source="<bench_raycast>",
        time=0.0,
        metrics=StageMetrics(meters_per_unit=1.0, up_axis="Y"),
        materials=(DEFAULT_MATERIAL,),
        prototypes=(mesh,),
        instances=instances,
        shapes=AnalyticShapes.empty(),
        lights=(),
        cameras=(camera,),
        semantic_labels=("",),
        instance_paths={1: ("/Bench/Sphere", -1)},
        warnings=WarningLog(),
        render_resolution=(width, height),
    )


def bench_render(points, triangles, width, height, repeats, threads) -> tuple[Row, dict] | str:
    try:
        import warp_rt
        from warp_rt.core.settings import RenderSettings
    except ImportError as err:
        return f"warp_rt not importable ({err}); render row skipped"
    init_warp()
    scene = make_scene(points, triangles, width, height)
    settings = RenderSettings(width=width, height=height, spp=1, integrator="raycast", threads=threads)
    build_s = None
    rss0 = current_rss_bytes()
    try:  # the renderer caches one device scene per Scene: build it here to time it apart
        from warp_rt.rendering.renderer import device_scene_for

        build_s, _ = timed(lambda: device_scene_for(scene, settings.device))
    except ImportError:
        print("  (warp_rt.rendering.renderer.device_scene_for not found: render build time not measured)")
    rss1 = current_rss_bytes()
    warm_s, _ = timed(lambda: warp_rt.render(scene, settings.replace(width=16, height=16)))
    print(f"  warp_rt.render warm-up (16x16, includes kernel compile/load): {warm_s:.2f} s")
    trace_s, film = median_time(lambda: warp_rt.render(scene, settings), repeats)
    out = {"t": np.asarray(film.aovs["distance_to_camera"], np.float32).reshape(-1)}
    delta = rss1 - rss0 if rss0 is not None and rss1 is not None and build_s is not None else None
    row = Row("warp_rt.render (all AOVs)", build_s, trace_s, width * height, "pixels", str(threads or "all"), delta)
    return row, out


# ---------------------------------------------------------------------------
# Report
# ---------------------------------------------------------------------------


def print_table(rows: list[Row], reference: Row) -> None:
    def fmt(v: float | None, spec: str) -> str:
        return "-" if v is None else format(v, spec)

    header = (
        f"{'engine':40} {'build [s]':>9} {'trace [s]':>9} {'M/s':>8} {'unit':>6} {'vs embree':>9} "
        f"{'threads':>14} {'build RSS':>10}"
    )
    print(header)
    print("-" * len(header))
    ref_rate = reference.items / reference.trace_s
    for row in rows:
        rate = row.items / row.trace_s
        rss = "-" if row.build_rss_bytes is None else f"{row.build_rss_bytes / 2**20:.0f} MiB"
        print(
            f"{row.engine:40} {fmt(row.build_s, '9.3f')} {row.trace_s:9.3f} {rate / 1e6:8.2f} {row.unit:>6} "
            f"{rate / ref_rate:9.2f} {row.threads:>14} {rss:>10}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="warp_rt vs Embree ray casting on one mesh (not a test).")
    parser.add_argument("--triangles", type=int, default=1_000_000, help="target triangle count (default 1e6)")
    parser.add_argument("--width", type=int, default=1024, help="image width [px] (default 1024)")
    parser.add_argument("--height", type=int, default=1024, help="image height [px] (default 1024)")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per engine; medians quoted (default 5)")
    parser.add_argument("--threads", type=int, default=None, help="warp_rt CPU threads (default: one per core)")
    parser.add_argument("--api", default=DEFAULT_API, help=f"module with build_mesh/cast_rays_prebuilt ({DEFAULT_API})")
    parser.add_argument("--skip-render", action="store_true", help="do not time warp_rt.render")
    args = parser.parse_args(argv)
    for name in ("triangles", "width", "height", "repeats", "threads"):
        value = getattr(args, name)
        if value is not None and value <= 0:
            parser.error(f"--{name} must be a positive integer, got {value}")

    t_mesh, (points, triangles) = timed(lambda: make_mesh(args.triangles))
    origins, dirs = make_rays(args.width, args.height)
    mesh_bytes = points.nbytes + triangles.nbytes
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(
        f"mesh: {len(triangles):,} triangles, {len(points):,} vertices ({mesh_bytes / 2**20:.1f} MiB as float32/int32, "
        f"{t_mesh:.2f} s to make); rays: {args.width}x{args.height} = {len(origins):,}; "
        f"repeats {args.repeats} (medians); {cores} cores"
    )

    print("embree ...")
    embree_row, embree = bench_embree(points, triangles, origins, dirs, args.repeats)
    rows = [embree_row]
    hits = np.isfinite(embree["t"])
    print(f"  embree: {hits.mean():.1%} of rays hit")
    notes = []

    print("warp_rt cast_rays ...")
    result = bench_warp_api(args.api, points, triangles, origins, dirs, args.repeats, args.threads)
    if isinstance(result, str):
        notes.append(result)
        print("  " + result)
    else:
        row, warp = result
        rows.append(row)
        agree, bad_t, common = agreement(embree["t"], warp["t"].astype(np.float32))
        both = hits & np.isfinite(warp["t"])
        prim_same = float(np.mean(warp["prim"][both] == embree["prim"][both])) if both.any() else 0.0
        notes.append(
            f"cast_rays vs embree: hit/miss agree on {agree:.4%} of rays; |dt| > {T_RELATIVE_TOLERANCE:g} t on "
            f"{bad_t:.4%} of {common:,} common hits; same primitive on {prim_same:.4%}; "
            f"normals off by > {NORMAL_TOLERANCE_DEG:g} deg on {normal_mismatch(embree, warp, both):.4%}"
        )

    if not args.skip_render:
        print("warp_rt.render ...")
        result = bench_render(points, triangles, args.width, args.height, args.repeats, args.threads)
        if isinstance(result, str):
            notes.append(result)
            print("  " + result)
        else:
            row, rendered = result
            rows.append(row)
            agree, bad_t, common = agreement(embree["t"], rendered["t"])
            notes.append(
                f"render distance_to_camera vs embree t: hit/miss agree on {agree:.4%} of pixels; "
                f"|dt| > {T_RELATIVE_TOLERANCE:g} t on {bad_t:.4%} of {common:,} common hits"
            )

    print()
    print_table(rows, embree_row)
    print()
    for note in notes:
        print(note)
    print(
        "embreex traces on one thread (its run() holds the GIL); 'vs embree' compares wall-clock rates as run. "
        "render counts pixels: at spp 1 its raycast kernel casts one ray per pixel and writes beauty and every AOV from it."
    )
    print(
        f"peak RSS of this process: {peak_rss_bytes() / 2**20:.0f} MiB; mesh arrays: {mesh_bytes / 2**20:.1f} MiB; "
        "'build RSS' = resident-set growth across each build (tracemalloc-free estimate of its BVH + copies)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
