"""Case 4: refraction.  Total internal reflection at and around the critical angle, ior = 1, very high
ior, rays leaving glass through a tangent point, touching and nested glass, flipped normals.

Known answers:

* Snell's window: a camera inside a glass slab looks up through its top face at a uniformly
  emitting ceiling.  At internal angle theta the ceiling is seen with T / (1 - R^2) of its
  radiance (T = 1 - R, R the exact Fresnel reflectance from glass to air; the reflected part
  bounces between the parallel faces), and nothing beyond the critical angle asin(1 / ior),
  where T falls continuously to 0.  Compared pixel by pixel with float64 Fresnel.
* White furnace for glass: clear glass (opacity 0, no opaque lobe) under a constant dome of
  radiance L splits every ray into R + T = 1, so every pixel is L up to the weight left when
  the depth runs out, whatever the ior, shape, nesting or normal orientation.
* ior = 1: an index-matched object is invisible: the image is the image without it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scene_builders import SPHERE, camera, make_scene, translate

from warp_rt.core.camera_model import camera_model, generate_rays
from warp_rt.core.scene import Material

from .helpers import BLACK, box_prototype, dome, glass, render, uv_sphere_prototype

CEILING = 2.0  # radiance of the emitting ceiling
DOWN_EMITTER = Material(path="/ceiling", diffuse_color=(0.0, 0.0, 0.0), emissive_color=(CEILING,) * 3,
                        use_specular_workflow=True, specular_color=(0.0, 0.0, 0.0), roughness=1.0)


def fresnel64(cos_i: np.ndarray, eta: float) -> np.ndarray:
    """Unpolarised exact Fresnel reflectance, eta = n_t / n_i, float64; 1 under TIR."""
    c = np.clip(cos_i, 0.0, 1.0)
    sin2_t = (1.0 - c * c) / (eta * eta)
    cos_t = np.sqrt(np.maximum(0.0, 1.0 - sin2_t))
    rs = (c - eta * cos_t) / (c + eta * cos_t)
    rp = (eta * c - cos_t) / (eta * c + cos_t)
    return np.where(sin2_t >= 1.0, 1.0, 0.5 * (rs * rs + rp * rp))


def snell_window_scene(ior: float, size: int):
    """Glass slab z in [-1, 0] (huge in x, y), camera inside at z = -0.5 looking up with a 2 x 60 degree
    view, a downward-emitting ceiling at z = 0.5, a black floor under the slab."""
    slab = box_prototype((-1e3, -1e3, -1.0), (1e3, 1e3, 0.0), material=1, path="/Slab")
    floor = box_prototype((-1e3, -1e3, -3.0), (1e3, 1e3, -2.0), material=2, path="/Floor")
    ceiling = box_prototype((-1e3, -1e3, 0.5), (1e3, 1e3, 1.5), material=0, path="/Ceiling")
    # tan(60 deg) = focal / (h_ap / 2): h_ap = 2 * focal * tan(60)
    focal = 10.0
    cam = camera(eye=(0.0, 0.0, -0.5), target=(0.0, 0.0, 1.0), focal=focal, h_ap=2 * focal * math.tan(math.radians(60)),
                 clip=(1e-3, 1e4))
    return make_scene(prototypes=[ceiling, slab, floor], placements=[(0, np.eye(4)), (1, np.eye(4)), (2, np.eye(4))],
                      materials=(DOWN_EMITTER, glass(ior), BLACK), cameras=[cam])


def expected_window(scene, size: int, ior: float, at=(0.5, 0.5)) -> tuple[np.ndarray, np.ndarray]:
    """(expected radiance [H, W], cos of the internal angle [H, W]) for the rays through pixel + ``at``."""
    model = camera_model(scene.cameras[0], size, size)
    ys, xs = np.mgrid[0:size, 0:size]
    _, d = generate_rays(model, xs.ravel() + at[0], ys.ravel() + at[1])
    cos_i = (d[:, 2] / np.linalg.norm(d, axis=1)).reshape(size, size)
    r = fresnel64(cos_i, 1.0 / ior)  # from glass (ior) into air (1)
    value = CEILING * (1.0 - r) / (1.0 - r * r + 1e-300)
    return np.where(r >= 1.0, 0.0, value), cos_i


@pytest.mark.parametrize("ior", [1.33, 1.5, 2.4])
def test_snells_window_whitted(ior):
    """TIR at and around the critical angle: exact Fresnel transmission inside, black beyond."""
    size = 31
    scene = snell_window_scene(ior, size)
    film = render(scene, width=size, height=size, integrator="whitted", max_depth=24, min_weight=1e-7)
    expected, cos_i = expected_window(scene, size, ior)
    got = film.beauty[..., 0]
    cos_c = math.sqrt(1.0 - 1.0 / ior**2)
    inside = cos_i > cos_c + 1e-3
    beyond = cos_i < cos_c - 1e-3
    assert inside.sum() > 40 and beyond.sum() > 40, "the view must span the critical angle"
    np.testing.assert_allclose(got[inside], expected[inside], rtol=2e-4, atol=1e-6)
    assert np.all(got[beyond] == 0.0), "light beyond the critical angle: TIR leaked"
    # within 1e-3 of the critical cosine T is still falling steeply to 0: bounded by its value 1e-3 inside
    band = ~inside & ~beyond
    r = fresnel64(cos_i[band] + 1e-3, 1.0 / ior)
    assert np.all(got[band] <= CEILING * (1.0 - r) / (1.0 - r * r) * (1 + 2e-4))


def test_snells_window_path_tracer():
    """The path tracer picks reflection or refraction with probability R, T (weight 1): the mean over
    rings of equal internal angle matches the same answer; beyond the critical angle exactly 0."""
    ior, size = 1.5, 24
    scene = snell_window_scene(ior, size)
    film = render(scene, width=size, height=size, integrator="path", max_depth=5, spp=64, sampler="independent",
                  check_threads=False)
    expected, cos_i = expected_window(scene, size, ior)
    got = film.beauty[..., 0]
    cos_c = math.sqrt(1.0 - 1.0 / ior**2)
    # samples jitter over the pixel (5 degrees here): judge by the cosines at its corners
    corners = [expected_window(scene, size, ior, (dx, dy))[1] for dx in (0.0, 1.0) for dy in (0.0, 1.0)]
    lo, hi = np.min(corners, axis=0), np.max(corners, axis=0)
    beyond = hi < cos_c
    assert beyond.sum() > 40
    assert np.all(got[beyond] == 0.0)
    inside = lo > cos_c
    # per pixel: a Bernoulli mean of 64 samples of value L (or L after R-R reflections): 5 sigma
    sigma = CEILING * np.sqrt(np.clip(expected / CEILING * (1 - expected / CEILING), 1e-4, None) / 64)
    assert np.all(np.abs(got[inside] - expected[inside]) <= 5 * sigma[inside] + 0.05 * CEILING)
    assert abs(got[inside].mean() - expected[inside].mean()) <= 0.02 * CEILING


def furnace(shapes=(), prototypes=(), placements=(), materials=None, L=1.0, eye=(0.0, -6.0, 1.0)):
    cam = camera(eye=eye, target=(0.0, 0.0, 0.0), focal=35.0, clip=(1e-3, 1e3))
    return make_scene(shapes=list(shapes), prototypes=list(prototypes), placements=list(placements),
                      materials=materials, lights=[dome(L)], cameras=[cam])


def assert_furnace(scene, L=1.0, loss=2e-3, mean_loss=2e-3, path_spp=8):
    """Whitted: every pixel in [L (1 - loss), L], their mean >= L (1 - mean_loss); path: per-sample values
    are L, so the mean is close to it (Russian roulette only reweights).  No NaN anywhere (render checks).

    Energy is only lost where a ray is still inside when the depth runs out: faceted glass traps rays
    by total internal reflection (as a cut gem does), so meshes get a per-pixel ``loss`` of up to 1.
    """
    w = render(scene, integrator="whitted", max_depth=16, min_weight=1e-6, aovs=("instance_id",))
    glass_px = w.aovs["instance_id"] > 0
    assert glass_px.sum() > 30
    values = w.beauty[..., :3]
    assert values.max() <= L * (1.0 + 1e-5), f"whitted created energy: {values.max()}"
    assert values[glass_px].min() >= L * (1.0 - loss), f"whitted lost energy: {values[glass_px].min()}"
    assert values[glass_px].mean() >= L * (1.0 - mean_loss), f"whitted lost energy: {values[glass_px].mean()}"
    p = render(scene, integrator="path", max_depth=12, spp=path_spp, check_threads=False)
    pv = p.beauty[..., :3]
    assert abs(pv[glass_px].mean() - L) <= (0.03 + mean_loss) * L, pv[glass_px].mean()


@pytest.mark.parametrize("ior", [1.0001, 1.5, 10.0, 100.0])
def test_glass_sphere_in_a_furnace(ior):
    """Analytic glass sphere, from barely-bending to nearly-mirror ior: R + T = 1 at every interface;
    the silhouette pixels test rays entering and leaving through (near-)tangent points."""
    scene = furnace(shapes=[(SPHERE, np.eye(4), (1.5,), 0)], materials=(glass(ior),))
    # ior 100 reflects 96% at normal incidence: rays entering bounce inside for dozens of segments
    assert_furnace(scene, loss=2e-3 if ior < 50 else 5e-2, mean_loss=2e-3 if ior < 50 else 4e-2)


def test_glass_mesh_sphere_touching_and_nested():
    """A mesh glass sphere touching an analytic one at a point, and a smaller glass sphere nested in
    it (the renderer has no medium stack: each interface uses its own ior against air, still R + T = 1)."""
    mesh = uv_sphere_prototype(1.0, segments=32, rings=16, material=0)
    shapes = [(SPHERE, translate(2.0, 0.0, 0.0), (1.0,), 1), (SPHERE, translate(-1.0, 0.0, 0.0), (0.4,), 2)]
    scene = furnace(shapes=shapes, prototypes=[mesh], placements=[(0, translate(-1.0, 0.0, 0.0))],
                    materials=(glass(1.5), glass(1.9, "/g2"), glass(1.2, "/g3")), eye=(0.0, -7.0, 0.5))
    assert_furnace(scene, loss=1.0, mean_loss=0.03)


def test_glass_with_flipped_normals():
    """An inward-wound closed glass mesh: rays 'enter' through back faces (eta inverted, TIR from
    outside), and the invariant still holds; so does an authored-normal mesh whose normals point in."""
    inward = uv_sphere_prototype(1.2, material=0)
    inward = inward.__class__(inward.path, inward.points, inward.triangles[:, ::-1].copy(), None,
                              inward.triangle_materials)
    scene = furnace(prototypes=[inward], placements=[(0, np.eye(4))], materials=(glass(1.5),))
    assert_furnace(scene, loss=1.0, mean_loss=0.05)
    box = box_prototype((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0), material=0, inward=True)
    scene = furnace(prototypes=[box], placements=[(0, np.eye(4))], materials=(glass(1.5),))
    assert_furnace(scene, loss=1.0, mean_loss=0.05)


@pytest.mark.parametrize("integrator", ["whitted", "path"])
def test_ior_one_is_invisible(integrator):
    """ior 1 (and opacity 0): no bending, no reflection: the image equals the image without the object."""
    stripes = [box_prototype((x, -20.0, -6.0), (x + 1.0, 20.0, -5.0), material=k % 2 + 1, path=f"/S{x}")
               for k, x in enumerate(range(-8, 8, 2))]
    cam = camera(eye=(0.3, -2.0, 4.0), target=(0.0, 0.0, -5.0), focal=30.0, clip=(1e-3, 1e3))
    pure = dict(diffuse_color=(0.0, 0.0, 0.0), use_specular_workflow=True, specular_color=(0.0, 0.0, 0.0))
    mats = (glass(1.0), Material(path="/e1", emissive_color=(1.0, 0.5, 0.25), **pure),
            Material(path="/e2", emissive_color=(0.1, 0.2, 0.9), **pure))
    placements = [(k, np.eye(4)) for k in range(len(stripes))]
    with_ball = make_scene(prototypes=stripes, placements=placements, shapes=[(SPHERE, np.eye(4), (1.5,), 0)],
                           materials=mats, cameras=[cam])
    without = make_scene(prototypes=stripes, placements=placements, materials=mats, cameras=[cam])
    kw = dict(integrator=integrator, max_depth=6, spp=1 if integrator == "whitted" else 4, aovs=())
    a = render(with_ball, **kw).beauty[..., :3]
    b = render(without, **kw).beauty[..., :3]
    np.testing.assert_allclose(a, b, atol=1e-6)
    assert b.max() > 0.5  # the stripes are in view
