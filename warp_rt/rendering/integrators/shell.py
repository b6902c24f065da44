"""The camera-kernel shell shared by every integrator.

One kernel factory owns, in this order, for each pixel of a row range:

1. the camera sample (``CameraSample``: pixel position, aperture sample; the time
   dimension reserved for motion blur) and the primary ray (the camera's
   ``generate_camera_ray``: pinhole, lens distortion, thin lens -- the camera seam,
   warp_rt.rendering.camera.device.camera.make_generate_camera_ray -- started at the scene box by
   ``enter_scene``);
2. the primary hit (the scene query's ``intersect``, warp_rt.rendering.accel.device.query, at the sample's time), handed to
   the integrator's ``trace``;
3. accumulation: ``film.beauty`` += rgb and alpha, ``film.variance`` += squared
   luminance (and, with ``Features.denoise_guides``, the denoiser's albedo and normal
   guides of the primary hit: ``integrators/guides.py``), for samples ``[sample_start, sample_start + sample_count)``; the host
   divides by the samples taken (so progressive passes, ``--time-budget`` and
   ``--target-error`` work for every integrator); the pass of sample 0 writes the sums instead of adding (the
   renderer's film is not zeroed);
4. the ground-truth AOVs from the pixel-centre ray (re-using the primary hit when
   the only sample looks through the centre, and, for an integrator with ``make_trace_resolved`` (raycast), the
   Surface its shading resolved: one resolve per pixel).

An integrator supplies only ``trace`` and a Params struct (warp_rt.rendering.integrators.IntegratorSpec).
Kernels are cached here by the frozen Features value (which names the integrator), in an LRU
bounded by ``KERNEL_CACHE_SIZE`` so a long-running process that renders many kinds of scene
keeps a bounded number of kernels (and their compiled modules) alive.

Random dimensions: a sample's numbers are a pure function of (pixel seed, sample
index, dimension).  The shell uses dimensions 0..3 (``DIM_PIXEL_X`` .. ``DIM_LENS_V``)
and ``DIM_TIME``; integrators start at ``CAMERA_DIMS``.
"""

import threading
from collections import OrderedDict

import warp as wp

from ..camera.device.camera import CameraRay, CameraSample, make_generate_camera_ray
from ..film.device import FilmBuffers
from ..motion.device import camera_at, rest_pose_transfer, shutter_time, transfer_camera, transfer_ray
from ..accel.device.query import make_scene_query, packet_closest, packet_closest_geometry, packet_scene
from ..accel.device.wide_packet import coherent
from ..accel.wide_bvh import packet_host
from ..record.device import RayRecord
from ..device.sobol import hash_combine, hash_u32, ld_sample4, pixel_seed
from ..accel.device.traverse import enter_scene, hit_point_object, normal_to_world
from ..device.types import CameraData, Hit, MaterialData, SceneData, Surface
from ..compile_flags import camera_module_options
from ..features import Features, general_kernel_features, general_kernels
from . import integrator_spec
from ..materials.device.materials import make_hit_surface_at, make_surface_material
from .aovs import make_aov_parts, make_aov_writer
from .guides import make_guides

#: Random dimensions of the camera sample (the low-discrepancy sequence's first group of four).
DIM_PIXEL_X = 0
DIM_PIXEL_Y = 1
DIM_LENS_U = 2
DIM_LENS_V = 3
#: Dimensions the camera sample reserves; an integrator's own dimensions start here.
CAMERA_DIMS = 4
#: Shutter time comes from the hash (never the Sobol sequence), so adding it shifted
#: no integrator dimension.
DIM_TIME = 1 << 20

#: The signature every integrator's trace function has (documentation; Warp checks the types):
TRACE_SIGNATURE = ("trace(scene: SceneData, cam: CameraData, params: <Params>, ray: CameraRay, hit: Hit, "
                   "cs: CameraSample, rec: RayRecord) -> wp.vec4")

#: Most camera kernels (Features values) kept alive; the least recently used one is dropped first.
KERNEL_CACHE_SIZE = 32

_KERNELS: "OrderedDict[Features, wp.Kernel]" = OrderedDict()
_KERNELS_LOCK = threading.Lock()


@wp.func
def hash_uniform(seed: wp.uint32, index: int, dim: int) -> float:
    """An independent uniform in [0, 1) for (pixel seed, sample index, dimension)."""
    h = hash_u32(hash_combine(hash_combine(seed, wp.uint32(index)), wp.uint32(dim)))
    return float(h >> wp.uint32(8)) * (1.0 / 16777216.0)


@wp.func
def luminance(c: wp.vec3) -> float:
    """Rec. 709 luminance of linear RGB."""
    return 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]


