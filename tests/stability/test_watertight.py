"""Case 2: watertightness.  Rays through shared edges and vertices of closed surfaces never pass through.

Two kinds of test:

* direct: rays aimed exactly at every vertex and edge midpoint of closed meshes (a
  subdivided box, a UV sphere whose poles are shared by 24 triangles), and at the rim
  circles of a closed cylinder, from inside and from outside, through warp_rt's own
  traversal; every one must hit;
* rendered: a camera inside a closed box (or sphere, or cylinder) with a bright dome
  and a point light outside sees pure black with whitted and path tracing (neither a
  camera ray nor a shadow ray gets out), and every raycast pixel reports a hit, at
  several resolutions (odd sizes put pixel rays through the box's edges and corners)
  and camera offsets, also 1e5 from the origin.
"""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp
from scene_builders import CYLINDER, SPHERE, camera, make_scene, point_light, translate

from warp_rt.rendering.accel.device.shapes import ray_shape
from warp_rt.rendering.device_scene import build_device_scene
from warp_rt.rendering.raycast_api import cast_rays, cast_rays_prebuilt
from warp_rt.core.scene import Light, LightKind, MeshPrototype

from .helpers import WHITE, box_prototype, dome, render, uv_sphere_prototype

T_MAX = 1.0e30


def mesh_targets(points: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Every vertex and every edge midpoint of a mesh [K, 3] (float64)."""
    edges = {tuple(sorted((int(a), int(b)))) for t in tris for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
    mids = np.array([(points[a].astype(np.float64) + points[b]) / 2.0 for a, b in sorted(edges)])
    return np.concatenate([points.astype(np.float64), mids])


def inside_convex(points: np.ndarray, tris: np.ndarray, q: np.ndarray, margin: float = 1e-6) -> np.ndarray:
    """[K] bool: points q [K, 3] strictly inside the convex closed mesh (outward CCW triangles)."""
    p = points.astype(np.float64)
    a, b, c = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
    n = np.cross(b - a, c - a)
    keep = np.linalg.norm(n, axis=1) > 0
    n = n[keep] / np.linalg.norm(n[keep], axis=1, keepdims=True)
    side = np.einsum("kj,tj->kt", q, n) - np.einsum("tj,tj->t", a[keep], n)[None, :]
    return np.all(side < -margin, axis=1)


CLOSED_MESHES = {
    "box_1": lambda: box_prototype((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0), subdivisions=1),
    "box_4": lambda: box_prototype((-1.0, -0.7, -0.3), (1.3, 0.9, 2.1), subdivisions=4),
    "uv_sphere": lambda: uv_sphere_prototype(1.0, segments=24, rings=12),
}


@wp.kernel
def _mesh_kernel(mesh: wp.uint64, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3), t: wp.array(dtype=float)):
    i = wp.tid()
    q = wp.mesh_query_ray(mesh, o[i], d[i], T_MAX)
    t[i] = wp.where(q.result, q.t, T_MAX)


def single_leaf_cast(points: np.ndarray, tris: np.ndarray, o: np.ndarray, d: np.ndarray) -> np.ndarray:
    """t of wp.mesh_query_ray on a mesh whose BVH is one leaf: Warp's (Woop) triangle test alone."""
    mesh = wp.Mesh(points=wp.array(points, dtype=wp.vec3), indices=wp.array(tris.reshape(-1), dtype=int),
                   bvh_leaf_size=len(tris) + 1)
    t = wp.zeros(len(o), dtype=float)
    wp.launch(_mesh_kernel, dim=len(o), inputs=[mesh.id, wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3), t])
    return t.numpy()


