"""Tiled rendering: images larger than memory, rendered in bands of rows and written as a tiled EXR.

``warp-rt render --tile N`` (API: :func:`render_tiled`) renders the image N rows at
a time.  The loop lives outside the kernels:

* The camera kernel (warp_rt.rendering.integrators.shell) takes ``row0`` and the full image's
  camera, and computes its pixel as ``(row0 + tid row, tid column)``: the camera ray
  and the per-pixel random seed of a pixel are the same whichever band it is in, so a
  tiled image equals the untiled one bit for bit (AOVs and beauty; every integrator
  renders in passes, and each band runs the untiled render's pass schedule, so even the
  float sums are added in the same order).
* The film of one band is allocated once; the kernels write ``film.x[row0 + r, c]``,
  so they get views of the band buffers whose row 0 lies ``y0`` rows before the
  band (:func:`band_view`): rows ``[y0, y0 + N)`` of the view are the band.  The
  kernels never touch another row.
* Each finished band is converted to its EXR planes (half beauty, float AOVs, uint
  ids, as ``warp_rt.output.exr`` does) and copied into memory-mapped plane files in a
  temporary folder next to the output; at the end OpenEXR writes a *tiled* EXR
  (``N x N`` tiles) from those maps.  The maps are file-backed, so resident memory
  stays at one band plus what the page cache lends; the temporary folder needs the
  size of the output's uncompressed planes on disk and is removed afterwards
  (also when interrupted).

Memory on a 24 GiB machine for a 32768 x 32768 depth map (``--aov distance_to_image_plane``,
raycast, ``--tile 512``): one band is 32768 x 512 x (24 device + 40 host) bytes = 1 GiB.

Not with ``--time-budget`` / ``--target-error`` (they decide per image, not per band),
``--keep-partial``, ``--sensor``, ray recording or a PNG preview (they need the whole image).
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
from dataclasses import dataclass

import numpy as np

from ..core.errors import ResourceError, SettingsError
from ..core.settings import RenderSettings

log = logging.getLogger("warp_rt")

#: Largest EXR tile edge [px]; --tile N uses N x N tiles up to this size.
MAX_EXR_TILE = 1024


@dataclass(frozen=True)
class TiledResult:
    """What :func:`render_tiled` wrote: image size, bands, samples and the EXR header values."""

    width: int
    height: int
    bands: int
    samples: int
    metadata: dict


def band_view(arr, y0: int):
    """A Warp 2D array view whose rows ``[y0, y0 + rows)`` are the rows of ``arr`` (a [rows, W] array).

    Rows below ``y0`` of the view lie before ``arr``'s memory and must never be
    touched: only kernels that write rows ``row0 + r`` with ``row0 >= y0`` get it.
    A (1, 1) placeholder of a disabled AOV is returned unchanged.
    """
    import warp as wp

    if y0 == 0 or arr.shape == (1, 1):
        return arr
    rows, width = arr.shape
    ptr = arr.ptr - y0 * arr.strides[0]
    if ptr <= 0:  # cannot happen with real allocations; refuse rather than wrap around
        raise ResourceError(f"--tile: cannot address band at row {y0}")
    view = wp.array(ptr=ptr, dtype=arr.dtype, shape=(y0 + rows, width), strides=arr.strides, device=arr.device)
    view._band_owner = arr  # keep the band buffer alive as long as the view
    return view


def _band_film(film, y0: int):
    """A FilmBuffers whose arrays are :func:`band_view` views of ``film``'s band buffers."""
    from .film.device import FilmBuffers

    out = FilmBuffers()
    for name in FilmBuffers.vars:
        setattr(out, name, band_view(getattr(film, name), y0))
    return out


def check_tiled_settings(settings: RenderSettings, tile: int, png: str | None = None) -> None:
    """SettingsError naming the option that cannot be combined with ``--tile``."""
    if not isinstance(tile, int) or isinstance(tile, bool) or tile <= 0:
        raise SettingsError(f"--tile must be a positive integer, got {tile!r}")
    for name in ("time_budget", "target_error"):
        if getattr(settings, name) is not None:
            raise SettingsError(f"--tile cannot be combined with --{name.replace('_', '-')} "
                                "(it decides when to stop for the whole image, not per band)")
    if settings.keep_partial:
        raise SettingsError("--tile cannot be combined with --keep-partial")
    if settings.sensor is not None:
        raise SettingsError("--tile cannot be combined with --sensor (the sensor simulation needs the whole image)")
    if png is not None:
        raise SettingsError("--tile cannot be combined with --png (the preview would need the whole image in memory)")


