"""Record the ray segments of chosen pixels: the render's own rays, as numpy arrays.

``trace_pixels`` renders the image once with recording on (``Features.record``) and
keeps, for every chosen pixel, the segments the integrator traced for it (same
random numbers, same decisions as a plain render; recording changes no pixel).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ..core.camera_model import CameraModel
from ..core.errors import SettingsError
from ..core.scene import Scene
from ..core.settings import RenderSettings

#: Segment kind names, indexed by the recorded ``kind`` (warp_rt.rendering.record.device.SEGMENT_KINDS).
SEGMENT_KINDS = ("camera", "shadow", "reflection", "refraction", "glossy", "diffuse", "light_sample")
KIND_INDEX = {name: i for i, name in enumerate(SEGMENT_KINDS)}
#: Kinds that end a path at a light (they spawn nothing): never the parent of another segment.
LIGHT_KINDS = (KIND_INDEX["shadow"], KIND_INDEX["light_sample"])

#: Segment flags (warp_rt.rendering.record.device).
FLAG_BLOCKED = 1  # a shadow / light-sample ray that something occluded
FLAG_MISS = 2  # a ray that left the scene

#: Rows reserved per sample and pixel.  A Whitted sample on a scene with a few lights
#: and a glass object needs ~100 (shadow rays at every hit of a reflection/refraction tree);
#: more is reported as ``truncated``.
SEGMENTS_PER_SAMPLE = 512
#: Upper bound of rows per pixel whatever the spp (a pixel's arrays stay below ~6 MiB).
MAX_SEGMENTS_PER_PIXEL = 65536

#: Per-segment arrays of a pixel's record: name -> (dtype, columns; 0 for an [N] array).
SEGMENT_FIELDS = {
    "origin": (np.float32, 3), "end": (np.float32, 3), "kind": (np.int32, 0), "instance_id": (np.uint32, 0),
    "normal": (np.float32, 3), "weight": (np.float32, 3), "contribution": (np.float32, 3), "depth": (np.int32, 0),
    "sample": (np.int32, 0), "flags": (np.int32, 0),
}


@dataclass(frozen=True, eq=False)
class RayRecords:
    """The recorded segments of some pixels of one render.

    Attributes:
        pixels: the (x, y) pixels recorded, in order (x right, y down, from the top-left).
        rays: one dict per pixel, with [N, 3] float32 ``origin``, ``end``, ``normal``,
            ``weight``, ``contribution`` and [N] ``kind``, ``instance_id`` (uint32),
            ``depth``, ``sample``, ``flags`` (see :mod:`warp_rt.rendering.record.device`), plus
            ``pixel`` (x, y) and ``truncated`` (bool: more segments than were kept).
        values: [P, 4] float32 linear RGBA of each recorded pixel in the render.
        settings: the validated settings of the render.
        width, height: image size [pixels].
        camera_path: prim path of the camera rendered ("" for the automatic camera).
        camera: the camera model the render used (for the frustum in the 3D view).
        scene_radius: length of the scene bounds' diagonal [scene units] (miss rays are
            drawn 1.5 times this long).
    """

    pixels: tuple[tuple[int, int], ...]
    rays: list[dict]
    values: np.ndarray
    settings: RenderSettings
    width: int
    height: int
    camera_path: str
    camera: CameraModel
    scene_radius: float

    @property
    def num_segments(self) -> int:
        return int(sum(len(r["kind"]) for r in self.rays))

    def concatenated(self) -> dict[str, np.ndarray]:
        """All pixels' segments in one set of arrays, plus [N] ``pixel_index`` (into ``pixels``)."""
        out = {}
        for name, (dtype, width) in SEGMENT_FIELDS.items():
            parts = [np.asarray(r[name], dtype) for r in self.rays]
            out[name] = np.concatenate(parts) if parts else np.zeros((0, width) if width else 0, dtype)
        sizes = [len(r["kind"]) for r in self.rays]
        out["pixel_index"] = np.repeat(np.arange(len(sizes), dtype=np.int32), sizes)
        return out

    def without_rays(self) -> RayRecords:
        """The same render with no pixel recorded (the scene view alone)."""
        return RayRecords((), [], np.zeros((0, 4), np.float32), self.settings, self.width, self.height,
                          self.camera_path, self.camera, self.scene_radius)