def aimed_rays(name: str, offset: float, distance: float = 3.0):
    """Rays (float32 o, d) from 2 inside and 4 outside points (``distance`` sizes away) at every vertex
    and edge midpoint.

    From outside only the rays that, as the float32 ray really runs (evaluated in float64),
    enter the solid at their target are kept: a silhouette graze touches the surface in one
    point and may legitimately be reported either way.  "Enter" means: a step past the target
    the ray is inside by more than its own float32 uncertainty (~2 ulps of its length and of
    the coordinates).  Returns (points, triangles, o, d, tol) with tol the float32 uncertainty
    of t at the target; for origins farther than 8 sizes, where the traversal moves the origin
    to the object's box (a rounding as large as the ray's own), tol is that step: a ray that
    passed through its target would hit the far side, beyond it.
    """
    proto = CLOSED_MESHES[name]()
    pts = (proto.points.astype(np.float64) + offset).astype(np.float32)
    p64 = pts.astype(np.float64)
    targets = mesh_targets(p64, proto.triangles)
    centre = p64.mean(axis=0)
    size = np.ptp(p64, axis=0).max()
    rng = np.random.default_rng(7)
    inside = [centre, centre + 0.1 * size * np.array([0.3, -0.2, 0.1])]
    outside = [centre + size * distance * v / np.linalg.norm(v) for v in rng.normal(size=(4, 3))]
    margin = max(1e-6, 2.0**-22 * (distance * size + abs(offset) + size))
    os_, ds_, tols = [], [], []
    for k, origin in enumerate(inside + outside):
        o32 = np.broadcast_to(origin, targets.shape).astype(np.float32)
        d32 = (targets - origin).astype(np.float32)
        d64 = d32.astype(np.float64)
        length = np.linalg.norm(d64, axis=1)
        tol = 1e-4 + 8 * float(np.spacing(np.float32(max(offset, size)))) / length
        if k >= len(inside):
            step = max(0.02 * size, 4.0 * margin) / length
            keep = inside_convex(p64, proto.triangles, o32.astype(np.float64) + (1.0 + step[:, None]) * d64, margin)
            o32, d32 = o32[keep], d32[keep]
            tol = (step if distance > 8.0 else tol)[keep]
        os_.append(o32)
        ds_.append(d32)
        tols.append(tol)
    return pts, proto.triangles, np.concatenate(os_), np.concatenate(ds_), np.concatenate(tols)


@pytest.mark.parametrize("name", sorted(CLOSED_MESHES))
@pytest.mark.parametrize("offset", [0.0, 1e5])
def test_triangle_test_is_watertight_at_edges_and_vertices(name, offset):
    """Warp's ray/triangle test (Woop et al. 2013) on its own, through a one-leaf mesh BVH: no ray
    aimed at an edge or a vertex gets through, and the first hit is the aimed-at point (from inside)."""
    pts, tris, o, d, tol = aimed_rays(name, offset)
    t = single_leaf_cast(pts, tris, o, d)
    assert len(t) > 50
    assert np.all(t < T_MAX), f"{(t >= T_MAX).sum()} of {len(t)} rays missed"
    assert np.all(t <= 1.0 + tol), f"{(t > 1.0 + tol).sum()} of {len(t)} rays passed their target"


def test_plain_warp_mesh_bvh_leaks_without_padding():
    """Why warp_rt pads its mesh BVHs (warp_rt.rendering.accel.padded_mesh): Warp 1.19's own mesh BVH, built from
    the exact triangle bounds and tested with a plain float32 slab test, loses some of the aimed rays
    (box_4 and the UV sphere's poles at the origin).  When a Warp release makes this fail, re-check
    whether the padding is still needed."""
    if warp_version() >= (1, 20):
        pytest.skip(f"Warp {wp.__version__}: re-check whether its mesh BVH is conservative now")
    leaks = {}
    for name in sorted(CLOSED_MESHES):
        for offset in (0.0, 1e5):
            pts, tris, o, d, tol = aimed_rays(name, offset)
            mesh = wp.Mesh(points=wp.array(pts, dtype=wp.vec3), indices=wp.array(tris.reshape(-1), dtype=int))
            t = wp.zeros(len(o), dtype=float)
            wp.launch(_mesh_kernel, dim=len(o),
                      inputs=[mesh.id, wp.array(o, dtype=wp.vec3), wp.array(d, dtype=wp.vec3), t])
            t = t.numpy()
            leaks[(name, offset)] = int(((t >= T_MAX) | (t > 1.0 + tol)).sum())
    assert sum(leaks.values()) > 0, leaks


def warp_version() -> tuple[int, int]:
    major, minor = wp.__version__.split(".")[:2]
    return int(major), int(minor)


