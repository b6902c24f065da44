"""Camera captures of a live scene: one env, or every env in one camera launch.

``capture_envs`` plans each env's render as ``warp_rt.render`` plans it (``rendering.plan.plan_render``, the
Features computed once per live camera: envs differ only in their transforms), holds the envs' images in one
film (row y of env e at film row ``y * envs + e``: consecutive rows trace the same image row in each env,
through the shared prototype BVHs while they are in cache) and launches the camera kernel once over all of them
(``integrators.shell.launch_samples`` with one DeviceScene and one camera per env).  A pixel's samples, seeds
and traversal are the one-env render's, so each env's Film equals ``capture(env=e)`` bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np


def _stackable(settings) -> bool:
    """Whether the envs can share one launch: no option whose result depends on the whole image
    (the time budget and target error stop on the image's error, the denoiser filters across pixels)."""
    return settings.time_budget is None and settings.target_error is None and not settings.denoise


class CaptureCache:
    """What a live camera keeps from one step to the next (host work that moved objects do not change).

    Attributes:
        plans: env -> (RenderPlan, CameraData) of its last capture: reused, with the step's Scene, while the env's
            cameras and time code are the same objects / value and the plan's camera is one of them (a moved
            camera, ``set_time`` or an automatic camera, which frames the scene's bounds, plan afresh).
        film: (key, FilmBuffers): the film of the last launch, zeroed and reused by a launch of the same size,
            AOVs and guides (no allocation per step).
    """

    def __init__(self):
        self.plans: dict = {}
        self.film = None


def _plans(scenes: list, settings, features, cache: CaptureCache | None, keys) -> list:
    """[(plan, CameraData)] of each scene: ``plan_render``'s, or the cached plan of that env given the step's
    Scene when nothing it was made from changed (the camera objects, the time code, no default light, the
    Features), which ``plan_render`` would make equal to it field for field."""
    from ..rendering.plan import plan_render
    from ..rendering.renderer import camera_data

    out = []
    for key, s in zip(keys if keys is not None else range(len(scenes)), scenes):
        hit = cache.plans.get(key) if cache is not None else None
        if (hit is not None and hit[0].scene.cameras is s.cameras and _same_time(hit[0].scene.time, s.time)
                and not s.default_light and any(c is hit[0].camera for c in s.cameras)
                and (features is None or hit[0].features == features)):
            plan, cam = dataclasses.replace(hit[0], scene=s), hit[1]
        else:
            plan = plan_render(s, settings, features)
            cam = camera_data(plan.model, plan.camera, plan.settings)
        if cache is not None:
            cache.plans[key] = (plan, cam)
        out.append((plan, cam))
    return out


def _same_time(a, b) -> bool:
    """Two scene time codes are the same (None: unset; NaN: the default time, equal to itself here)."""
    return a == b or (a is not None and b is not None and a != a and b != b)


def _film(cache: CaptureCache | None, w: int, h: int, aovs: tuple, device: str, guides: bool):
    """Zeroed film buffers for a launch of w x h: the cached ones cleared, or new."""
    from ..rendering.film.upload import allocate_film, clear_film

    key = (w, h, tuple(aovs), str(device), bool(guides))
    if cache is not None and cache.film is not None and cache.film[0] == key:
        return clear_film(cache.film[1])
    film = allocate_film(w, h, aovs, device, guides=guides)
    if cache is not None:
        cache.film = (key, film)
    return film


def capture_envs(scenes: list, settings, features, beauty: bool = True, cache: CaptureCache | None = None,
                 keys: list | None = None) -> list:
    """One Film per scene of ``scenes`` (the envs' registered Scenes, on one device), every env traced in one
    launch of the camera kernel of ``features`` when the settings allow it (else one render per env).

    ``beauty=False`` (a static scene, ``features.timed`` off): only the AOVs, by the AOV-only kernel
    (integrators.shell.aov_kernel: the chief ray, the scene query's hit and the shell's AOV writer, the same
    bits as the camera kernel's AOVs); the Films' beauty is zeros.

    The Films' metadata is each env's plan's, with the launch's shared statistics (samples taken, the relative
    error of all envs' images together, the render seconds).

    ``cache`` (a live camera's CaptureCache, ``keys`` the scenes' env indices): the plans, camera rows and film
    of the previous step are reused where nothing they depend on changed (the same Films, less host work).
    """
    from ..core.film import Film
    from ..rendering.device import init_warp
    from ..rendering.device_scene import device_scene_for
    from ..rendering.film.upload import film_to_numpy
    from ..rendering.renderer import _render_progressive, camera_data, execute, exposed, id_maps

    planned = _plans(scenes, settings, features, cache, keys)
    plans = [p for p, _ in planned]
    p0 = plans[0]
    lean = not beauty and not p0.features.timed
    if (not lean and (not _stackable(p0.settings) or (len(plans) == 1 and p0.settings.keep_partial))
            or any((p.width, p.height, p.features) != (p0.width, p0.height, p0.features) for p in plans)):
        return [execute(p) for p in plans]
    settings, w, h = p0.settings, p0.width, p0.height
    init_warp()
    devs = [device_scene_for(p.scene, settings.device) for p in plans]
    cams = []
    for (p, cam), dev in zip(planned, devs):
        if p.features.timed:
            from ..rendering.motion.upload import set_camera_shutter

            cam = camera_data(p.model, p.camera, settings)  # its shutter keys: the env's, this step's
            set_camera_shutter(cam, p.scene, settings, p.camera.path, dev)
        cams.append(cam)
    from ..rendering.compile_notice import load_kernels
    from ..rendering.integrators import integrator_spec
    from ..rendering.integrators.shell import aov_kernel, camera_kernel, launch_aovs, launched_kernels
    from ..rendering.record.upload import inert_record

    film = _film(cache, w, h * len(plans), settings.aovs, settings.device, p0.features.denoise_guides and not lean)
    if lean:
        kernel = aov_kernel(p0.features)
        load_kernels(launched_kernels(kernel, devs, settings.device), settings.device, "this scene (AOVs only)")
        launch_aovs(kernel, devs, cams, film, settings, w, h * len(plans))
        _, aovs = film_to_numpy(film, settings.aovs, beauty=False)
        beauty_rows, stats = None, {"samplesTaken": 0.0}
    else:
        kernel = camera_kernel(p0.features)
        load_kernels(launched_kernels(kernel, devs, settings.device), settings.device,
                     f"this scene ({settings.integrator.value})")
        params = integrator_spec(settings.integrator).make_params(settings)
        beauty_rows, aovs, stats = _render_progressive(kernel, params, devs, cams, film, inert_record(settings.device),
                                                       settings, w, h * len(plans))
    out = []
    for e, p in enumerate(plans):
        rows = slice(e, None, len(plans))
        b = np.zeros((h, w, 4), np.float32) if beauty_rows is None else np.ascontiguousarray(beauty_rows[rows])
        b, a = exposed(b, {k: np.ascontiguousarray(v[rows]) for k, v in aovs.items()}, p.camera)
        out.append(Film(beauty=b, aovs=a, metadata={**p.metadata, **stats}, plan=p, **id_maps(p.scene)))
    return out
