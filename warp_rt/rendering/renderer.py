"""The render loop: Scene + RenderSettings -> Film.

Phases: validate settings, choose resolution and camera, compute Features, build
(or reuse) the device scene, fetch the kernel for the Features, launch it over
row ranges, copy the film back.
"""

from __future__ import annotations

import logging

import numpy as np

from .device_scene import device_scene_for
from .features import Features
from .plan import RenderPlan, plan_render
from ..core.film import Film
from ..core.scene import Camera, Projection, Scene
from ..core.settings import RenderSettings

log = logging.getLogger("warp_rt")

# Resolution, camera choice, Features, memory and metadata are resolved once, in the plan (plan.py); the
# device scene is built once per Scene and device (device_scene.device_scene_for).


def camera_data(model, camera: Camera | None = None, settings: RenderSettings | None = None):
    """CameraModel (host) -> CameraData (device struct); with ``camera``, its lens and thin lens too."""
    import warp as wp

    from .device.types import CameraData

    cam = CameraData()
    cam.camera_to_world = wp.mat44(*np.asarray(model.camera_to_world, np.float32).reshape(-1))
    cam.orthographic = int(model.projection == Projection.ORTHOGRAPHIC)
    cam.window = wp.vec4(*[float(v) for v in model.window])
    cam.near = float(model.near)
    cam.far = float(model.far)
    cam.width = int(model.width)
    cam.height = int(model.height)
    from .camera.thin_lens import fill_camera_lens

    fill_camera_lens(cam, camera, model, settings)
    return cam


def render(scene: Scene, settings: RenderSettings) -> Film:
    """Render ``scene`` with ``settings`` and return the Film (numpy arrays)."""
    return render_with_features(scene, settings, None)


def render_with_features(
    scene: Scene, settings: RenderSettings, features: Features | None, record_pixels=None, max_segments: int = 512
) -> Film:
    """Render with an explicit Features value (None: computed from the scene and settings).

    Forcing more features than the scene calls for compiles the general kernel: the
    benchmarks and tests use this to compare it with the specialised one.

    ``record_pixels`` (a list of (x, y)) turns ray recording on: the Film then carries
    ``film.rays``, one dict of segment arrays per pixel (see warp_rt.rendering.record.device).
    """
    return execute(plan_render(scene, settings, features, record_pixels, max_segments))


def execute(plan: RenderPlan) -> Film:
    """Launch a planned render: the device scene, the camera's device data, the film, the kernel, the passes.

    The returned Film carries the plan (``film.plan``) and its metadata.
    """
    scene, settings, features, camera = plan.scene, plan.settings, plan.features, plan.camera
    width, height = plan.width, plan.height
    from .device import init_warp
    from .resources import check_device

    init_warp()
    check_device(settings.device)
    from .film.upload import allocate_film

    dev = device_scene_for(scene, settings.device)
    cam = camera_data(plan.model, camera, settings)
    if features.timed:
        from .motion.upload import set_camera_shutter

        set_camera_shutter(cam, scene, settings, camera.path, dev)
    if settings.denoise:
        from .film.denoise import require_oidn

        require_oidn()  # before any work: a one-line error naming --denoise
    # not zeroed: the first pass writes every pixel of every buffer; the Film's arrays are then these buffers
    film = allocate_film(width, height, settings.aovs, settings.device, guides=features.denoise_guides, zeroed=False)
    from .record.upload import allocate_record, inert_record, record_to_numpy

    if plan.record_pixels:
        lo, hi = scene.bounds()
        radius = max(float(np.linalg.norm(hi - lo)), 1e-3)
        rec = allocate_record(width, height, list(plan.record_pixels), plan.max_segments, 1.5 * radius,
                              settings.device)
    else:
        rec = inert_record(settings.device)
    from .integrators import integrator_spec
    from .integrators.shell import camera_kernel, launched_kernels

    kernel = camera_kernel(features)
    params = integrator_spec(settings.integrator).make_params(settings)
    metadata = dict(plan.metadata)
    from .compile_notice import load_kernels
    from .interrupt import Interrupted

    devs = dev if isinstance(dev, (list, tuple)) else [dev]
    load_kernels(launched_kernels(kernel, devs, settings.device), settings.device,
                 f"this scene ({settings.integrator.value})")
    try:
        beauty, aovs, stats = _render_progressive(kernel, params, dev, cam, film, rec, settings, width, height,
                                                  own_film=True)
    except Interrupted as exc:
        if exc.partial is not None:  # --keep-partial: a Film of the finished passes
            beauty, aovs, stats = exc.partial
            beauty, aovs = exposed(beauty, aovs, camera)
            exc.partial = Film(beauty=beauty, aovs=aovs, metadata={**metadata, **stats}, plan=plan,
                               **id_maps(scene))
        raise
    metadata.update(stats)
    beauty, aovs = exposed(beauty, aovs, camera)
    result = Film(beauty=beauty, aovs=aovs, metadata=metadata, plan=plan, **id_maps(scene))
    if plan.record_pixels:
        result.rays = record_to_numpy(rec, list(plan.record_pixels))
    return result  # RenderSettings.sensor is applied after the Film (sensors.camera_sensor.render_with_sensor)