@pytest.mark.parametrize("name", sorted(CLOSED_MESHES))
@pytest.mark.parametrize("offset", [0.0, 1e5])
@pytest.mark.parametrize("distance", [3.0, 1e3, 1e5])
def test_traversal_is_watertight_at_edges_and_vertices(name, offset, distance):
    """The same rays through warp_rt's two-level traversal (top-level BVH, then the padded mesh BVH),
    from inside and from 3, 1e3 and 1e5 sizes away: every one hits, at or before its target."""
    pts, tris, o, d, tol = aimed_rays(name, offset, distance)
    t = cast_rays(pts, tris, o, d, threads=1)["t"]
    missed = ~np.isfinite(t)
    assert not missed.any(), f"{name} at {offset}: {missed.sum()} of {len(d)} rays through edges/vertices missed"
    assert np.all(t <= 1.0 + tol), f"{(t > 1.0 + tol).sum()} of {len(t)} rays passed through their target"
    targets = len(mesh_targets(pts, tris))
    assert len(t) - 2 * targets > targets // 2  # an eighth of the rays from the 4 outside origins enter


def tile_floor(offset: float):
    """A 4 x 4 floor of instanced unit quads (one prototype, integer translations: exact seams)."""
    quad = MeshPrototype("/Tile", np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32),
                         np.array([[0, 1, 2], [0, 2, 3]], np.int32), None, np.zeros(2, np.int32))
    places = [(0, translate(offset + i, offset + j, offset)) for i in range(4) for j in range(4)]
    return make_scene(prototypes=[quad], placements=places, materials=(WHITE,))


@pytest.mark.parametrize("offset", [0.0, 1e4])
@pytest.mark.parametrize("distance", [0.5, 3.0, 1e3, 1e5])
def test_rays_through_seams_between_instances_hit(offset, distance):
    """Flat instances meeting at a seam have flat top-level boxes that share a rim: rays aimed at every
    interior seam vertex and edge midpoint of a tiled floor, from above at 0.5 to 1e5 floor sizes, hit a
    tile at the floor (no ray slips between two tiles' boxes)."""
    handle = build_device_scene(tile_floor(offset))
    k = np.arange(1, 4)
    vertices = [(i, j) for i in k for j in k]
    mids = [(i, j + 0.5) for i in k for j in range(4)] + [(i + 0.5, j) for i in range(4) for j in k]
    targets = np.array([(x + offset, y + offset, offset) for x, y in vertices + mids], np.float64)
    rng = np.random.default_rng(11)
    ups = rng.normal(size=(6, 3))
    ups[:, 2] = np.abs(ups[:, 2]) + 0.3
    o, d = [], []
    for up in ups:
        origin = np.array([offset + 2.0, offset + 2.0, offset]) + 4.0 * distance * up / np.linalg.norm(up)
        o.append(np.broadcast_to(origin, targets.shape))
        d.append(targets - origin)
    o32 = np.concatenate(o).astype(np.float32)
    d32 = np.concatenate(d).astype(np.float32)
    t = cast_rays_prebuilt(handle, o32, d32, threads=1)["t"]
    # where the float32 ray really meets the floor's plane (float64)
    t_plane = (offset - o32[:, 2].astype(np.float64)) / d32[:, 2].astype(np.float64)
    missed = ~np.isfinite(t)
    assert not missed.any(), f"{missed.sum()} of {len(t)} seam rays slipped between tiles (distance {distance})"
    assert np.allclose(t, t_plane, rtol=1e-5, atol=0.0)


def test_small_mesh_in_a_big_scene_is_watertight():
    """box_4 (diagonal ~3.7) on a 2000 x 2000 slab: rays from 200 to 800 units away (up to ~220 of the
    box's diagonals: beyond the ~40 that padding by its own size provably covers) aimed at its vertices and
    edges all stop at their target.  Its BVH padding follows the scene's size in its frame
    (upload.geometry.prototype_reach, capped).  (Without that term these rays happen not to leak either: a leak
    needs the rounding to go wrong exactly at a rim; this checks the guarantee, it does not show the need.)"""
    box = CLOSED_MESHES["box_4"]()
    slab = box_prototype((-1000.0, -1000.0, -2.0), (1000.0, 1000.0, -1.0), path="/Slab")
    scene = make_scene(prototypes=[box, slab], placements=[(0, np.eye(4)), (1, np.eye(4))], materials=(WHITE,))
    handle = build_device_scene(scene)
    p64 = box.points.astype(np.float64)
    targets = mesh_targets(p64, box.triangles)
    rng = np.random.default_rng(5)
    o, d = [], []
    for _ in range(12):
        v = rng.normal(size=3)
        v[2] = abs(v[2]) + 0.2
        origin = p64.mean(0) + rng.uniform(200.0, 800.0) * v / np.linalg.norm(v)
        o32 = np.broadcast_to(origin, targets.shape).astype(np.float32)
        d32 = (targets - origin).astype(np.float32)
        step = 0.05 / np.linalg.norm(d32.astype(np.float64), axis=1, keepdims=True)
        keep = inside_convex(p64, box.triangles, o32.astype(np.float64) + (1.0 + step) * d32.astype(np.float64), 1e-4)
        o.append(o32[keep])
        d.append(d32[keep])
    o, d = np.concatenate(o), np.concatenate(d)
    assert len(o) > 200
    t = cast_rays_prebuilt(handle, o, d, threads=1)["t"]
    step = 0.05 / np.linalg.norm(d.astype(np.float64), axis=1)
    assert np.all(np.isfinite(t)), f"{(~np.isfinite(t)).sum()} of {len(t)} rays missed"
    assert np.all(t <= 1.0 + step), f"{(t > 1.0 + step).sum()} of {len(t)} rays passed through their target"