def make_camera_dims(features: Features):
    """A @wp.func (seed, index) -> vec4: the camera sample's dimensions ``DIM_PIXEL_X`` .. ``DIM_LENS_V``
    (0 .. 3: one group of the padded Sobol sequence, its scramble computed once, each value ``ld_sample``'s
    to the bit) when the sampler is Sobol, else the hash of each dimension."""
    sobol = features.sampler_sobol
    if (DIM_PIXEL_X, DIM_PIXEL_Y, DIM_LENS_U, DIM_LENS_V) != (0, 1, 2, 3):
        raise ValueError("shell: the camera dimensions must be the first group of four")

    @wp.func(inline=True)
    def camera_dims(seed: wp.uint32, index: int) -> wp.vec4:
        if wp.static(sobol):
            return ld_sample4(seed, index, 0)
        return wp.vec4(hash_uniform(seed, index, 0), hash_uniform(seed, index, 1), hash_uniform(seed, index, 2),
                       hash_uniform(seed, index, 3))

    return camera_dims


def make_camera_sample(features: Features, jitter_single_sample: bool):
    """The one producer of CameraSample: (seed, index, pixel, x, y, total_spp) -> CameraSample.

    The pixel position comes from ``DIM_PIXEL_X/Y`` and, for a camera with depth of field,
    the aperture sample from ``DIM_LENS_U/V`` (Sobol with ``--sampler sobol``, else the hash):
    both only when the sample is jittered (``jitter_single_sample`` or more than one sample
    per pixel); a single centred sample looks through the pixel and lens centres (the chief ray).
    """
    camera_dims = make_camera_dims(features)
    dof = bool(features.depth_of_field)
    always = wp.constant(int(jitter_single_sample))

    @wp.func
    def camera_sample(seed: wp.uint32, index: int, pixel: int, x: int, y: int, total_spp: int) -> CameraSample:
        cs = CameraSample()
        cs.seed = seed
        cs.index = index
        cs.pixel = pixel
        cs.p_film = wp.vec2(float(x) + 0.5, float(y) + 0.5)
        cs.lens = wp.vec2(0.5, 0.5)
        cs.time = 0.0  # timed kernels: the shell sets it (shutter_time) before the primary ray
        if always != 0 or total_spp > 1:
            u = camera_dims(seed, index)
            cs.p_film = wp.vec2(float(x) + u[0], float(y) + u[1])
            if wp.static(dof):
                cs.lens = wp.vec2(u[2], u[3])
        return cs

    return camera_sample


def camera_kernel(features: Features) -> wp.Kernel:
    """The camera kernel of ``features.integrator`` for ``features`` (cached, LRU of ``KERNEL_CACHE_SIZE``).

    Launch with dim=(rows, width); film row = tid row + ``row0``.  Inputs: scenes and cameras (one per env:
    film row R is row R // envs of env R mod envs, launch_samples), the integrator's Params, row0, sample_start, sample_count, total_spp (samples the render
    will take: 1 means the pixel centre), seed.  Outputs: film (beauty and variance (and the guides) written when
    sample_start == 0, added to after; every enabled AOV's pixel written when sample_start == 0, misses included:
    the film need not be zeroed), rec.  With ``$WARP_RT_ALL_EFFECTS_KERNEL=1``: the
    general kernel of ``features`` (every effect and AOV: features.general_kernel_features; the test suite's).
    """
    if general_kernels():
        features = general_kernel_features(features)
    return _cached(_KERNELS, features, _build_camera_kernel)


def _cached(cache: OrderedDict, features: Features, build) -> wp.Kernel:
    """``cache[features]``, built by ``build(features)`` on a miss; the least recently used one dropped past
    ``KERNEL_CACHE_SIZE``."""
    with _KERNELS_LOCK:  # two threads rendering at once build one kernel per Features value
        kernel = cache.get(features)
        if kernel is None:
            kernel = build(features)
            cache[features] = kernel
            while len(cache) > max(1, KERNEL_CACHE_SIZE):
                _release(cache.popitem(last=False)[1])
        else:
            cache.move_to_end(features)
        return kernel


def _release(kernel: wp.Kernel) -> None:
    """Forget an evicted kernel: Warp registers every ``module="unique"`` module in its global
    ``user_modules`` table (to share identical kernels), which would keep it and its loaded
    binary alive forever.  Only the table entry is dropped (no unload): a launch still holding
    the kernel keeps it working, and the module is freed with the last reference.

    A module that a kernel still cached shares stays registered: Warp gives identical code one module and one
    kernel object (two Features values can build the same code, and :func:`aov_kernel`'s kernels often do),
    and were its entry
    dropped while one kernel still holds it, the next identical kernel would get a second module of the same
    name, whose CPU binary Warp loads under the same handle: unloading either would unload both.
    Called with ``_KERNELS_LOCK`` held."""
    try:
        from warp._src import context as wp_context
    except ImportError:  # another Warp layout: the kernel then lives as long as Warp keeps it
        return
    modules = getattr(wp_context, "user_modules", None)
    in_use = {id(k.module) for cache in (_KERNELS, _AOV_KERNELS) for cached in cache.values()
              for k in _kernels_of(cached)}
    for k in _kernels_of(kernel):
        name = getattr(getattr(k, "module", None), "name", None)
        if id(k.module) in in_use:  # Warp shares one module between identical kernels
            continue
        if isinstance(modules, dict) and name is not None and modules.get(name) is k.module:
            del modules[name]


