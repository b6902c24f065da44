"""Ground-truth AOVs of a camera ray's closest hit, shared by every integrator.

Every enabled AOV's pixel is written, on a miss too (zero normals, albedo, position and ids): the renderer's
film is not zeroed before its first pass (film.upload.allocate_film ``zeroed=False``).
"""

from __future__ import annotations

import functools

import warp as wp

from ..camera.device.camera import CameraRay, camera_eye, camera_forward
from ..film.device import FilmBuffers
from ..materials.device.materials import make_hit_surface, make_surface_material
from ..accel.device.traverse import face_forward
from ..device.types import CameraData, Hit, MaterialData, SceneData, Surface
from ..features import Features


@functools.cache
def make_aov_writer(features: Features):
    """A @wp.func ``write_aovs(scene, cam, ray, hit, film, y, x)`` writing the enabled AOVs of pixel (y, x) from a
    hit (or a miss), the hit resolved here in the render-time scene (timed False), then :func:`make_aov_parts`'
    writes (cached per Features).  The camera shell of an integrator that resolves the primary hit itself
    (IntegratorSpec.make_trace_resolved) calls those parts with its own Surface: one resolve per pixel."""
    f = features
    surface_material = make_surface_material(features.textures)
    hit_surface = make_hit_surface(features.textures)  # the render-time scene (timed False)
    write_miss_aovs, write_hit_aovs = make_aov_parts(features)

    @wp.func
    def write_aovs(scene: wp.ref[SceneData], cam: CameraData, ray: CameraRay, hit: Hit, film: wp.ref[FilmBuffers],
                   y: int, x: int):
        """Distances (inf on a miss), facing shading normal, albedo, position, ids (0 on a miss)."""
        if hit.obj < 0:
            write_miss_aovs(film, y, x)
            return
        sf = hit_surface(scene, cam, hit, ray.o, ray.d, ray.t_near + hit.t, 0.0)
        if wp.static(f.aov_albedo or f.aov_occlusion):
            write_hit_aovs(cam, ray, sf, surface_material(scene, sf), film, y, x)
        else:
            write_hit_aovs(cam, ray, sf, MaterialData(), film, y, x)

    return write_aovs


@functools.cache
def make_aov_parts(features: Features):
    """The two @wp.func of the AOV writes: ``write_miss_aovs(film, y, x)`` and
    ``write_hit_aovs(cam, ray, sf, mat, film, y, x)`` (``mat`` read only for albedo and occlusion)."""
    f = features

    @wp.func(inline=True)
    def write_miss_aovs(film: wp.ref[FilmBuffers], y: int, x: int):
        """A miss: distances inf, occlusion 1, the others 0 (every pixel written: the film is not zeroed)."""
        if wp.static(f.aov_distance_to_image_plane):
            film.distance_to_image_plane[y, x] = float(wp.inf)
        if wp.static(f.aov_distance_to_camera):
            film.distance_to_camera[y, x] = float(wp.inf)
        if wp.static(f.aov_normals):
            film.normals[y, x] = wp.vec3(0.0)
        if wp.static(f.aov_albedo):
            film.albedo[y, x] = wp.vec3(0.0)
        if wp.static(f.aov_occlusion):
            film.occlusion[y, x] = 1.0
        if wp.static(f.aov_position):
            film.position[y, x] = wp.vec3(0.0)
        if wp.static(f.aov_instance_id):
            film.instance_id[y, x] = wp.uint32(0)
        if wp.static(f.aov_semantic_id):
            film.semantic_id[y, x] = wp.uint32(0)

    @wp.func(inline=True)
    def write_hit_aovs(cam: CameraData, ray: CameraRay, sf: Surface, mat: MaterialData, film: wp.ref[FilmBuffers],
                       y: int, x: int):
        """A hit resolved to ``sf`` (its material ``mat``): distances, facing shading normal, albedo, occlusion,
        position, ids."""
        if wp.static(f.aov_distance_to_image_plane or f.aov_distance_to_camera):
            offset = sf.p - camera_eye(cam)
            if wp.static(f.aov_distance_to_image_plane):
                film.distance_to_image_plane[y, x] = wp.dot(offset, camera_forward(cam))
            if wp.static(f.aov_distance_to_camera):
                if cam.orthographic != 0:
                    film.distance_to_camera[y, x] = wp.dot(offset, camera_forward(cam))
                else:
                    film.distance_to_camera[y, x] = wp.length(offset)
        if wp.static(f.aov_normals):
            film.normals[y, x] = face_forward(sf.ns, ray.d)
        if wp.static(f.aov_albedo):
            film.albedo[y, x] = mat.diffuse
        if wp.static(f.aov_occlusion):
            film.occlusion[y, x] = mat.occlusion
        if wp.static(f.aov_position):
            film.position[y, x] = sf.p
        if wp.static(f.aov_instance_id):
            film.instance_id[y, x] = sf.instance_id
        if wp.static(f.aov_semantic_id):
            film.semantic_id[y, x] = sf.semantic_id

    return write_miss_aovs, write_hit_aovs