@pytest.mark.parametrize("integrator", ["raycast", "path"])
def test_far_camera_sees_a_closed_tiled_floor(integrator):
    """A camera 1e4 floor sizes above the tiled floor (telephoto): its rays start at the scene's box
    (traverse.enter_scene), and every pixel still sees a tile at the plane's distance from the eye
    (t_near carries the move).  The seams themselves are probed exactly by the ray-cast API test above."""
    eye = np.array([2.0, 2.0, 4e4])
    scene = tile_floor(0.0).replace(cameras=(camera(eye=eye, target=(2.0, 2.0, 0.0), focal=279400.0, h_ap=20.955,
                                                    clip=(1.0, 1e6)),), lights=(dome(1.0),))
    size = 31
    img = render(scene, width=size, height=size, integrator=integrator, spp=1, max_depth=2,
                 aovs=("instance_id", "distance_to_image_plane"))
    assert np.all(img.aovs["instance_id"] > 0), f"{(img.aovs['instance_id'] == 0).sum()} pixels saw through the floor"
    assert np.allclose(img.aovs["distance_to_image_plane"], 4e4, rtol=1e-6)


@wp.kernel
def _shape_kernel(kind: int, params: wp.vec4, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
                  out: wp.array(dtype=wp.vec4)):
    i = wp.tid()
    out[i] = ray_shape(kind, o[i], d[i], params, T_MAX)


def cast_shape(kind: int, params, o: np.ndarray, d: np.ndarray) -> np.ndarray:
    out = wp.zeros(len(o), dtype=wp.vec4, device="cpu")
    p = list(params) + [0.0] * (4 - len(params))
    wp.launch(_shape_kernel, dim=len(o), device="cpu",
              inputs=[kind, wp.vec4(*p), wp.array(np.asarray(o, np.float32), dtype=wp.vec3),
                      wp.array(np.asarray(d, np.float32), dtype=wp.vec3), out])
    return out.numpy()[:, 0].astype(np.float64)


@pytest.mark.parametrize("radius, height", [(1.0, 2.0), (0.01, 5.0), (300.0, 1.0)])
def test_rays_at_cylinder_rims_hit(radius, height):
    """The side and the caps meet at two circles: rays aimed at them hit, from inside and outside."""
    phi = np.linspace(0.0, 2.0 * np.pi, 257)[:-1]
    rim = np.concatenate([np.stack([radius * np.cos(phi), radius * np.sin(phi), np.full_like(phi, z)], 1)
                          for z in (-height / 2, height / 2)])
    scale = max(radius, height)
    origins = [np.zeros(3), np.array([0.1 * radius, -0.2 * radius, 0.3 * height]),
               np.array([3.0, 1.0, 2.0]) * scale, np.array([-2.0, 0.5, -3.0]) * scale, np.array([4.0, 0.0, 0.0]) * scale]
    entering = 0
    for k, origin in enumerate(origins):
        o32 = np.broadcast_to(origin, rim.shape).astype(np.float32).astype(np.float64)
        d32 = (rim - origin).astype(np.float32).astype(np.float64)
        if k >= 2:
            # from outside: keep the rays that, as the float32 ray really runs (in float64), enter the
            # solid at the rim; the others graze it and may legitimately be reported either way
            step = 0.2 * min(radius, height / 2) / np.linalg.norm(d32, axis=1, keepdims=True)
            q = o32 + (1.0 + step) * d32
            keep = (np.hypot(q[:, 0], q[:, 1]) < radius * (1 - 1e-6)) & (np.abs(q[:, 2]) < height / 2 * (1 - 1e-6))
            o32, d32 = o32[keep], d32[keep]
            entering += len(d32)
            if not len(d32):
                continue
        t = cast_shape(int(CYLINDER), (radius, height), o32, d32)
        assert np.all(t < T_MAX), f"{(t >= T_MAX).sum()} rim rays from {origin} slipped through"
        assert np.all(t <= 1.0 + 1e-4)
    assert entering > 64