def exposed(beauty: np.ndarray, aovs: dict, camera: Camera) -> tuple[np.ndarray, dict]:
    """Beauty [H, W, 4] times the camera's exposure scale (the denoised layer too, the variance AOV times its
    square)."""
    from ..core.exposure import apply_exposure

    beauty = apply_exposure(beauty, camera.exposure_scale)
    if "denoised" in aovs and camera.exposure_scale != 1.0:
        aovs["denoised"] = (aovs["denoised"] * np.float32(camera.exposure_scale)).astype(np.float32)
    if "variance" in aovs and camera.exposure_scale != 1.0:
        aovs["variance"] = (aovs["variance"] * np.float32(camera.exposure_scale**2)).astype(np.float32)
    return beauty, aovs


def id_maps(scene: Scene) -> dict:
    """The Film's ``instance_map`` and ``semantic_map`` of a scene (keyword arguments of Film)."""
    return {
        "instance_map": {
            int(i): {"prim": path, "index": int(index)} for i, (path, index) in scene.instance_paths.items()
        },
        "semantic_map": {i: label for i, label in enumerate(scene.semantic_labels) if i > 0},
    }


def _render_progressive(kernel, params, dev, cam, film, rec, settings: RenderSettings, width: int, height: int,
                        own_film: bool = False):
    """Samples in passes for every integrator (time budget, target error, progress with the error estimate,
    interruption with --keep-partial).

    ``own_film``: ``film`` is this render's alone (not reused after it): the beauty and AOVs returned are then its
    CPU buffers themselves, not copies (False: copies, for a film a caller reuses, as warp_rt.live's)."""
    from .film.upload import film_to_numpy
    from .integrators.shell import launch_samples
    from .interrupt import Interrupted, clear_progress, interruption_behind, report_progress
    from .progressive import PassSnapshots, mean_variance, relative_error, run_passes

    def launch(start: int, count: int) -> None:
        launch_samples(kernel, params, dev, cam, film, rec, settings, width, height, start, count)

    def read():
        return film.beauty.numpy(), film.variance.numpy()

    bar = _progress(settings, settings.spp, "spp")
    snapshots = PassSnapshots(read) if settings.keep_partial else None
    clear_progress()
    report_progress(0, settings.spp, "samples")

    def on_pass(done: int, err: float) -> None:
        if bar:
            bar.update(done - bar.n)
            bar.set_postfix_str(f"error {err:.2%}")
        if snapshots is not None:
            snapshots.take(done)
        report_progress(done, settings.spp, "samples")

    def resolve(sums, squares, aovs, samples: int):
        n = max(samples, 1)
        beauty = (sums / n).astype(np.float32)
        if "variance" in aovs:
            aovs["variance"] = mean_variance(sums, squares, n)
        return beauty, aovs

    try:
        result = run_passes(launch, read, settings.spp, settings.time_budget, settings.target_error, on_pass)
    except (KeyboardInterrupt, Exception) as exc:
        stop = interruption_behind(exc)  # a signal's exception, perhaps turned into another by a library
        if stop is None:
            raise
        partial = None
        if snapshots is not None and snapshots.samples > 0:
            _, aovs = film_to_numpy(film, settings.aovs)  # the AOVs are final after the first pass
            beauty, aovs = resolve(snapshots.sums, snapshots.squares, aovs, snapshots.samples)
            err = relative_error(snapshots.sums, snapshots.squares, snapshots.samples)
            partial = (beauty, aovs, {"samplesTaken": float(snapshots.samples), "relativeError": float(err),
                                      "partial": 1})
        raise Interrupted.from_exception(stop, partial=partial) from None
    if bar:
        bar.close()
    # the sums are a copy, or the render's own film: the mean is taken in place (the bits of resolve's
    # (sums / n).astype(float32): the same float32 division; none for one sample)
    beauty, aovs = film_to_numpy(film, settings.aovs, copy=not own_film)
    if "variance" in aovs:
        aovs["variance"] = mean_variance(beauty, film.variance.numpy(), max(result.samples, 1))
    if result.samples > 1:
        np.divide(beauty, result.samples, out=beauty)
    if settings.denoise:
        from .film.denoise import denoise_rgb

        n = max(result.samples, 1)
        aovs["denoise_albedo"] = (film.guide_albedo.numpy() / n).astype(np.float32)
        aovs["denoise_normal"] = (film.guide_normal.numpy() / n).astype(np.float32)
        emitted = film.guide_emission.numpy() / n
        aovs["denoised"] = denoise_rgb(beauty[..., :3], aovs["denoise_albedo"], aovs["denoise_normal"], emitted)
    stats = {"samplesTaken": float(result.samples), "relativeError": float(result.relative_error),
             "renderSeconds": float(result.seconds)}
    log.info("%s: %d spp in %.2f s, estimated relative error %.3g", settings.integrator.value, result.samples,
             result.seconds, result.relative_error)
    return beauty, aovs, stats


def _progress(settings: RenderSettings, total: int, unit: str):
    """A tqdm bar (rows or samples) that appears only for renders longer than a second."""
    if not settings.progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, delay=1.0, leave=False, desc="render")