def _build_camera_kernel(features: Features) -> wp.Kernel:
    """Build (not compile: Warp compiles at the first launch) the camera kernel for ``features``."""
    f = features
    spec = integrator_spec(f.integrator)
    trace = spec.make_trace(features)
    Params = spec.params_type
    camera_sample = make_camera_sample(features, spec.jitter_single_sample)
    write_aovs = make_aov_writer(features)
    generate_camera_ray = make_generate_camera_ray(features)
    guides = make_guides(features)
    intersect = make_scene_query(features).intersect
    always = wp.constant(int(spec.jitter_single_sample))
    write_centre_aovs = make_centre_aov_writer(features)
    # a static kernel of an integrator that can shade a resolved hit (raycast) resolves the primary hit once, for
    # its shading and for the AOVs of the pixel-centre sample (the same Surface the two would each resolve)
    resolved = SHARED_RESOLVE and spec.make_trace_resolved is not None and not f.timed
    trace_resolved = spec.make_trace_resolved(features) if resolved else None
    write_miss_aovs, write_hit_aovs = make_aov_parts(features)
    hit_surface_at = make_hit_surface_at(features.textures)  # make_hit_surface's of a static scene, the point given
    surface_material = make_surface_material(features.textures)

    @wp.func(inline=False)
    def intersect_apart(scene: wp.ref[SceneData], o: wp.vec3, d: wp.vec3, t_max: float, time: float) -> Hit:
        """The scene query's intersect as a call of its own (the tile kernel's pixels whose packet did not trace
        them)."""
        return intersect(scene, o, d, t_max, time)

    @wp.func(inline=False)
    def write_centre_aovs_apart(scenes: wp.array(dtype=SceneData), env: int, cam: CameraData,
                                film: wp.ref[FilmBuffers], y: int, row: int, x: int):
        """write_centre_aovs as a call of its own (the tile kernel's jittered samples)."""
        write_centre_aovs(scenes, env, cam, film, y, row, x)

    def make_shade_pixel(apart: bool):
        """The pixel's samples, inlined into a kernel; with ``apart``, the primary intersect of the samples no packet
        traced and the pixel-centre AOVs of jittered samples are calls (the tile kernel: its hot path, the packet's
        first sample through the pixel centre, ran 1.08x faster without that code inlined beside it)."""
        primary_hit = intersect_apart if apart else intersect
        centre_aovs = write_centre_aovs_apart if apart else write_centre_aovs

        @wp.func(inline=True)
        def shade_pixel(scenes: wp.array(dtype=SceneData), cam: CameraData, env: int, envs: int, params: Params, x: int,
                        y: int, sample_start: int, sample_count: int, total_spp: int, seed: int,
                        film: wp.ref[FilmBuffers], rec: wp.ref[RayRecord], given: int, ray0: CameraRay, hit0: Hit,
                        geometry: int, p0: wp.vec3, n0: wp.vec3):
            """Every sample of env ``env``'s pixel (x, y) (film row y * envs + env); with ``given``, its first sample's
            primary ray and hit are ``ray0`` and ``hit0`` (its tile's packet traced them: the ones this would trace),
            and with ``geometry`` too, ``p0`` and ``n0`` are that hit's object-space point and world-space geometric
            normal (query.PacketHits: from the leaf slot, not gathered from the mesh; the same floats).  Inlined
            into the two kernels (a call per pixel ran 1.1x slower)."""
            rows = y * envs + env
            pixel = y * cam.width + x
            ps = pixel_seed(seed, pixel)
            centred = always == 0 and total_spp == 1
            acc = wp.vec4(0.0, 0.0, 0.0, 0.0)
            sq = float(0.0)
            g_albedo = wp.vec3(0.0)
            g_normal = wp.vec3(0.0)
            g_emission = wp.vec3(0.0)
            for k in range(sample_count):
                cs = camera_sample(ps, sample_start + k, pixel, x, y, total_spp)
                cam_s = cam
                if wp.static(f.timed):  # motion blur / rolling shutter: the sample's time, the camera then
                    cs.time = shutter_time(cam, x, y, hash_uniform(ps, cs.index, DIM_TIME))
                    cam_s = camera_at(scenes[env], cam, cs.time)
                ray = ray0
                hit = hit0
                if given == 0 or k > 0:
                    ray = enter_scene(scenes[env].geom.box, generate_camera_ray(cam_s, cs))
                    hit = primary_hit(scenes[env], ray.o, ray.d, ray.t_max, cs.time)
                if wp.static(resolved):  # the hit resolved once: the shading's and the AOVs' Surface
                    aov_here = centred and cs.index == 0  # this sample's ray is the pixel-centre AOV ray
                    c = wp.vec4(0.0)
                    if hit.obj >= 0:
                        p_obj = p0  # the packet's point and normal of its hit, else hit_surface's
                        ng = n0
                        if given == 0 or k > 0 or geometry == 0:
                            p_obj = hit_point_object(scenes[env], hit, ray.o, ray.d)
                            ng = normal_to_world(scenes[env].geom.obj_world_to_object[hit.obj], hit.n_obj)
                        sf = hit_surface_at(scenes[env], cam_s, hit, p_obj, ng, ray.d, ray.t_near + hit.t)
                        mat = surface_material(scenes[env], sf)
                        c = trace_resolved(scenes[env], cam_s, params, ray, hit, sf, mat, cs, rec)
                        if wp.static(f.any_aov):
                            if aov_here:
                                write_hit_aovs(cam_s, ray, sf, mat, film, rows, x)
                    else:
                        c = trace_resolved(scenes[env], cam_s, params, ray, hit, Surface(), MaterialData(), cs, rec)
                        if wp.static(f.any_aov):
                            if aov_here:
                                write_miss_aovs(film, rows, x)
                else:
                    c = trace(scenes[env], cam_s, params, ray, hit, cs, rec)  # shading and its rays at cs.time
                if wp.static(f.timed):  # guides and AOVs: the render-time scene
                    to_rest = rest_pose_transfer(scenes[env], hit, cs.time)
                    ray = transfer_ray(ray, to_rest)
                    cam_s = transfer_camera(cam_s, to_rest)
                acc = acc + c
                lum = luminance(wp.vec3(c[0], c[1], c[2]))
                sq = sq + lum * lum
                if wp.static(f.denoise_guides):
                    g = guides(scenes[env], cam, ray, hit)
                    g_albedo = g_albedo + g.albedo
                    g_normal = g_normal + g.normal
                    g_emission = g_emission + g.emission
                if wp.static(f.any_aov):
                    if wp.static(not resolved):  # (written above where the hit was resolved)
                        if centred and cs.index == 0:
                            write_aovs(scenes[env], cam_s, ray, hit, film, rows, x)
            if sample_start == 0:  # the first pass writes the sums (the renderer's film is not zeroed; 0 + s is s)
                film.beauty[rows, x] = acc
                film.variance[rows, x] = sq
                if wp.static(f.denoise_guides):
                    film.guide_albedo[rows, x] = g_albedo
                    film.guide_normal[rows, x] = g_normal
                    film.guide_emission[rows, x] = g_emission
            else:
                film.beauty[rows, x] = film.beauty[rows, x] + acc
                film.variance[rows, x] = film.variance[rows, x] + sq
                if wp.static(f.denoise_guides):
                    film.guide_albedo[rows, x] = film.guide_albedo[rows, x] + g_albedo
                    film.guide_normal[rows, x] = film.guide_normal[rows, x] + g_normal
                    film.guide_emission[rows, x] = film.guide_emission[rows, x] + g_emission
            if wp.static(f.any_aov):
                if sample_start == 0 and not centred:
                    centre_aovs(scenes, env, cam, film, y, rows, x)

        return shade_pixel

    shade_pixel = make_shade_pixel(False)

    # path and whitted compile with a lower LLVM inline threshold (rendering.compile_flags: 0.56-0.68x the compile)
    @wp.kernel(enable_backward=False, module="unique", module_options=camera_module_options(f.integrator) or None)
    def camera_shell_kernel(
        scenes: wp.array(dtype=SceneData),
        cams: wp.array(dtype=CameraData),
        params: Params,
        row0: int,
        sample_start: int,
        sample_count: int,
        total_spp: int,
        seed: int,
        film: FilmBuffers,
        rec: RayRecord,
    ):
        r, x = wp.tid()
        envs = cams.shape[0]  # the film's row: row y of env e is film row y * envs + e (envs interleaved: the same
        y = (r + row0) // envs  # rays run one after the other through the envs' shared prototype BVHs); y the row
        env = r + row0 - y * envs  # in env's image (its pixels' seeds are a one-env render's)
        shade_pixel(scenes, cams[env], env, envs, params, x, y, sample_start, sample_count, total_spp, seed, film, rec,
                    0, CameraRay(), Hit(), 0, wp.vec3(), wp.vec3())

    # the 2x2-tile twin (launch_samples), its own module compiled at its first launch: scenes that cannot use it
    # never compile it.  A timed kernel has none (its tiles would trace pixel by pixel), nor do the integrators that
    # take many samples: only a pass's first sample has its packet, and the path kernel's twin would double a first
    # render's compile (10-14 s on 2 cores) for a few per cent of its primary rays
    camera_shell_kernel.warp_rt_tile_kernel = None
    if f.timed or f.integrator != "raycast":
        return camera_shell_kernel

    shade_tile_pixel = make_shade_pixel(True)
    geometry_on = PACKET_GEOMETRY
    packet_trace = packet_closest_geometry if geometry_on else packet_closest

    @wp.func
    def first_ray(cam: CameraData, seed: int, sample_start: int, total_spp: int, x: int, y: int) -> CameraRay:
        """Pixel (x, y)'s primary ray of sample ``sample_start`` (static scenes), before its scene entry."""
        pixel = y * cam.width + x
        return generate_camera_ray(cam, camera_sample(pixel_seed(seed, pixel), sample_start, pixel, x, y, total_spp))

    @wp.func(inline=True)
    def shade_tile(scenes: wp.array(dtype=SceneData), cam: CameraData, env: int, envs: int, params: Params, tx: int,
                   q: int, sample_start: int, sample_count: int, total_spp: int, seed: int, film: wp.ref[FilmBuffers],
                   rec: wp.ref[RayRecord]):
        """Every sample of the 2x2 tile (tx, q) of env ``env``'s image: pixels (2 tx + i, 2 q + j), i, j in {0, 1};
        the four first-sample rays traced as one packet (query.packet_closest_geometry: one wide BVH, or the top
        level; with PACKET_GEOMETRY a single mesh's hits come with their points and normals, which the resolve then
        takes) when the scene allows it (query.packet_scene) and they are coherent (camera_tile_kernel's body: a
        kernel of its own, the one-pixel kernel ran 1.08x slower with it inside)."""
        xa = 2 * tx
        ya = 2 * q
        given = int(0)  # the four first-sample rays and hits traced as one packet
        ra = CameraRay()
        rb = CameraRay()
        rc = CameraRay()
        rd = CameraRay()
        ha = Hit()
        hb = Hit()
        hc = Hit()
        hd = Hit()
        geometry = int(0)  # with the four hits' object-space points and world normals (a single-mesh packet)
        pa = wp.vec3()
        pb = wp.vec3()
        pc = wp.vec3()
        pd = wp.vec3()
        na = wp.vec3()
        nb = wp.vec3()
        nc = wp.vec3()
        nd = wp.vec3()
        if sample_count > 0 and packet_scene(scenes[env]):
            xb = wp.min(xa + 1, cam.width - 1)  # a tile past the image's edge repeats its last column / row
            yb = wp.min(ya + 1, cam.height - 1)
            ra = first_ray(cam, seed, sample_start, total_spp, xa, ya)
            rb = first_ray(cam, seed, sample_start, total_spp, xb, ya)
            rc = first_ray(cam, seed, sample_start, total_spp, xa, yb)
            rd = first_ray(cam, seed, sample_start, total_spp, xb, yb)
            if coherent(scenes[env].geom.box.size, ra.o, ra.d, rb.o, rb.d, rc.o, rc.d, rd.o, rd.d):
                box = scenes[env].geom.box
                ra = enter_scene(box, ra)
                rb = enter_scene(box, rb)
                rc = enter_scene(box, rc)
                rd = enter_scene(box, rd)
                p = packet_trace(scenes[env], ra.o, ra.d, rb.o, rb.d, rc.o, rc.d, rd.o, rd.d,
                                 wp.vec4(ra.t_max, rb.t_max, rc.t_max, rd.t_max))
                ha = p.h0
                hb = p.h1
                hc = p.h2
                hd = p.h3
                if wp.static(geometry_on):
                    geometry = p.geometry
                    pa = p.p0
                    pb = p.p1
                    pc = p.p2
                    pd = p.p3
                    na = p.n0
                    nb = p.n1
                    nc = p.n2
                    nd = p.n3
                given = 1
        lanes = int(4)  # a loop, not unrolled: one inlined copy of shade_pixel for the four lanes
        for lane in range(lanes):
            x = xa + lane % 2
            y = ya + lane // 2
            if x < cam.width and y < cam.height:
                ray0 = ra  # this lane's packet ray and hit (its point and normal)
                hit0 = ha
                p0 = pa
                n0 = na
                if lane == 1:
                    ray0 = rb
                    hit0 = hb
                    p0 = pb
                    n0 = nb
                elif lane == 2:
                    ray0 = rc
                    hit0 = hc
                    p0 = pc
                    n0 = nc
                elif lane == 3:
                    ray0 = rd
                    hit0 = hd
                    p0 = pd
                    n0 = nd
                shade_tile_pixel(scenes, cam, env, envs, params, x, y, sample_start, sample_count, total_spp, seed,
                                 film, rec, given, ray0, hit0, geometry, p0, n0)

    @wp.kernel(enable_backward=False, module="unique")
    def camera_tile_kernel(
        scenes: wp.array(dtype=SceneData),
        cams: wp.array(dtype=CameraData),
        params: Params,
        row0: int,
        sample_start: int,
        sample_count: int,
        total_spp: int,
        seed: int,
        film: FilmBuffers,
        rec: RayRecord,
    ):
        r, tx = wp.tid()
        envs = cams.shape[0]  # launch row T: the tiles of env T mod envs's image rows 2 (T // envs) and 2 (T // envs) + 1
        q = (r + row0) // envs
        env = r + row0 - q * envs
        shade_tile(scenes, cams[env], env, envs, params, tx, q, sample_start, sample_count, total_spp, seed, film, rec)

    camera_shell_kernel.warp_rt_tile_kernel = camera_tile_kernel
    return camera_shell_kernel