@pytest.mark.parametrize("radius", [1e-3, 1.0, 1e3])
def test_rays_from_inside_a_sphere_always_hit(radius):
    rng = np.random.default_rng(3)
    d = rng.normal(size=(4096, 3))
    for origin in (np.zeros(3), np.array([0.5, -0.3, 0.2]) * radius, np.array([0.999999, 0.0, 0.0]) * radius):
        t = cast_shape(int(SPHERE), (radius,), np.broadcast_to(origin, d.shape), d)
        assert np.all(t < T_MAX)


# --- rendered: a camera in a closed box sees black -------------------------------------------

def inside_scene(kind: str, offset: float, eye_shift, with_dome: bool = True) -> object:
    """A white closed surface around the camera, a point light, a sphere light and (optionally) a dome outside.

    Whitted lights a surface by the dome as an unoccluded ambient term (by design), so its
    scenes leave the dome out; the path tracer samples the dome with shadow rays.
    """
    o = np.array([offset] * 3)
    # eye shifts are for the box of half size 2; the sphere and cylinder (radius 2) get half of them
    eye = o + np.asarray(eye_shift, np.float64) * (1.0 if kind == "box" else 0.5)
    kw = {}
    if kind == "box":
        kw = dict(prototypes=[box_prototype((-2.0, -2.0, -2.0), (2.0, 2.0, 2.0), subdivisions=3)],
                  placements=[(0, translate(*o))])
    elif kind == "sphere":
        kw = dict(shapes=[(SPHERE, translate(*o), (2.0,), 0)])
    else:
        kw = dict(shapes=[(CYLINDER, translate(*o), (2.0, 4.0), 0)])
    lights = [point_light(o + [6.0, 5.0, 7.0], (1e4,) * 3),
              Light("/Bulb", LightKind.SPHERE, translate(*(o + [-5.0, 4.0, -6.0])), (1e3,) * 3, radius=0.5)]
    if with_dome:
        lights.append(dome(50.0))
    # a wide (90 degree) view at the box's corners: h_ap = 2 * focal
    # look past the middle of the surface (from a corner: back into the box, not at the nearest wall)
    cam = camera(eye=eye, target=eye + [0.3, 0.2, -1.0] - 0.5 * np.asarray(eye_shift), focal=10.0, h_ap=20.0,
                 clip=(1e-3, 100.0))
    return make_scene(materials=(WHITE,), lights=lights, cameras=[cam], **kw)


CAMERAS = [(0.0, 0.0, 0.0), (0.5, -0.25, 0.125), (1.5, 1.2, -1.4)]
#: Far from the origin a shading point within a few ulps of a *concave* edge (inside a box's
#: corner, a cylinder's rim) is ambiguous: the shadow ray's origin, offset along its own face's
#: normal, may round onto or past the adjacent face's plane.  At 1e5 (ulp 0.0078) pixels whose
#: hit point lies within this many ulps of a second face are not judged.
CONCAVE_EDGE_ULPS = 32


def near_concave_edge(kind: str, p_local: np.ndarray, band: float) -> np.ndarray:
    """[N] bool: hit points (local frame of inside_scene's surface) within ``band`` of a second face."""
    if kind == "box":
        dist = np.sort(2.0 - np.abs(p_local), axis=-1)  # distances to the three nearest face planes
        return dist[..., 1] < band
    if kind == "cylinder":
        radial = np.hypot(p_local[..., 0], p_local[..., 1])
        return (np.abs(2.0 - radial) < band) & (np.abs(2.0 - np.abs(p_local[..., 2])) < band)
    return np.zeros(p_local.shape[:-1], bool)  # a sphere has no edges


