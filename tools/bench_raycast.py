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

import importlib
import math
from dataclasses import asdict, dataclass

import harness
import numpy as np
from harness import bumpy_sphere, once, peak_rss_bytes, rss_bytes, time_it

#: Camera distance from the sphere's centre [scene units] and vertical field of view [deg]:
#: the sphere (radius ~1) spans ~39 deg, so it covers all but the image corners.
EYE_DISTANCE = 3.0
VERTICAL_FOV_DEG = 30.0
#: Distances agree when |t_a - t_b| <= T_RELATIVE_TOLERANCE * t (float32 intersection round-off).
T_RELATIVE_TOLERANCE = 1e-4
#: Geometric normals agree within this angle [deg] (both come from the same triangle's edges).
NORMAL_TOLERANCE_DEG = 0.1
#: Module providing warp_rt's build_mesh / cast_rays_prebuilt (written by the renderer).
DEFAULT_API = "warp_rt.rendering.raycast_api"
#: Embree reports a miss as tfar = 1e37 (the ray's initial far distance) and primID = -1.
EMBREE_MISS_PRIM = -1


# ---------------------------------------------------------------------------
# Inputs: mesh (harness.bumpy_sphere) and rays
# ---------------------------------------------------------------------------


def make_rays(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole rays through pixel centres, row-major from the top-left pixel (harness.pinhole_rays)."""
    return harness.pinhole_rays(width, height, EYE_DISTANCE, VERTICAL_FOV_DEG)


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

    rss0 = rss_bytes()
    build_s, scene = once(build)
    rss1 = rss_bytes()
    scene.run(origins[:1024], dirs[:1024], output=1)  # warm-up
    timing = time_it(lambda: scene.run(origins, dirs, output=1), repeats, warmup=0)
    trace_s, res = timing.median, timing.result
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
    rss0 = rss_bytes()
    build_s, handle = once(lambda: api.build_mesh(points, triangles))
    rss1 = rss_bytes()
    warm_s, _ = once(lambda: api.cast_rays_prebuilt(handle, origins[:1024], dirs[:1024], threads))
    print(f"  warp_rt cast_rays warm-up (1024 rays, includes kernel compile/load): {warm_s:.2f} s")
    timing = time_it(lambda: api.cast_rays_prebuilt(handle, origins, dirs, threads), repeats, warmup=0)
    trace_s, res = timing.median, timing.result
    out = {k: np.asarray(v) for k, v in res.items()}
    delta = rss1 - rss0 if rss0 is not None and rss1 is not None else None
    label = "warp_rt cast_rays" + ("" if module_name == DEFAULT_API else f" ({module_name})")
    return Row(label, build_s, trace_s, len(origins), "rays", str(threads or "all"), delta), out



def make_scene(points: np.ndarray, triangles: np.ndarray, width: int, height: int):
    """A warp_rt Scene with the mesh drawn once and a camera matching ``make_rays``."""
    camera = harness.pinhole_camera((0.0, 0.0, EYE_DISTANCE), (0.0, 0.0, 0.0), VERTICAL_FOV_DEG, width / height,
                                    (1e-3, 1e6), "/Bench/Camera")
    return harness.instances_scene([harness.mesh_prototype("/Bench/Sphere", points, triangles)], [(0, np.eye(4))],
                                   cameras=[camera], source="<bench_raycast>", render_resolution=(width, height))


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
    rss0 = rss_bytes()
    try:  # the renderer caches one device scene per Scene: build it here to time it apart
        from warp_rt.rendering.device_scene import device_scene_for

        build_s, _ = once(lambda: device_scene_for(scene, settings.device))
    except ImportError:
        print("  (warp_rt.rendering.device_scene.device_scene_for not found: render build time not measured)")
    rss1 = rss_bytes()
    warm_s, _ = once(lambda: warp_rt.render(scene, settings.replace(width=16, height=16)))
    print(f"  warp_rt.render warm-up (16x16, includes kernel compile/load): {warm_s:.2f} s")
    timing = time_it(lambda: warp_rt.render(scene, settings), repeats, warmup=0)
    trace_s, film = timing.median, timing.result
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
    parser = harness.arg_parser(__doc__, repeats=5)
    parser.add_argument("--triangles", type=int, default=1_000_000, help="target triangle count (default 1e6)")
    parser.add_argument("--width", type=int, default=1024, help="image width [px] (default 1024)")
    parser.add_argument("--height", type=int, default=1024, help="image height [px] (default 1024)")
    parser.add_argument("--threads", type=int, default=None, help="warp_rt CPU threads (default: one per core)")
    parser.add_argument("--api", default=DEFAULT_API, help=f"module with build_mesh/cast_rays_prebuilt ({DEFAULT_API})")
    parser.add_argument("--skip-render", action="store_true", help="do not time warp_rt.render")
    args = harness.apply_quick(parser.parse_args(argv), triangles=10_000, width=64, height=64)
    for name in ("triangles", "width", "height", "repeats", "threads"):
        value = getattr(args, name)
        if value is not None and value <= 0:
            parser.error(f"--{name} must be a positive integer, got {value}")

    t_mesh, (points, triangles) = once(lambda: bumpy_sphere(args.triangles))
    origins, dirs = make_rays(args.width, args.height)
    mesh_bytes = points.nbytes + triangles.nbytes
    cores = harness.cpu_count()
    print(harness.load_line())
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

    def run_engine(label: str, result: tuple[Row, dict] | str) -> dict | None:
        """Print the engine's label; keep its row, or its one-line reason for being skipped."""
        print(label)
        if isinstance(result, str):
            notes.append(result)
            print("  " + result)
            return None
        rows.append(result[0])
        return result[1]

    warp = run_engine("warp_rt cast_rays ...",
                      bench_warp_api(args.api, points, triangles, origins, dirs, args.repeats, args.threads))
    if warp is not None:
        agree, bad_t, common = agreement(embree["t"], warp["t"].astype(np.float32))
        both = hits & np.isfinite(warp["t"])
        prim_same = float(np.mean(warp["prim"][both] == embree["prim"][both])) if both.any() else 0.0
        notes.append(
            f"cast_rays vs embree: hit/miss agree on {agree:.4%} of rays; |dt| > {T_RELATIVE_TOLERANCE:g} t on "
            f"{bad_t:.4%} of {common:,} common hits; same primitive on {prim_same:.4%}; "
            f"normals off by > {NORMAL_TOLERANCE_DEG:g} deg on {normal_mismatch(embree, warp, both):.4%}"
        )

    rendered = None if args.skip_render else run_engine(
        "warp_rt.render ...", bench_render(points, triangles, args.width, args.height, args.repeats, args.threads))
    if rendered is not None:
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
    return harness.finish(args, {"rows": [asdict(r) for r in rows], "notes": notes})


if __name__ == "__main__":
    raise SystemExit(main())