_AOV_KERNELS: "OrderedDict[Features, wp.Kernel]" = OrderedDict()


def aov_kernel(features: Features) -> wp.Kernel:
    """The AOV-only twin of :func:`camera_kernel` (cached per Features, LRU as it): for each pixel the chief
    ray through its centre, the scene query's ``intersect`` and the shell's AOV writer, nothing else (no
    integrator, no beauty, no samples).  Its AOVs are, bit for bit, the camera kernel's (the same ray, hit
    and writer); a static scene only (``features.timed`` off).  Launch with dim=(rows, width); inputs:
    scenes, cameras (one per env, as the camera kernel's), row0, film.  warp_rt.live's depth captures use it.
    """
    if features.timed:
        raise ValueError("aov_kernel: the AOV-only kernel is for static scenes (features.timed is on)")
    return _cached(_AOV_KERNELS, features, _build_aov_kernel)


def make_centre_ray(features: Features):
    """A @wp.func (cam, x, y) -> CameraRay: the chief ray through the centre of pixel (x, y) and of the lens, the
    AOVs' ray (before its scene entry)."""
    generate_camera_ray = make_generate_camera_ray(features)

    @wp.func
    def camera_ray_centre(cam: CameraData, x: int, y: int) -> CameraRay:
        cs = CameraSample()
        cs.p_film = wp.vec2(float(x) + 0.5, float(y) + 0.5)
        cs.lens = wp.vec2(0.5, 0.5)
        return generate_camera_ray(cam, cs)

    return camera_ray_centre