@pytest.mark.parametrize("kind", ["box", "sphere", "cylinder"])
@pytest.mark.parametrize("size", [17, 24, 31])
def test_camera_inside_closed_surface_sees_black(kind, size):
    for offset in (0.0, 1e5):
        for eye in CAMERAS:
            scene = inside_scene(kind, offset, eye)
            ray = render(scene, width=size, height=size, aovs=("instance_id",), check_threads=False)
            assert np.all(ray.aovs["instance_id"] > 0), f"{kind}: camera rays escaped at {offset}, eye {eye}"
            assert np.all(ray.beauty[..., 3] == 1.0)
            w = render(inside_scene(kind, offset, eye, with_dome=False), width=size, height=size,
                       integrator="whitted", max_depth=4, check_threads=eye == CAMERAS[0], aovs=("position",))
            judged = np.ones((size, size), bool)
            if offset:
                band = CONCAVE_EDGE_ULPS * float(np.spacing(np.float32(offset)))
                judged = ~near_concave_edge(kind, w.aovs["position"].astype(np.float64) - offset, band)
                assert judged.mean() > 0.7
            lit = (w.beauty[..., :3].max(-1) > 0.0) & judged
            assert not lit.any(), f"{kind} whitted: light leaked into {lit.sum()} pixels at {offset}, eye {eye}"
    p = render(inside_scene(kind, 0.0, CAMERAS[1]), width=size, height=size, integrator="path", max_depth=5, spp=2)
    assert np.all(p.beauty[..., :3] == 0.0), f"{kind} path: light leaked in"


def six_face_box(offset: float):
    """A closed cube [-1, 1]^3 (+ offset) made of six separate objects: one unit-quad prototype placed
    by exact permutation matrices (no rounding), so the faces meet exactly at the cube's edges."""
    quad = MeshPrototype("/Face", np.array([[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], np.float32),
                         np.array([[0, 1, 2], [0, 2, 3]], np.int32), None, np.zeros(2, np.int32))
    frames = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            m = np.eye(4)
            perm = np.roll(np.eye(3), axis, axis=0)  # z -> the face's axis
            m[:3, :3] = perm * np.array([1.0, 1.0, sign])  # and to its side (a mirror for sign -1)
            m[:3, 3] = offset
            frames.append(m)
    return make_scene(prototypes=[quad], placements=[(0, f) for f in frames], materials=(WHITE,))


@pytest.mark.parametrize("offset", [0.0, 100.0])
@pytest.mark.parametrize("flat", [True, False])
def test_box_of_six_objects_is_watertight_flat_and_two_level(offset, flat):
    """The flattened world-space BVH (SceneData.geom.flat_mesh) is as watertight as the two-level traversal:
    rays from inside a cube made of six face objects, aimed at its 12 edges and 8 corners and at random
    points on it, all hit the cube at distance <= the target's; mirrored placements included."""
    handle = build_device_scene(six_face_box(offset))
    assert int(handle.data.geom.flat_mesh) != 0
    if not flat:
        handle.data.geom.flat_mesh = wp.uint64(0)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float64)
    edges = [(a + b) / 2 for i, a in enumerate(corners) for b in corners[i + 1:] if np.sum(a != b) == 1]
    rng = np.random.default_rng(4)
    surface = rng.uniform(-1, 1, (400, 3))
    surface[np.arange(400), rng.integers(0, 3, 400)] = rng.choice([-1.0, 1.0], 400)
    targets = np.concatenate([corners, np.array(edges), surface]) + offset
    o, d = [], []
    for eye in rng.uniform(-0.9, 0.9, (25, 3)):
        origin = eye + offset
        o.append(np.broadcast_to(origin, targets.shape))
        d.append(targets - origin)
    o32 = np.concatenate(o).astype(np.float32)
    d = np.tile(targets, (25, 1)) - o32.astype(np.float64)  # from the float32 origins the kernel sees
    dist = np.linalg.norm(d, axis=1)
    d32 = (d / dist[:, None]).astype(np.float32)
    t = cast_rays_prebuilt(handle, o32, d32, threads=1)["t"]
    missed = ~np.isfinite(t)
    assert not missed.any(), f"{missed.sum()} of {len(t)} rays left the six-object box (flat {flat})"
    assert np.all(t <= dist * (1 + 1e-5) + 4 * float(np.spacing(np.float32(offset + 1.0))))
