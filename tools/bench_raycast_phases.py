#!/usr/bin/env python
"""Where the raycast render's time goes, against ``cast_rays`` and Embree, on bench_raycast's mesh (one thread).

The displaced sphere of ``tools/bench_raycast.py`` (``--triangles``, default 1M) seen by its pinhole camera
(``--width`` x ``--height``), every kernel launched over the whole image on ONE thread (one ``wp.launch``),
the phases timed interleaved (A, B, C, ... per round) in CPU seconds of this process (one thread: the time it ran,
whatever else the machine runs), medians over ``--repeats`` rounds:

* ``camera rays``: the pixel-centre camera ray and its scene-box entry (what the camera kernel does before
  its intersect), one float written per pixel;
* ``rays + intersect``: the same and the scene query's ``intersect`` (one ray per pixel), t written;
* ``rays + intersect + hit_surface`` (``+ surface_material``): the hit resolved to its surface (and material),
  as the AOV writer and the raycast shading each do;
* ``rays + packet intersect (2x2)``: a 2x2 pixel tile per thread, its four rays through the scene query's
  packet entry (``query.packet_intersect``);
* ``  + hit_surface``: the packet's hits (``query.packet_closest``) resolved to their surfaces, as the tile
  kernel's AOVs need them;
* ``AOV kernel``: ``shell.aov_kernel`` (ray, intersect, every AOV written; live depth cameras run it);
* ``camera kernel``: the raycast render's kernel (``shell.camera_kernel``: ray, intersect, beauty shading,
  every AOV), one pixel per thread, and its 2x2-tile twin (``shell.tile_kernel_of``: the four rays as one packet),
  into one film; ``..., a fresh film`` allocates the film (``allocate_film(zeroed=False)``, as ``render`` does)
  before each launch: with a tree whose film memory is pooled (``film.upload.empty_host``) the dropped film's;
* ``cast_rays``: ``raycast_api.cast_rays_prebuilt`` on the same rays (one thread; packets of four);
* ``embree``: ``embreex``'s ``run`` on the same rays.

Usage::

    python tools/bench_raycast_phases.py                     # 1M triangles, 1024 x 1024, 5 rounds
    python tools/bench_raycast_phases.py --quick
"""


import time

import harness
import numpy as np
from harness import bumpy_sphere, interleaved