class _Planes:
    """Memory-mapped [H, W] EXR planes in a temporary folder, filled band by band."""

    def __init__(self, folder: str, width: int, height: int):
        self.folder, self.width, self.height = folder, width, height
        self.maps: dict[str, np.ndarray] = {}

    def write(self, y0: int, planes: dict[str, np.ndarray]) -> None:
        for name, plane in planes.items():
            if name not in self.maps:
                path = os.path.join(self.folder, f"{len(self.maps)}.npy")
                self.maps[name] = np.lib.format.open_memmap(path, mode="w+", dtype=plane.dtype,
                                                            shape=(self.height, self.width))
            self.maps[name][y0:y0 + plane.shape[0]] = plane

    def flush(self) -> None:
        for m in self.maps.values():
            m.flush()


def _band_planes(beauty: np.ndarray, aovs: dict[str, np.ndarray], half: bool) -> tuple[dict[str, np.ndarray], int]:
    """EXR planes of one band (as warp_rt.output.exr.build_exr makes them) and the count of half-clamped values."""
    from ..output.exr import BEAUTY_CHANNELS, HALF_MAX, _aov_planes

    clamped = 0
    if half:
        over = np.isfinite(beauty) & (np.abs(beauty) > HALF_MAX)
        clamped = int(over.sum())
        if clamped:
            beauty = np.where(over, np.sign(beauty) * HALF_MAX, beauty)
        beauty = beauty.astype(np.float16)
    planes = {c: np.ascontiguousarray(beauty[..., i]) for i, c in enumerate(BEAUTY_CHANNELS)}
    for name, array in aovs.items():
        planes.update(_aov_planes(name, array, beauty.shape[:2], half))
    return planes, clamped