def make_centre_aov_writer(features: Features):
    """A @wp.func (scenes, env, cam, film, y, row, x) writing the AOVs of env ``env``'s pixel (y, x) into film
    row ``row`` from its pixel-centre ray.

    The chief ray through the centre of the pixel and of the lens (make_centre_ray), at the middle of the pixel's
    exposure for timed renders, written in the render-time scene.
    """
    f = features
    write_aovs = make_aov_writer(features)
    camera_ray_centre = make_centre_ray(features)
    intersect = make_scene_query(features).intersect

    @wp.func
    def write_centre_aovs(scenes: wp.array(dtype=SceneData), env: int, cam: CameraData, film: wp.ref[FilmBuffers],
                          y: int, row: int, x: int):
        t_mid = float(0.0)
        cam_c = cam
        if wp.static(f.timed):  # the AOVs at the middle of the pixel's exposure
            t_mid = shutter_time(cam, x, y, 0.5)
            cam_c = camera_at(scenes[env], cam, t_mid)
        cray = enter_scene(scenes[env].geom.box, camera_ray_centre(cam_c, x, y))
        chit = intersect(scenes[env], cray.o, cray.d, cray.t_max, t_mid)
        if wp.static(f.timed):  # written in the render-time scene
            to_rest_c = rest_pose_transfer(scenes[env], chit, t_mid)
            cray = transfer_ray(cray, to_rest_c)
            cam_c = transfer_camera(cam_c, to_rest_c)
        write_aovs(scenes[env], cam_c, cray, chit, film, row, x)

    return write_centre_aovs