def main(argv: list[str] | None = None) -> int:
    parser = harness.arg_parser(__doc__, repeats=5)
    parser.add_argument("--triangles", type=int, default=1_000_000, help="target triangle count (default 1e6)")
    parser.add_argument("--width", type=int, default=1024, help="image width [px] (default 1024)")
    parser.add_argument("--height", type=int, default=1024, help="image height [px] (default 1024)")
    args = harness.apply_quick(parser.parse_args(argv), triangles=20_000, width=128, height=128, repeats=3)

    import warp as wp

    wp.config.quiet = True
    wp.init()
    import bench_raycast
    from warp_rt.core.settings import RenderSettings
    from warp_rt.rendering import raycast_api
    from warp_rt.rendering.accel.device import query
    from warp_rt.rendering.accel.device.query import make_scene_query
    from warp_rt.rendering.accel.device.traverse import enter_scene
    from warp_rt.rendering.camera.device.camera import CameraRay, CameraSample, make_generate_camera_ray
    from warp_rt.rendering.device.types import CameraData, Hit, SceneData
    from warp_rt.rendering.device_scene import device_scene_for
    from warp_rt.rendering.film.upload import allocate_film
    from warp_rt.rendering.integrators import integrator_spec
    from warp_rt.rendering.materials.device.materials import make_hit_surface, make_surface_material
    from warp_rt.rendering.integrators.shell import aov_kernel, camera_kernel
    from warp_rt.rendering.arrays import struct_array
    from warp_rt.rendering.plan import plan_render
    from warp_rt.rendering.record.upload import inert_record
    from warp_rt.rendering.renderer import camera_data

    w, h = args.width, args.height
    points, triangles = bumpy_sphere(args.triangles)
    origins, dirs = bench_raycast.make_rays(w, h)
    scene = bench_raycast.make_scene(points, triangles, w, h)
    settings = RenderSettings(width=w, height=h, spp=1, integrator="raycast", threads=1)
    plan = plan_render(scene, settings)
    features = plan.features
    dev = device_scene_for(scene, settings.device)
    cam = camera_data(plan.model, plan.camera, settings)
    scenes = struct_array([dev.data], SceneData, "cpu")
    cams = struct_array([cam], CameraData, "cpu")
    film = allocate_film(w, h, settings.aovs, "cpu", guides=features.denoise_guides)
    rec = inert_record("cpu")
    params = integrator_spec(settings.integrator).make_params(settings)
    generate = make_generate_camera_ray(features)
    intersect = make_scene_query(features).intersect
    hit_surface = make_hit_surface(features.textures)
    surface_material = make_surface_material(features.textures)
    out = wp.zeros((h, w), dtype=float, device="cpu")

    @wp.func
    def centre_ray(cam: CameraData, x: int, y: int) -> CameraRay:
        cs = CameraSample()
        cs.p_film = wp.vec2(float(x) + 0.5, float(y) + 0.5)
        cs.lens = wp.vec2(0.5, 0.5)
        return generate(cam, cs)

    @wp.kernel(enable_backward=False, module="unique")
    def rays_kernel(scenes: wp.array(dtype=SceneData), cams: wp.array(dtype=CameraData), out: wp.array2d(dtype=float)):
        y, x = wp.tid()
        ray = enter_scene(scenes[0].geom.box, centre_ray(cams[0], x, y))
        out[y, x] = ray.t_max + ray.o[0] + ray.d[1]

    @wp.kernel(enable_backward=False, module="unique")
    def intersect_kernel(scenes: wp.array(dtype=SceneData), cams: wp.array(dtype=CameraData),
                         out: wp.array2d(dtype=float)):
        y, x = wp.tid()
        ray = enter_scene(scenes[0].geom.box, centre_ray(cams[0], x, y))
        hit = intersect(scenes[0], ray.o, ray.d, ray.t_max, 0.0)
        out[y, x] = hit.t

    def surface_kernel(with_material: bool):
        @wp.kernel(enable_backward=False, module="unique")
        def kernel(scenes: wp.array(dtype=SceneData), cams: wp.array(dtype=CameraData), out: wp.array2d(dtype=float)):
            y, x = wp.tid()
            ray = enter_scene(scenes[0].geom.box, centre_ray(cams[0], x, y))
            hit = intersect(scenes[0], ray.o, ray.d, ray.t_max, 0.0)
            v = hit.t
            if hit.obj >= 0:
                sf = hit_surface(scenes[0], cams[0], hit, ray.o, ray.d, ray.t_near + hit.t, 0.0)
                v = sf.p[0] + sf.ns[1]
                if wp.static(with_material):
                    v = v + surface_material(scenes[0], sf).diffuse[0]
            out[y, x] = v

        return kernel

    packets = hasattr(query, "packet_intersect")  # a tree with the scene query's packet entry (tools/bench_ab.py)
    packet_intersect, packet_hit = (query.packet_intersect, query.packet_hit) if packets else (None, None)

    @wp.kernel(enable_backward=False, module="unique")
    def packet_kernel(scenes: wp.array(dtype=SceneData), cams: wp.array(dtype=CameraData),
                      out: wp.array2d(dtype=float)):
        ty, tx = wp.tid()
        x = 2 * tx
        y = 2 * ty
        box = scenes[0].geom.box
        ra = enter_scene(box, centre_ray(cams[0], x, y))
        rb = enter_scene(box, centre_ray(cams[0], x + 1, y))
        rc = enter_scene(box, centre_ray(cams[0], x, y + 1))
        rd = enter_scene(box, centre_ray(cams[0], x + 1, y + 1))
        p = packet_intersect(scenes[0], ra.o, ra.d, rb.o, rb.d, rc.o, rc.d, rd.o, rd.d,
                             wp.vec4(ra.t_max, rb.t_max, rc.t_max, rd.t_max))
        out[y, x] = packet_hit(scenes[0], p, 0, ra.t_max).t
        out[y, x + 1] = packet_hit(scenes[0], p, 1, rb.t_max).t
        out[y + 1, x] = packet_hit(scenes[0], p, 2, rc.t_max).t
        out[y + 1, x + 1] = packet_hit(scenes[0], p, 3, rd.t_max).t

    @wp.func
    def surface_value(scene: wp.ref[SceneData], cam: CameraData, g: Hit, r: CameraRay) -> float:
        v = g.t
        if g.obj >= 0:
            sf = hit_surface(scene, cam, g, r.o, r.d, r.t_near + g.t, 0.0)
            v = sf.p[0] + sf.ns[1]
        return v

    def packet_surface_kernel():
        @wp.kernel(enable_backward=False, module="unique")
        def kernel(scenes: wp.array(dtype=SceneData), cams: wp.array(dtype=CameraData), out: wp.array2d(dtype=float)):
            ty, tx = wp.tid()
            x = 2 * tx
            y = 2 * ty
            box = scenes[0].geom.box
            ra = enter_scene(box, centre_ray(cams[0], x, y))
            rb = enter_scene(box, centre_ray(cams[0], x + 1, y))
            rc = enter_scene(box, centre_ray(cams[0], x, y + 1))
            rd = enter_scene(box, centre_ray(cams[0], x + 1, y + 1))
            p = query.packet_closest(scenes[0], ra.o, ra.d, rb.o, rb.d, rc.o, rc.d, rd.o, rd.d,
                                     wp.vec4(ra.t_max, rb.t_max, rc.t_max, rd.t_max))
            out[y, x] = surface_value(scenes[0], cams[0], p.h0, ra)
            out[y, x + 1] = surface_value(scenes[0], cams[0], p.h1, rb)
            out[y + 1, x] = surface_value(scenes[0], cams[0], p.h2, rc)
            out[y + 1, x + 1] = surface_value(scenes[0], cams[0], p.h3, rd)

        return kernel

    cam_k = camera_kernel(features)
    aov_k = aov_kernel(features)
    o32, d32 = np.ascontiguousarray(origins, np.float32), np.ascontiguousarray(dirs, np.float32)
    handle = raycast_api.build_mesh(points, triangles)

    def launch(kernel, inputs, dim):
        return lambda: (wp.launch(kernel, dim=dim, inputs=inputs, device="cpu"), wp.synchronize())

    tile_k = getattr(cam_k, "warp_rt_tile_kernel", None)  # the camera kernel's 2x2-tile twin (shell.tile_kernel_of)
    tiled = tile_k is not None

    def camera(tiles: int, fresh: bool = False):
        dim = ((h + 1) // 2, (w + 1) // 2) if tiles else (h, w)
        kernel = tile_k if tiles else cam_k

        def run():
            buf = allocate_film(w, h, settings.aovs, "cpu", guides=features.denoise_guides, zeroed=False) if fresh else film
            wp.launch(kernel, dim=dim, inputs=[scenes, cams, params, 0, 0, 1, 1, settings.seed, buf, rec], device="cpu")
            wp.synchronize()

        return run

    variants = {
        "camera rays": launch(rays_kernel, [scenes, cams, out], (h, w)),
        "rays + intersect": launch(intersect_kernel, [scenes, cams, out], (h, w)),
        "rays + intersect + hit_surface": launch(surface_kernel(False), [scenes, cams, out], (h, w)),
        "  + surface_material": launch(surface_kernel(True), [scenes, cams, out], (h, w)),
        **({"rays + packet intersect (2x2)": launch(packet_kernel, [scenes, cams, out], (h // 2, w // 2))}
           if packets else {}),
        **({"  + hit_surface": launch(packet_surface_kernel(), [scenes, cams, out], (h // 2, w // 2))}
           if hasattr(query, "packet_closest") else {}),
        "AOV kernel (aov_kernel)": launch(aov_k, [scenes, cams, 0, film], (h, w)),
        "camera kernel, one pixel per thread": camera(0),
        **({"camera kernel, 2x2 tiles": camera(1), "camera kernel, 2x2 tiles, a fresh film": camera(1, True)}
           if tiled else {}),
        "cast_rays (packets of 4)": lambda: raycast_api.cast_rays_prebuilt(handle, o32, d32, 1),
    }
    try:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        es = rtcore_scene.EmbreeScene()
        TriangleMesh(es, points, triangles)
        es.run(origins[:1], dirs[:1])
        variants["embree (embreex)"] = lambda: es.run(origins, dirs, output=1)
    except ImportError:
        print("embreex not installed: no embree row")
    timings = interleaved(variants, args.repeats, warmup=1, clock=time.process_time)
    print(harness.load_line())
    print(f"mesh {len(triangles):,} triangles, {w}x{h} pixels, one thread, median of {args.repeats} interleaved rounds")
    ref = timings.get("embree (embreex)")
    print(f"{'phase (CPU seconds)':40} {'median [s]':>10} {'min [s]':>8} {'ns/ray':>8} {'vs embree':>9}")
    for name, t in timings.items():
        ratio = f"{ref.median / t.median:9.2f}" if ref else "        -"
        print(f"{name:40} {t.median:10.4f} {t.min:8.4f} {t.median / (w * h) * 1e9:8.1f} {ratio}")
    return harness.finish(args, {name: t.as_dict() for name, t in timings.items()})


if __name__ == "__main__":
    raise SystemExit(main())