def render_tiled(scene, settings: RenderSettings, path: str, tile: int, half: bool = True) -> TiledResult:
    """Render ``scene`` in bands of ``tile`` rows and write a tiled EXR (plus id sidecars) to ``path``.

    Args:
        scene: a warp_rt.core.scene.Scene.
        settings: as for warp_rt.render (not time_budget, target_error or keep_partial).
        path: output ``.exr``; written atomically (nothing is left on any error or interruption).
        tile: rows per band [px], also the EXR tile edge (capped at MAX_EXR_TILE).
        half: beauty (and albedo) as HALF, as Film.write_exr.

    Raises:
        SettingsError: an option that cannot be combined with tiles, an unwritable output.
        ResourceError: one band does not fit in memory, or the plane files do not fit on disk.
    """
    import OpenEXR

    from . import renderer
    from ..output.atomic import atomic_write, temporary_directory
    from .device import init_warp
    from .device_scene import device_scene_for
    from ..output.exr import SIDECAR_MAPS, _header_value, _sidecar_text, sidecar_path
    from .integrators import integrator_spec
    from .integrators.shell import camera_kernel, launch_samples
    from .interrupt import clear_progress, report_progress
    from .plan import plan_render, resolve_resolution
    from .progressive import luminance, mean_variance, run_passes
    from .resources import check_device, gib

    if not isinstance(settings, RenderSettings):
        raise SettingsError(f"render_tiled() needs a warp_rt.RenderSettings, got {type(settings).__name__}")
    settings = settings.validate()
    check_tiled_settings(settings, tile)
    rows = min(tile, resolve_resolution(scene, settings)[1])
    plan = plan_render(scene, settings, rows=rows)  # the memory estimate holds one band of rows
    scene, features, camera, width, height = plan.scene, plan.features, plan.camera, plan.width, plan.height
    init_warp()
    check_device(settings.device)
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    plane_bytes = width * height * (8 if half else 16) + sum(
        width * height * (4 if a not in ("normals", "albedo", "position") else 12) for a in settings.aovs)
    with contextlib.suppress(OSError):
        free = shutil.disk_usage(directory).free
        if plane_bytes > free:
            raise ResourceError(f"--tile: the image planes need {gib(plane_bytes)} of temporary disk space in "
                                f"{directory}, {gib(free)} free")

    from .film.device import FilmBuffers
    from .film.upload import allocate_film, film_to_numpy
    from .record.upload import inert_record

    dev = device_scene_for(scene, settings.device)
    cam = renderer.camera_data(plan.model, camera, settings)
    rec = inert_record(settings.device)
    kernel = camera_kernel(features)
    params = integrator_spec(settings.integrator).make_params(settings)
    metadata = dict(plan.metadata)
    film = allocate_film(width, rows, settings.aovs, settings.device)
    lum_sum, var_sum, clamped, samples = 0.0, 0.0, 0, settings.spp
    clear_progress()
    report_progress(0, height, "rows")
    with temporary_directory(directory, f".{os.path.basename(path)}.tiles.") as folder:
        planes = _Planes(folder, width, height)
        bands = 0
        for y0 in range(0, height, rows):
            n = min(rows, height - y0)
            for name in FilmBuffers.vars:
                getattr(film, name).zero_()
            view = _band_film(film, y0)

            def launch(start: int, count: int, y0=y0, n=n, view=view) -> None:
                launch_samples(kernel, params, dev, cam, view, rec, settings, width, n, start, count, row0=y0)

            def read(n=n):
                return film.beauty.numpy()[:n], film.variance.numpy()[:n]

            samples = run_passes(launch, read, settings.spp).samples
            beauty, aovs = film_to_numpy(film, settings.aovs)
            beauty, aovs = beauty[:n], {k: v[:n] for k, v in aovs.items()}
            squares = film.variance.numpy()[:n]
            n_div = max(samples, 1)  # as renderer._render_progressive
            lum_sum += float(luminance(beauty[..., :3]).sum()) / n_div
            variance = mean_variance(beauty, squares, n_div)
            var_sum += float(variance.sum())
            if "variance" in aovs:
                aovs["variance"] = variance
            beauty = (beauty / n_div).astype(np.float32)
            beauty, aovs = renderer.exposed(beauty, aovs, camera)
            band_planes, c = _band_planes(beauty, aovs, half)
            clamped += c
            planes.write(y0, band_planes)
            bands += 1
            report_progress(y0 + n, height, "rows")
        planes.flush()
        if clamped:
            log.warning("beauty: %d values beyond the half-float range (|x| > %g) clamped; write FLOAT (--float) "
                        "to keep them", clamped, 65504.0)
        # every integrator renders in passes: samples and error as the untiled render reports them
        pixels = width * height
        mean = lum_sum / pixels
        metadata["samplesTaken"] = float(samples)
        if samples < 2:  # as warp_rt.rendering.progressive.relative_error
            err = float("inf")
        else:
            err = float(np.sqrt(var_sum / pixels) / mean) if mean > 0.0 else 0.0
        metadata["relativeError"] = err
        metadata["tileRows"] = int(rows)
        tiles = OpenEXR.TileDescription()
        tiles.xSize = tiles.ySize = int(min(rows, MAX_EXR_TILE, max(width, height)))
        tiles.mode = OpenEXR.ONE_LEVEL
        header: dict[str, object] = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.tiledimage,
                                     "tiles": tiles}
        for key, value in metadata.items():
            if value is not None:
                header[key] = _header_value(key, value)
        maps = renderer.id_maps(scene)
        sidecars = {sidecar_path(path, aov): _sidecar_text(maps[attr])
                    for aov, attr in SIDECAR_MAPS.items() if aov in settings.aovs}
        with contextlib.ExitStack() as stack:
            tmp_exr = stack.enter_context(atomic_write(path))
            for side_path, text in sidecars.items():
                with open(stack.enter_context(atomic_write(side_path)), "w", encoding="utf-8") as f:
                    f.write(text)
            try:
                OpenEXR.File(header, planes.maps).write(tmp_exr)
            except OSError as err:
                raise SettingsError(f"cannot write {path}: {err.strerror or err}") from None
        planes.maps.clear()
    return TiledResult(width, height, bands, int(samples), metadata)

