"""Material lookup at a hit: the one place where a surface's UsdPreviewSurface inputs are resolved.

Integrators call ``surface_material(scene, s)`` rather than indexing the material
table; texture lookups happen here.  Normal maps change the shading normal:
``s.ns = surface_shading_normal(scene, s)`` right after ``resolve_surface``.

Both exist as factories over whether the kernel reads textures (``features.textures``:
``make_surface_material(textured)``, ``make_surface_shading_normal(textured)``): without
textures no texture code is compiled.  The module-level
``surface_material`` / ``surface_shading_normal`` are the textured variants, for
kernels that are not built per feature set.

Opacity read from a texture with ``opacityThreshold > 0`` is a presence mask
(UsdPreviewSurface cut-outs): the surfaces that remain are opaque here.
"""

from __future__ import annotations

import functools

import warp as wp

from .textures import binding_value, camera_cone_width
from ...accel.device.query import make_scene_query
from ...accel.device.traverse import resolve_surface_at
from ...device.types import (
    CameraData,
    Hit,
    IN_CLEARCOAT,
    IN_CLEARCOAT_ROUGHNESS,
    IN_DIFFUSE,
    IN_EMISSIVE,
    IN_IOR,
    IN_METALLIC,
    IN_NORMAL,
    IN_OCCLUSION,
    IN_OPACITY,
    IN_ROUGHNESS,
    IN_SPECULAR,
    MaterialData,
    SceneData,
    Surface,
)

#: Smallest length of a tangent or perturbed normal treated as a direction.
_MIN_LENGTH = wp.constant(1.0e-12)

@wp.func
def _unit_rgb(v: wp.vec4, c: int) -> wp.vec3:
    """Channels c..c+2 of a binding's value, each clamped to [0, 1] (a colour input's range)."""
    return wp.vec3(wp.clamp(v[c], 0.0, 1.0), wp.clamp(v[c + 1], 0.0, 1.0), wp.clamp(v[c + 2], 0.0, 1.0))


@functools.cache
def make_surface_material(textured: bool):
    """``surface_material(scene, s) -> MaterialData`` compiled with texture lookups or without."""
    if hasattr(textured, "textures"):  # the old signature took Features: refused, not read as True
        raise TypeError(f"pass features.textures (a bool), not a {type(textured).__name__}")
    textured = bool(textured)

    @wp.func
    def surface_material(scene: wp.ref[SceneData], s: Surface) -> MaterialData:
        """The material inputs at surface point s: constants, overridden by connected textures."""
        m = scene.mat.materials[s.material]
        if wp.static(textured):
            count = scene.tex.mat_tex_count[s.material]
            first = scene.tex.mat_tex_first[s.material]
            for k in range(count):
                b = scene.tex.tex_bindings[first + k]
                if b.input == IN_NORMAL:
                    continue
                v = binding_value(scene, s, b)
                c = b.channel
                x = v[c]
                if b.input == IN_DIFFUSE:  # colours in [0, 1] like every input (texel * scale + bias may leave it)
                    m.diffuse = _unit_rgb(v, c)
                elif b.input == IN_EMISSIVE:
                    m.emissive = wp.max(wp.vec3(v[c], v[c + 1], v[c + 2]), wp.vec3(0.0, 0.0, 0.0))
                elif b.input == IN_SPECULAR:
                    m.specular = _unit_rgb(v, c)
                elif b.input == IN_METALLIC:
                    m.metallic = wp.clamp(x, 0.0, 1.0)
                elif b.input == IN_ROUGHNESS:
                    m.roughness = wp.clamp(x, 0.0, 1.0)
                elif b.input == IN_CLEARCOAT:
                    m.clearcoat = wp.clamp(x, 0.0, 1.0)
                elif b.input == IN_CLEARCOAT_ROUGHNESS:
                    m.clearcoat_roughness = wp.clamp(x, 0.0, 1.0)
                elif b.input == IN_OPACITY:
                    # with a threshold, opacity is presence only: what is hit is opaque
                    m.opacity = wp.where(m.opacity_threshold > 0.0, 1.0, wp.clamp(x, 0.0, 1.0))
                elif b.input == IN_IOR:
                    m.ior = wp.max(x, 1.0)
                elif b.input == IN_OCCLUSION:
                    m.occlusion = wp.clamp(x, 0.0, 1.0)
        return m

    return surface_material