def sample_pixels(width: int, height: int, n: int, seed: int = 0) -> list[tuple[int, int]]:
    """``n`` distinct pixels drawn uniformly from a ``width`` x ``height`` image.

    Returns:
        (x, y) pairs in scanline order (deterministic for a seed).

    Raises:
        SettingsError: n is not in [1, width * height].
    """
    if width <= 0 or height <= 0:
        raise SettingsError(f"image size must be positive, got {width}x{height}")
    if not (isinstance(n, (int, np.integer)) and 1 <= n <= width * height):
        raise SettingsError(f"--random-pixels must be in 1..{width * height} for a {width}x{height} image, got {n!r}")
    rng = np.random.default_rng(seed)
    flat = np.sort(rng.choice(width * height, size=int(n), replace=False))
    return [(int(i % width), int(i // width)) for i in flat]


def check_pixels(pixels: Iterable[Sequence[int]], width: int, height: int) -> tuple[tuple[int, int], ...]:
    """The pixels as (x, y) int pairs without repeats, in order.

    Raises:
        SettingsError: no pixel, or one outside the image (names it).
    """
    out: dict[tuple[int, int], None] = {}
    for p in pixels:
        if len(p) != 2:
            raise SettingsError(f"--pixel wants two integers X Y, got {tuple(p)!r}")
        x, y = p
        if not (float(x).is_integer() and float(y).is_integer()):
            raise SettingsError(f"--pixel {x} {y}: coordinates must be integers")
        x, y = int(x), int(y)
        if not (0 <= x < width and 0 <= y < height):
            raise SettingsError(
                f"--pixel {x} {y}: outside the {width}x{height} image (x in 0..{width - 1}, y in 0..{height - 1})"
            )
        out[(x, y)] = None
    if not out:
        raise SettingsError("rays: no pixel to record (give --pixel X Y or --random-pixels N)")
    return tuple(out)


def trace_pixels(
    scene: Scene, pixels: Iterable[Sequence[int]], settings: RenderSettings | None = None,
    max_segments: int | None = None,
) -> RayRecords:
    """Render ``scene`` once and record every ray segment traced for ``pixels``.

    Args:
        scene: the host scene (``warp_rt.load_stage``).
        pixels: (x, y) pairs (x right, y down from the top-left pixel), e.g. from
            :func:`sample_pixels`.  Repeats are dropped.
        settings: the render settings (integrator, spp, seed, resolution, camera...).
        max_segments: rows kept per pixel; None: ``SEGMENTS_PER_SAMPLE`` per sample
            (at most ``MAX_SEGMENTS_PER_PIXEL``).  Pixels with more are flagged ``truncated``.

    Returns:
        The records, with the rendered values of the pixels.

    Raises:
        SettingsError: bad settings, or a pixel outside the image.
    """
    from ..rendering.plan import plan_render, resolve_resolution
    from ..rendering.renderer import execute

    settings = (settings or RenderSettings()).validate()
    width, height = resolve_resolution(scene, settings)
    chosen = check_pixels(pixels, width, height)
    if max_segments is None:
        max_segments = min(SEGMENTS_PER_SAMPLE * settings.spp, MAX_SEGMENTS_PER_PIXEL)
    if not (isinstance(max_segments, int) and max_segments > 0):
        raise SettingsError(f"--max-segments must be a positive integer, got {max_segments!r}")
    plan = plan_render(scene, settings, None, record_pixels=list(chosen), max_segments=max_segments)
    camera, model = plan.camera, plan.model  # the frustum of the 3D view: the camera the render used
    film = execute(plan)
    values = np.array([film.beauty[y, x] for x, y in chosen], np.float32).reshape(-1, 4)
    lo, hi = scene.bounds()
    return RayRecords(
        pixels=chosen,
        rays=film.rays,
        values=values,
        settings=settings.replace(width=width, height=height),
        width=width,
        height=height,
        camera_path=str(film.metadata.get("camera", camera.path)),
        camera=model,
        scene_radius=float(np.linalg.norm(hi - lo)),
    )


def summary_table(records: RayRecords) -> str:
    """A text table: per pixel, its value, segments by kind, blocked light rays, truncation."""
    counts = [np.bincount(r["kind"], minlength=len(SEGMENT_KINDS)) for r in records.rays]
    shown = [k for k in range(len(SEGMENT_KINDS)) if k == 0 or any(c[k] for c in counts)]
    head = ["pixel", "R", "G", "B", "segments"] + [SEGMENT_KINDS[k] for k in shown] + ["blocked", "missed",
                                                                                       "truncated"]
    rows = []
    for (x, y), r, value, c in zip(records.pixels, records.rays, records.values, counts):
        blocked = int(np.count_nonzero(r["flags"] & FLAG_BLOCKED))
        missed = int(np.count_nonzero(r["flags"] & FLAG_MISS))
        rows.append([f"{x},{y}", *(f"{v:.4g}" for v in value[:3]), str(len(r["kind"])),
                     *(str(int(c[k])) for k in shown), str(blocked), str(missed), "yes" if r["truncated"] else "no"])
    widths = [max(len(h), *(len(row[i]) for row in rows)) if rows else len(h) for i, h in enumerate(head)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(row, widths)) for row in rows]
    return "\n".join(lines)
