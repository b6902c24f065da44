"""Depth of field (thin lens, USD units): an edge blurs to the closed-form circle of confusion; in focus it
stays sharp; fStop 0 (or --no-dof) is the pinhole image exactly; a pinhole's Features are unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom

from warp_rt import RenderSettings, load_stage, render
from warp_rt.rendering.camera.thin_lens import circle_of_confusion_px
from warp_rt.core.camera_model import camera_model
from warp_rt.core.errors import StageError
from warp_rt.rendering.features import compute_features

W, H = 96, 8
FOCUS = 10.0
F_STOP = 8.0  # aperture 50 * 0.1 / 8 = 0.625 scene units


def edge_stage(path, plane_depth: float, f_stop: float = F_STOP, focus: float = FOCUS) -> str:
    """A camera at the origin looking down -Z at a half plane x >= 0 at z = -plane_depth."""
    stage = Usd.Stage.CreateNew(str(path))
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 1000.0))
    cam.CreateHorizontalApertureAttr(20.955)
    cam.CreateVerticalApertureAttr(20.955 * H / W)  # the image's aspect: the window is the aperture
    if f_stop is not None:
        cam.CreateFStopAttr(f_stop)
        cam.CreateFocusDistanceAttr(focus)
    mesh = UsdGeom.Mesh.Define(stage, "/Half")
    z = -plane_depth
    mesh.CreatePointsAttr([(0, -1000, z), (1000, -1000, z), (1000, 1000, z), (0, 1000, z)])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    stage.Save()
    return str(path)


def disk_edge_fraction(s: np.ndarray, radius: float) -> np.ndarray:
    """Fraction of a disk of ``radius`` centred at signed distance ``s`` from an edge lying on the + side."""
    t = np.clip(s / radius, -1.0, 1.0)
    return 0.5 + (t * np.sqrt(1.0 - t * t) + np.arcsin(t)) / math.pi


def model_profile(radius: float, edge: float) -> np.ndarray:
    """Disk edge spread sampled over each pixel (the pixel's box filter), at pixel centres."""
    sub = (np.arange(W)[:, None] + (np.arange(64)[None, :] + 0.5) / 64.0) - edge
    return disk_edge_fraction(sub, radius).mean(axis=1)


def fit_radius(profile: np.ndarray, edge: float) -> float:
    radii = np.linspace(1.0, 30.0, 2901)
    errs = [np.sum((model_profile(r, edge) - profile) ** 2) for r in radii]
    return float(radii[int(np.argmin(errs))])


def profile_of(film) -> np.ndarray:
    return film.beauty[..., 3].astype(np.float64).mean(axis=0)


INTEGRATORS = [
    pytest.param("raycast", id="raycast"),
    pytest.param("whitted", id="whitted", marks=pytest.mark.slow),
    pytest.param("path", id="path", marks=pytest.mark.slow),
    pytest.param("reference", id="reference", marks=pytest.mark.slow),
]


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_01_circle_of_confusion(tmp_path, integrator):
    depth = 5.0
    scene = load_stage(edge_stage(tmp_path / "edge.usda", depth))
    settings = RenderSettings(width=W, height=H, spp=256, integrator=integrator, aovs=())
    assert compute_features(scene, settings).depth_of_field
    film = render(scene, settings)
    model = camera_model(scene.cameras[0], W, H)
    expected = circle_of_confusion_px(scene.cameras[0], model, depth)
    assert expected == pytest.approx(0.625 * 5.0 / 50.0 * W / (20.955 / 50.0), rel=1e-6)  # 14.3 px (float apertures)
    diameter = 2.0 * fit_radius(profile_of(film), W / 2.0)
    assert diameter == pytest.approx(expected, rel=0.05)


def test_02_in_focus_edge_is_sharp(tmp_path):
    scene = load_stage(edge_stage(tmp_path / "focus.usda", FOCUS))
    film = render(scene, RenderSettings(width=W, height=H, spp=256, aovs=()))
    p = profile_of(film)
    x = np.arange(W) + 0.5
    width = np.interp(0.9, p, x) - np.interp(0.1, p, x)  # the profile rises monotonically
    assert np.all(np.diff(p) >= -1e-6)
    assert width <= 1.0


def test_03_fstop_zero_and_no_dof_are_the_pinhole(tmp_path):
    pinhole = load_stage(edge_stage(tmp_path / "pin.usda", 5.0, f_stop=None))
    zero = load_stage(edge_stage(tmp_path / "zero.usda", 5.0, f_stop=0.0))
    lens = load_stage(edge_stage(tmp_path / "lens.usda", 5.0))
    settings = RenderSettings(width=W, height=H, spp=4, aovs=())
    f_pin = compute_features(pinhole, settings)
    assert compute_features(zero, settings) == f_pin
    assert compute_features(lens, settings.replace(dof=False)) == f_pin
    assert not f_pin.depth_of_field and not f_pin.lens_distortion and f_pin.lens_model == 0
    from warp_rt.rendering.camera.device.camera import make_generate_camera_ray
    from warp_rt.rendering.integrators.shell import camera_kernel

    assert camera_kernel(compute_features(zero, settings)) is camera_kernel(f_pin)
    assert make_generate_camera_ray(f_pin) is make_generate_camera_ray(compute_features(zero, settings))
    assert make_generate_camera_ray(compute_features(lens, settings)) is not make_generate_camera_ray(f_pin)
    ref = render(pinhole, settings).beauty
    np.testing.assert_array_equal(render(zero, settings).beauty, ref)
    np.testing.assert_array_equal(render(lens, settings.replace(dof=False)).beauty, ref)


@pytest.mark.parametrize("f_stop,focus,match", [(-1.0, 10.0, "fStop must be >= 0"), (2.0, 0.0, "focusDistance"),
                                                (float("nan"), 10.0, "fStop is NaN")])
def test_04_bad_lens_values(tmp_path, f_stop, focus, match):
    with pytest.raises(StageError, match=match):
        load_stage(edge_stage(tmp_path / "bad.usda", 5.0, f_stop=f_stop, focus=focus))


def test_05_aperture_samplers_are_uniform():
    """concentric_disk and polygon_aperture on a 240 x 240 grid of (u, v): every point inside its shape,
    and the second moment equals the shape's (disk: E[r^2] = 1/2; regular n-gon of circumradius 1:
    E[r^2] = (1 + 2 cos^2(pi/n)) / 6)."""
    import warp as wp

    from warp_rt.rendering.device import init_warp
    from warp_rt.rendering.camera.device.lens import polygon_aperture
    from warp_rt.rendering.device.sampling import concentric_disk

    init_warp()

    @wp.kernel(module="unique")
    def sample_kernel(n: int, blades: int, out: wp.array(dtype=wp.vec2)):
        i, j = wp.tid()
        u = (float(i) + 0.5) / float(n)
        v = (float(j) + 0.5) / float(n)
        if blades >= 3:
            out[i * n + j] = polygon_aperture(u, v, blades)
        else:
            out[i * n + j] = concentric_disk(u, v)

    n = 240  # divisible by 5 and 6: each blade's triangle gets whole rows of u
    for blades in (0, 5, 6):
        out = wp.zeros(n * n, dtype=wp.vec2, device="cpu")
        wp.launch(sample_kernel, dim=(n, n), inputs=[n, blades, out], device="cpu")
        p = out.numpy().astype(np.float64)
        r2 = (p ** 2).sum(axis=1)
        assert np.abs(p.mean(axis=0)).max() < 2e-3
        if blades == 0:
            assert r2.max() <= 1.0 + 1e-6
            assert r2.mean() == pytest.approx(0.5, rel=2e-3)
        else:
            apothem = math.cos(math.pi / blades)
            normals = [(math.cos((2 * k + 1) * math.pi / blades), math.sin((2 * k + 1) * math.pi / blades))
                       for k in range(blades)]
            assert max((p @ np.array(nv)).max() for nv in normals) <= apothem + 1e-6
            assert r2.mean() == pytest.approx((1 + 2 * apothem**2) / 6, rel=3e-3)


def test_06_cost_study_dof_knob(tmp_path):
    """The cost study sweeps the samples a bokeh needs (and the pinhole) only for a camera with fStop > 0;
    the advisor's command line for the pinhole row says --no-dof."""
    import shlex

    from warp_rt.cli.commands import build_parser
    from warp_rt.cost.advisor import command_line
    from warp_rt.cost.knobs import sweep_points

    lens = load_stage(edge_stage(tmp_path / "lens.usda", 5.0))
    pinhole = load_stage(edge_stage(tmp_path / "pin.usda", 5.0, f_stop=None))
    points = [p for p in sweep_points(lens, None, 16) if p.knob == "dof spp"]
    assert [p.value for p in points] == ["pinhole 16", "1", "4", "16", "64", "256"]
    assert points[0].settings["dof"] is False and [p.baseline for p in points].count(True) == 1
    assert not [p for p in sweep_points(pinhole, None, 16) if p.knob == "dof spp"]
    args = build_parser().parse_args(shlex.split(command_line("s.usda", points[0].settings))[1:])
    assert args.dof is False and args.spp == 16