@functools.cache
def make_surface_shading_normal(textured: bool):
    """``surface_shading_normal(scene, s) -> vec3`` compiled with normal maps (``textured``) or without.

    Tangent-space normal maps (UsdPreviewSurface ``normal``, already scaled and biased
    into [-1, 1]): n = normalize(x T + y B + z N) with N the interpolated shading
    normal, T the triangle's dp/ds made orthogonal to N (Gram-Schmidt) and
    B = sign * cross(N, T), sign the handedness of (ng, dp/ds, dp/dt): MikkTSpace's
    per-pixel convention, with one tangent per triangle (what MikkTSpace produces
    where triangles do not share uv-continuous smooth vertices, e.g. boxes and
    cards; an approximation across smooth curved meshes).  Returns ``s.ns`` when
    there is no normal map, no texture coordinates or a degenerate frame, and
    never a normal on the other side of the geometric surface.
    """
    if hasattr(textured, "textures"):  # the old signature took Features: refused, not read as True
        raise TypeError(f"pass features.textures (a bool), not a {type(textured).__name__}")
    textured = bool(textured)

    @wp.func
    def surface_shading_normal(scene: wp.ref[SceneData], s: Surface) -> wp.vec3:
        """The shading normal at s after normal mapping (s.ns without a normal map)."""
        n = s.ns
        if wp.static(textured):
            if s.has_uv != 0:
                count = scene.tex.mat_tex_count[s.material]
                first = scene.tex.mat_tex_first[s.material]
                for k in range(count):
                    b = scene.tex.tex_bindings[first + k]
                    if b.input == IN_NORMAL:
                        v = binding_value(scene, s, b)
                        t = s.dpdu - s.ns * wp.dot(s.ns, s.dpdu)
                        lt = wp.length(t)
                        if lt > _MIN_LENGTH:
                            t = t / lt
                            handed = wp.where(wp.dot(wp.cross(s.ng, s.dpdu), s.dpdv) < 0.0, -1.0, 1.0)
                            bt = handed * wp.cross(s.ns, t)
                            p = v[0] * t + v[1] * bt + v[2] * s.ns
                            lp = wp.length(p)
                            if lp > _MIN_LENGTH:
                                p = p / lp
                                if wp.dot(p, s.ng) > 0.0:
                                    n = p
        return n

    return surface_shading_normal


#: Textured variants for kernels not built per Features (a runtime check per material).
surface_material = make_surface_material(True)
surface_shading_normal = make_surface_shading_normal(True)


@functools.cache
def make_hit_surface(textured: bool, timed: bool = False):
    """``hit_surface(scene, cam, hit, o, d, eye_distance, time) -> Surface``: the one place every integrator
    turns a hit into shading data.

    The scene query's ``resolve`` (warp_rt.rendering.accel.device.query: with ``timed``, where the hit object is at the
    camera sample's ``time`` [time codes from the render time], so shadow rays and bounces start there;
    without, ``time`` is ignored), then, with ``textured``, the ray-cone width for mip selection
    (``eye_distance`` > 0: a camera ray's distance from the eye; 0: finest level, for secondary rays)
    and the normal-mapped shading normal.  The AOVs and denoiser guides (the render-time scene) take
    ``timed`` False.
    """
    if hasattr(textured, "textures"):  # the old signature took Features: refused, not read as True
        raise TypeError(f"pass features.textures (a bool), not a {type(textured).__name__}")
    resolve = make_scene_query(timed=bool(timed)).resolve
    finish = make_finish_surface(bool(textured))

    @wp.func
    def hit_surface(scene: wp.ref[SceneData], cam: CameraData, hit: Hit, o: wp.vec3, d: wp.vec3, eye_distance: float,
                    time: float) -> Surface:
        return finish(scene, cam, resolve(scene, hit, o, d, time), eye_distance)

    return hit_surface


@functools.cache
def make_hit_surface_at(textured: bool):
    """``hit_surface_at(scene, cam, hit, p_obj, ng, d, eye_distance) -> Surface``: make_hit_surface's Surface (a
    static scene) of a hit whose object-space point ``p_obj`` and world-space geometric normal ``ng`` the caller has
    (traverse.resolve_surface_at: a packet's single-mesh hit, accel.device.query.PacketHits; the raycast shell),
    forced inline (out of line, every Surface field would be computed, the unread ones too)."""
    finish = make_finish_surface(bool(textured))

    @wp.func(inline=True)
    def hit_surface_at(scene: wp.ref[SceneData], cam: CameraData, hit: Hit, p_obj: wp.vec3, ng: wp.vec3,
                       d: wp.vec3, eye_distance: float) -> Surface:
        return finish(scene, cam, resolve_surface_at(scene, hit, p_obj, ng, d), eye_distance)

    return hit_surface_at


@functools.cache
def make_finish_surface(textured: bool):
    """``finish(scene, cam, s, eye_distance) -> Surface``: what make_hit_surface adds
    to a resolved surface (with textures: the ray-cone width, the normal-mapped shading normal)."""
    shading_normal = make_surface_shading_normal(textured)

    @wp.func
    def finish_surface(scene: wp.ref[SceneData], cam: CameraData, s: Surface, eye_distance: float) -> Surface:
        out = s
        if wp.static(textured):
            if eye_distance > 0.0:
                out.cone_width = camera_cone_width(cam, eye_distance)
            out.ns = shading_normal(scene, out)
        return out

    return finish_surface