def _build_aov_kernel(features: Features) -> wp.Kernel:
    """The AOV-only kernel of ``features`` (:func:`aov_kernel`), its own module: the camera kernel's pixel-centre
    AOV ray and writer (``make_centre_aov_writer``) alone.  Launched with dim=(rows, width); inputs scenes,
    cameras (one per env), row0, film.  Its 2x2-tile twin (tile_kernel_of; launch_aovs runs it where packet_tiles
    says so) traces a tile's four centre rays as one packet (accel.device.query.packet_closest) when they are
    coherent: the same hits, so the same AOVs (t to the bit; the same triangle but in ties)."""
    write_centre_aovs = make_centre_aov_writer(features)
    write_aovs = make_aov_writer(features)
    camera_ray_centre = make_centre_ray(features)

    @wp.kernel(enable_backward=False, module="unique")
    def aov_shell_kernel(scenes: wp.array(dtype=SceneData), cams: wp.array(dtype=CameraData), row0: int,
                         film: FilmBuffers):
        r, x = wp.tid()
        rows = r + row0  # as the camera kernel: row y of env e is film row y * envs + e
        envs = cams.shape[0]
        y = rows // envs
        env = rows - y * envs
        write_centre_aovs(scenes, env, cams[env], film, y, rows, x)

    @wp.kernel(enable_backward=False, module="unique")
    def aov_tile_kernel(scenes: wp.array(dtype=SceneData), cams: wp.array(dtype=CameraData), row0: int,
                        film: FilmBuffers):
        r, tx = wp.tid()
        envs = cams.shape[0]  # launch row T: the tiles of env T mod envs's image rows 2 (T // envs) and 2 (T // envs) + 1
        q = (r + row0) // envs
        env = r + row0 - q * envs
        cam = cams[env]
        xa = 2 * tx
        ya = 2 * q
        if packet_scene(scenes[env]):
            xb = wp.min(xa + 1, cam.width - 1)  # a tile past the image's edge repeats its last column / row
            yb = wp.min(ya + 1, cam.height - 1)
            ra = camera_ray_centre(cam, xa, ya)
            rb = camera_ray_centre(cam, xb, ya)
            rc = camera_ray_centre(cam, xa, yb)
            rd = camera_ray_centre(cam, xb, yb)
            box = scenes[env].geom.box
            if coherent(box.size, ra.o, ra.d, rb.o, rb.d, rc.o, rc.d, rd.o, rd.d):
                ra = enter_scene(box, ra)
                rb = enter_scene(box, rb)
                rc = enter_scene(box, rc)
                rd = enter_scene(box, rd)
                p = packet_closest(scenes[env], ra.o, ra.d, rb.o, rb.d, rc.o, rc.d, rd.o, rd.d,
                                   wp.vec4(ra.t_max, rb.t_max, rc.t_max, rd.t_max))
                write_aovs(scenes[env], cam, ra, p.h0, film, ya * envs + env, xa)
                if xa + 1 < cam.width:
                    write_aovs(scenes[env], cam, rb, p.h1, film, ya * envs + env, xa + 1)
                if ya + 1 < cam.height:
                    write_aovs(scenes[env], cam, rc, p.h2, film, (ya + 1) * envs + env, xa)
                    if xa + 1 < cam.width:
                        write_aovs(scenes[env], cam, rd, p.h3, film, (ya + 1) * envs + env, xa + 1)
                return
        lanes = int(4)  # a loop, not unrolled: one inlined copy of the pixel's writer
        for lane in range(lanes):
            x = xa + lane % 2
            y = ya + lane // 2
            if x < cam.width and y < cam.height:
                write_centre_aovs(scenes, env, cam, film, y, y * envs + env, x)

    aov_shell_kernel.warp_rt_tile_kernel = aov_tile_kernel
    return aov_shell_kernel


