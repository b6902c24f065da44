"""Ground-truth AOVs of a camera ray's closest hit, shared by every integrator."""

from __future__ import annotations

import functools

import warp as wp

from ..camera.device.camera import CameraRay, camera_eye, camera_forward
from ..film.device import FilmBuffers
from ..materials.device.materials import make_hit_surface, make_surface_material
from ..accel.device.traverse import face_forward
from ..device.types import CameraData, Hit, SceneData
from ..features import Features

@functools.cache
def make_aov_writer(features: Features):
    """A @wp.func writing the enabled AOVs of pixel (y, x) from a hit (or a miss) (cached per Features)."""
    f = features
    surface_material = make_surface_material(features.textures)
    hit_surface = make_hit_surface(features.textures)  # the render-time scene (timed False)

    @wp.func
    def write_aovs(scene: wp.ref[SceneData], cam: CameraData, ray: CameraRay, hit: Hit, film: wp.ref[FilmBuffers], y: int,
                   x: int):
        """Distances (inf on a miss), facing shading normal, albedo, position, ids (0 on a miss)."""
        if hit.obj < 0:
            if wp.static(f.aov_distance_to_image_plane):
                film.distance_to_image_plane[y, x] = float(wp.inf)
            if wp.static(f.aov_distance_to_camera):
                film.distance_to_camera[y, x] = float(wp.inf)
            if wp.static(f.aov_occlusion):
                film.occlusion[y, x] = 1.0
            return
        sf = hit_surface(scene, cam, hit, ray.o, ray.d, ray.t_near + hit.t, 0.0)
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
        if wp.static(f.aov_albedo or f.aov_occlusion):
            mat = surface_material(scene, sf)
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

    return write_aovs
