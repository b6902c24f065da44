"""Camera captures of a live scene: one env, or every env in one camera launch.

``capture_envs`` plans each env's render as ``warp_rt.render`` plans it (``rendering.plan.plan_render``, the
Features computed once per live camera: envs differ only in their transforms), holds the envs' images in one
film (row y of env e at film row ``y * envs + e``: consecutive rows trace the same image row in each env,
through the shared prototype BVHs while they are in cache) and launches the camera kernel once over all of them
(``integrators.shell.launch_samples`` with one DeviceScene and one camera per env).  A pixel's samples, seeds
and traversal are the one-env render's, so each env's Film equals ``capture(env=e)`` bit for bit.
"""

from __future__ import annotations

import numpy as np


def _stackable(settings) -> bool:
    """Whether the envs can share one launch: no option whose result depends on the whole image
    (the time budget and target error stop on the image's error, the denoiser filters across pixels)."""
    return settings.time_budget is None and settings.target_error is None and not settings.denoise


def capture_envs(scenes: list, settings, features, beauty: bool = True) -> list:
    """One Film per scene of ``scenes`` (the envs' registered Scenes, on one device), every env traced in one
    launch of the camera kernel of ``features`` when the settings allow it (else one render per env).

    ``beauty=False`` (a static scene, ``features.timed`` off): only the AOVs, by the AOV-only kernel
    (integrators.shell.aov_kernel: the chief ray, the scene query's hit and the shell's AOV writer, the same
    bits as the camera kernel's AOVs); the Films' beauty is zeros.

    The Films' metadata is each env's plan's, with the launch's shared statistics (samples taken, the relative
    error of all envs' images together, the render seconds).
    """
    from ..core.film import Film
    from ..rendering.device import init_warp
    from ..rendering.device_scene import device_scene_for
    from ..rendering.film.upload import allocate_film, film_to_numpy
    from ..rendering.plan import plan_render
    from ..rendering.renderer import _render_progressive, camera_data, execute, exposed, id_maps

    plans = [plan_render(s, settings, features) for s in scenes]
    p0 = plans[0]
    lean = not beauty and not p0.features.timed
    if (not lean and (len(plans) == 1 or not _stackable(p0.settings))
            or any((p.width, p.height, p.features) != (p0.width, p0.height, p0.features) for p in plans)):
        return [execute(p) for p in plans]
    settings, w, h = p0.settings, p0.width, p0.height
    init_warp()
    devs = [device_scene_for(p.scene, settings.device) for p in plans]
    cams = []
    for p, dev in zip(plans, devs):
        cam = camera_data(p.model, p.camera, settings)
        if p.features.timed:
            from ..rendering.motion.upload import set_camera_shutter

            set_camera_shutter(cam, p.scene, settings, p.camera.path, dev)
        cams.append(cam)
    from ..rendering.compile_notice import load_kernels
    from ..rendering.integrators import integrator_spec
    from ..rendering.integrators.shell import aov_kernel, camera_kernel, camera_kernels, launch_aovs
    from ..rendering.record.upload import inert_record

    film = allocate_film(w, h * len(plans), settings.aovs, settings.device,
                         guides=p0.features.denoise_guides and not lean)
    if lean:
        kernel = aov_kernel(p0.features)
        load_kernels([kernel], settings.device, "this scene (AOVs only)")
        launch_aovs(kernel, devs, cams, film, settings, w, h * len(plans))
        _, aovs = film_to_numpy(film, settings.aovs)
        beauty_rows, stats = np.zeros((h * len(plans), w, 4), np.float32), {"samplesTaken": 0.0}
    else:
        kernel = camera_kernel(p0.features)
        load_kernels(camera_kernels(kernel), settings.device, f"this scene ({settings.integrator.value})")
        params = integrator_spec(settings.integrator).make_params(settings)
        beauty_rows, aovs, stats = _render_progressive(kernel, params, devs, cams, film, inert_record(settings.device),
                                                       settings, w, h * len(plans))
    out = []
    for e, p in enumerate(plans):
        rows = slice(e, None, len(plans))
        b, a = exposed(np.ascontiguousarray(beauty_rows[rows]),
                       {k: np.ascontiguousarray(v[rows]) for k, v in aovs.items()}, p.camera)
        out.append(Film(beauty=b, aovs=a, metadata={**p.metadata, **stats}, plan=p, **id_maps(p.scene)))
    return out