def _kernels_of(kernel: wp.Kernel) -> list[wp.Kernel]:
    """Every kernel a cached camera kernel holds: itself and its tile kernel (tile_kernel_of)."""
    tile = tile_kernel_of(kernel)
    return camera_kernels(kernel) + ([] if tile is None else [tile])


def camera_kernels(kernel: wp.Kernel) -> list[wp.Kernel]:
    """The kernels a render with the camera kernel ``kernel`` launches: what to load before the first launch.

    One, the camera kernel itself; its tile kernel (tile_kernel_of), which launch_samples runs instead where
    packet_tiles says so, compiles at its first launch, so that scenes that cannot use it never compile it (Warp's
    one kernel object for identical code is harmless there: the tile kernel's code follows from the camera
    kernel's).  (A separate AOV pass for the jittering integrators was measured and not
    kept: Warp returns one kernel object for identical code, so a pass hung on the shared camera kernel was
    that of whichever AOV set built it last; docs/performance-levers.md.)"""
    return [kernel]


def launched_kernels(kernel: wp.Kernel, devs: list, device: str) -> list[wp.Kernel]:
    """The one kernel a whole-image render (launch_samples, row0 0) with the camera kernel ``kernel`` launches on
    the device scenes ``devs``: its tile kernel where packet_tiles says so, else itself (what to load, and compile
    with the compile notice, before the first launch; the other is never compiled)."""
    tile = tile_kernel_of(kernel)
    return [tile] if tile is not None and packet_tiles(list(devs), device, 0) else camera_kernels(kernel)


def launch_aovs(kernel: wp.Kernel, dev, cam, film, settings, width: int, height: int) -> None:
    """Write the AOVs of every pixel with :func:`aov_kernel`'s ``kernel`` (``dev`` / ``cam``: one or one per
    env, the film stacking the envs' images, as :func:`launch_samples`)."""
    from ..arrays import struct_array
    from ..parallel import launch_rows

    devs = dev if isinstance(dev, (list, tuple)) else [dev]
    cams = cam if isinstance(cam, (list, tuple)) else [cam]
    scenes = struct_array([d.data for d in devs], SceneData, settings.device)
    cam_rows = struct_array(cams, CameraData, settings.device)
    tile_kernel = tile_kernel_of(kernel)
    if tile_kernel is not None and packet_tiles(devs, settings.device, 0):  # 2x2 tiles, as launch_samples
        rows = len(cams) * ((height // len(cams) + 1) // 2)
        launch_rows(tile_kernel, (width + 1) // 2, rows, lambda r0: [scenes, cam_rows, r0, film], settings.device,
                    settings.threads)
        return
    launch_rows(kernel, width, height, lambda r0: [scenes, cam_rows, r0, film], settings.device, settings.threads)


def tile_kernel_of(kernel: wp.Kernel) -> wp.Kernel | None:
    """The 2x2-tile twin of the camera kernel or AOV-only kernel ``kernel`` (the same inputs; launch rows and columns
    count tiles, launch_samples, launch_aovs), None for a timed kernel or another integrator's
    (_build_camera_kernel)."""
    return getattr(kernel, "warp_rt_tile_kernel", None)


#: Whether a static camera kernel of an integrator with ``IntegratorSpec.make_trace_resolved`` (raycast) resolves the
#: primary hit once per sample for its shading and the pixel-centre AOVs (off: each resolves it, as the other
#: integrators do; the same image bit for bit, the tests compare the two).  Read when a kernel is built.
SHARED_RESOLVE = True

#: Whether the raycast tile kernel resolves a single-mesh packet's hits with the object-space points and world normals
#: that the packet computed from its leaf slots (query.PacketHits: the vertices the traversal just loaded, the normals
#: four at once) instead of gathering each triangle from the mesh and normalizing its normal alone (the same floats;
#: the tests compare the two).  Read when a kernel is built.
PACKET_GEOMETRY = True

#: Whether launch_samples and launch_aovs trace the primary rays of a static scene that packets pay for (CPU: one
#: wide BVH, or a top level holding wide BVHs) as 2x2 pixel packets (``packet_tiles``); off: one pixel per thread
#: (the tests compare the two).
PACKET_TILES = True


def packet_tiles(devs: list, device: str, row0: int) -> bool:
    """Whether the camera kernel (or the AOV-only kernel) runs one 2x2 pixel tile per thread, its four
    first-sample rays traced as one packet (accel.device.query.packet_closest) when they are coherent: on the CPU
    (the packet traversal's clang vector types), for a scene whose every env is a ``packet_host`` scene
    (accel.wide_bvh: one wide BVH, or a top level holding wide BVHs), over the
    whole image (``row0`` 0: a band of warp_rt.rendering.tiles keeps one pixel per thread).  The images are the
    one-pixel-per-thread kernel's (t to the bit; the same object and triangle but in ties at shared edges and
    vertices).
    Only a static raycast kernel and the AOV-only kernel have a tile kernel (tile_kernel_of)."""
    if not PACKET_TILES or row0 != 0 or not str(device).startswith("cpu"):
        return False
    return all(packet_host(d.data) for d in devs)


def launch_samples(kernel: wp.Kernel, params, dev, cam, film, rec, settings, width: int, height: int,
                   start: int, count: int, on_rows=None, row0: int = 0) -> None:
    """Add samples ``[start, start + count)`` of every pixel to the film (thread pool on CPU).

    Covers image rows ``[row0, row0 + height)`` (the whole image: row0 = 0; a band of
    warp_rt.rendering.tiles: its first row, with a film whose row ``row0 + r`` is the band's row r).

    ``dev`` and ``cam``: a DeviceScene and its CameraData, or lists of E of each (warp_rt.live's envs, on one
    device, every camera of one size): the film then holds E images with their rows interleaved (``height`` =
    E x the camera's height; row y of env e is film row ``y * E + e``, so consecutive launch rows trace the
    same image row in each env, through the envs' shared prototype BVHs while they are in cache), env e traced
    in ``dev[e]`` through ``cam[e]``, all in one launch; each env's image is, bit for bit, the one-env launch of
    its scene and camera.

    Where ``packet_tiles`` says so, the camera kernel's tile kernel (``tile_kernel_of``) runs instead, over 2x2
    pixel tiles: launch row T is the tiles of env T mod E's image rows 2 (T // E) and 2 (T // E) + 1, so the
    thread pool's row ranges (parallel.launch_rows) never split a tile and the image is the same for any number of
    threads (``on_rows`` then counts two rows per tile row).
    """
    from ..arrays import struct_array
    from ..parallel import launch_rows

    devs = dev if isinstance(dev, (list, tuple)) else [dev]
    cams = cam if isinstance(cam, (list, tuple)) else [cam]
    # by reference into the kernel: no 3 KB copy per pixel and pass
    scenes = struct_array([d.data for d in devs], SceneData, settings.device)
    cam_rows = struct_array(cams, CameraData, settings.device)

    def inputs(r0: int) -> list:
        return [scenes, cam_rows, params, row0 + r0, start, count, settings.spp, settings.seed, film, rec]

    tile_kernel = tile_kernel_of(kernel)
    if tile_kernel is not None and packet_tiles(devs, settings.device, row0):
        envs = len(cams)
        rows = envs * ((height // envs + 1) // 2)
        progress = (lambda n: on_rows(2 * n)) if on_rows else None
        launch_rows(tile_kernel, (width + 1) // 2, rows, inputs, settings.device, settings.threads, progress,
                    samples=4 * count)  # a tile is four pixels
        return
    launch_rows(kernel, width, height, inputs, settings.device, settings.threads, on_rows, samples=count)
