"""Radar known answers: PO RCS against closed forms, Doppler from motion, CFAR false-alarm rate,
Swerling 0 detection probability, determinism, bad inputs."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import warp_rt
from warp_rt.core.errors import SettingsError, StageError
from warp_rt.sensors.radar import RadarSettings, load_preset, scan, scan_frame, signal
from warp_rt.sensors.radar.rcs import monostatic_rcs

from .radar_stages import dihedral, new_stage, plate, sphere, trihedral, xform

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

SMALL = str(Path(__file__).with_name("small_radar.toml"))
LAM = 0.0039  # 77 GHz [m]


def _db(x: float) -> float:
    return 10.0 * math.log10(x)


def _scene(tmp_path, name, build, time=None):
    p = tmp_path / f"{name}.usda"
    st = new_stage(p)
    build(st)
    st.Save()
    return warp_rt.load_stage(str(p), time=time, default_light=False)


# ---- RCS: physical optics against closed forms --------------------------------------------------------

RCS_CASES = {
    # name: (builder, incident direction, target centre, grid extent [m], tube width [m], closed form [m^2])
    "plate": (lambda st: plate(st, a=0.2), (1, 0, 0), (0, 0, 0), 0.3, 0.01, 4 * math.pi * 0.2 ** 4 / LAM ** 2),
    "dihedral": (lambda st: dihedral(st, a=0.1, b=0.2), (1, 0, 0), (0, 0, 0), 0.3, 0.005,
                 8 * math.pi * 0.1 ** 2 * 0.2 ** 2 / LAM ** 2),
    "trihedral": (lambda st: trihedral(st, a=0.1), -np.ones(3) / math.sqrt(3), (0.03, 0.03, 0.03), 0.3, 0.003,
                  4 * math.pi * 0.1 ** 4 / (3 * LAM ** 2)),
    "sphere": (lambda st: sphere(st, r=0.1), (1, 0, 0), (0, 0, 0), 0.25, 0.001, math.pi * 0.1 ** 2),
}


@pytest.mark.parametrize("name", list(RCS_CASES))
def test_rcs_matches_closed_form(tmp_path, name):
    """Normal incidence (the trihedral: along its symmetry axis): PO RCS within 1 dB of the closed form;
    the dihedral and trihedral through their double and triple bounces."""
    build, d, c, extent, spacing, closed = RCS_CASES[name]
    sigma, sc = monostatic_rcs(_scene(tmp_path, name, build), d, c, extent, spacing, LAM, scatterers=True)
    err = _db(sigma / closed)
    print(f"{name}: {err:+.3f} dB")
    assert abs(err) < 1.0
    expected_bounces = {"plate": 1, "sphere": 1, "dihedral": 2, "trihedral": 3}[name]
    strongest = np.bincount(sc.bounces, np.abs(sc.sqrt_rcs)).argmax()
    assert strongest == expected_bounces


def test_plate_rcs_follows_sinc_lobe_to_first_null(tmp_path):
    """A square plate of side a turned by theta: sigma = 4 pi A^2 / lambda^2 cos^2 theta sinc^2(k a sin theta)."""
    a = 0.2
    scene = _scene(tmp_path, "plate", lambda st: plate(st, a=a))
    peak = 4 * math.pi * a ** 4 / LAM ** 2
    k = 2 * math.pi / LAM
    null = math.asin(LAM / (2 * a))
    for frac in (0.0, 0.25, 0.5, 0.75, 0.9, 1.0):
        th = frac * null
        sigma = monostatic_rcs(scene, (math.cos(th), math.sin(th), 0.0), (0, 0, 0), 0.3, 0.01, LAM)
        x = k * a * math.sin(th)
        closed = peak * math.cos(th) ** 2 * (1.0 if x == 0 else (math.sin(x) / x) ** 2)
        assert abs(sigma - closed) / peak < 0.01, (frac, sigma / peak, closed / peak)
        if frac <= 0.75:
            assert abs(_db(sigma / closed)) < 1.0


def test_dielectric_plate_scales_by_fresnel_coefficient(tmp_path):
    """eps_r = 4 at normal incidence: Gamma = (1 - 2) / (1 + 2) = -1/3, sigma = sigma_PEC / 9."""
    pec = monostatic_rcs(_scene(tmp_path, "pec", lambda st: plate(st, a=0.2)), (1, 0, 0), (0, 0, 0), 0.3, 0.01, LAM)
    die = monostatic_rcs(_scene(tmp_path, "die", lambda st: plate(st, a=0.2, eps=4.0)), (1, 0, 0), (0, 0, 0), 0.3,
                         0.01, LAM)
    assert die / pec == pytest.approx(1.0 / 9.0, rel=1e-4)


# ---- Doppler from motion --------------------------------------------------------------------------------

def _rotated_trihedral(st, path: str, a: float = 0.1) -> None:
    """A trihedral under ``path`` whose boresight looks down -X (toward a radar at the origin)."""
    from pxr import Gf, UsdGeom

    trihedral(st, path, a=a)
    r = Gf.Rotation(Gf.Vec3d(1, 1, 1).GetNormalized(), Gf.Vec3d(-1, 0, 0))
    UsdGeom.Xformable(st.GetPrimAtPath(path)).AddOrientOp().Set(Gf.Quatf(r.GetQuat()))


@pytest.mark.parametrize("noise", [False, True])
def test_approaching_corner_reflector_range_and_velocity(tmp_path, noise):
    """A trihedral at 6 m moving toward the radar at 5 m/s: one detection within one range bin of 6 m and
    one velocity bin of -5 m/s, labelled with 3 bounces and the target's instance."""
    v = 5.0

    def build(st):
        xform(st, "/World/Radar")
        xform(st, "/World/Target", samples={0: (6.0 + 0.5 * v, 0, 0), 24: (6.0 - 0.5 * v, 0, 0)})
        _rotated_trihedral(st, "/World/Target/Tri")

    scene = _scene(tmp_path, "approach", build, time=12.0)
    spec = load_preset(SMALL)
    res = scan_frame(scene, "/World/Radar", RadarSettings(preset=SMALL, time=12.0, noise=noise, seed=3))
    d = res.detections
    assert len(d) >= 1
    best = d[np.argmax(d["snr_db"])]
    apex = 6.0 - 0.1 / math.sqrt(3) * 0.0  # the corner itself at 6 m
    assert abs(best["range"] - apex) < spec.range_resolution_m
    assert abs(best["radial_velocity"] + v) < spec.velocity_resolution_mps
    assert best["bounces"] == 3
    assert best["instance_id"] != 0
    assert abs(best["azimuth"]) < math.radians(3.0)


def test_crossing_target_radial_velocity_follows_line_of_sight(tmp_path):
    """CARLA #2328 regression: a sphere crossing at 8 m with speed v along +Y: v_r = v sin(azimuth)
    (v times the cosine of the angle between its motion and the line of sight), the sign included."""
    v = 10.0
    spec = load_preset(SMALL)
    for y in (-3.0, 0.0, 3.0):
        def build(st, y=y):
            xform(st, "/World/Radar")
            xform(st, "/World/Target", samples={0: (8.0, y - 0.5 * v, 0), 24: (8.0, y + 0.5 * v, 0)})
            sphere(st, "/World/Target/Ball", r=0.2)

        scene = _scene(tmp_path, f"cross{y}", build, time=12.0)
        d = scan(scene, "/World/Radar", RadarSettings(preset=SMALL, time=12.0, noise=False))
        best = d[np.argmax(d["snr_db"])]
        az = math.atan2(y, 8.0)
        assert abs(best["azimuth"] - az) < math.radians(4.0)
        assert abs(best["radial_velocity"] - v * math.sin(az)) < spec.velocity_resolution_mps, (y, best)


def test_sensor_velocity_counts(tmp_path):
    """A static trihedral and a radar driving toward it at 4 m/s: v_r = -4 m/s."""
    def build(st):
        xform(st, "/World/Radar", samples={0: (-2.0, 0, 0), 24: (2.0, 0, 0)})
        xform(st, "/World/Target", translate=(6.0, 0, 0))
        _rotated_trihedral(st, "/World/Target/Tri")

    scene = _scene(tmp_path, "ego", build, time=12.0)
    d = scan(scene, "/World/Radar", RadarSettings(preset=SMALL, time=12.0, noise=False))
    best = d[np.argmax(d["snr_db"])]
    assert abs(best["range"] - 6.0) < load_preset(SMALL).range_resolution_m
    assert abs(best["radial_velocity"] + 4.0) < load_preset(SMALL).velocity_resolution_mps


# ---- CFAR and detection statistics ----------------------------------------------------------------------

@pytest.mark.parametrize("mode", ["ca", "so"])
def test_cfar_false_alarm_rate_on_noise(mode):
    """Noise only: the CFAR's false alarms per cell within 20 % of the preset's rate (1e-3 here)."""
    spec = load_preset(SMALL).replace(false_alarm_rate=1.0e-3, cfar_mode=mode)
    rng = np.random.default_rng(5)
    empty = signal.echoes_from_rcs(spec, [], [], [], [], np.zeros((0, 3)), np.zeros((0, 3)))
    hits = cells = 0
    for _ in range(60):
        rd = signal.range_doppler(spec, signal.synthesize(spec, empty, True, rng))
        det, _ = signal.cfar(spec, np.sum(np.abs(rd) ** 2, axis=0))
        hits += int(det.sum())
        cells += det.size
    rate = hits / cells
    assert abs(rate / spec.false_alarm_rate - 1.0) < 0.2, rate


def _pd_theory(spec, snr: float) -> float:
    """Swerling 0 (steady target) detection probability under CA-CFAR: the non-central chi-square tail
    (Marcum Q) averaged over the training mean's (Satterthwaite) gamma distribution."""
    from scipy import integrate, stats

    m = spec.virtual_antennas
    t = spec.cfar_training_cells
    wr, wd = signal.windows(spec)
    rho_r, rho_d = signal._window_correlation(wr, t), signal._window_correlation(wd, t)
    n = 4 * t
    srho = 2 * signal._block_sum(rho_r, t) + 2 * signal._block_sum(rho_d, t)
    k_t = n * n * m / srho
    alpha = stats.f.isf(spec.false_alarm_rate, 2 * m, 2 * k_t)
    # training mean / mu ~ Gamma(k_t, scale m / k_t); 2 CUT / mu ~ ncx2(2m, 2 m snr)
    gam = stats.gamma(k_t, scale=m / k_t)
    f = lambda z: stats.ncx2.sf(2 * alpha * z, 2 * m, 2 * m * snr) * gam.pdf(z)
    return integrate.quad(f, 0, gam.ppf(1 - 1e-12), limit=200)[0]


@pytest.mark.parametrize("mode", ["ca", "so"])
def test_detection_probability_matches_swerling0(mode):
    """A steady target at a bin centre with a given per-cell SNR: detected as often as Marcum Q says."""
    spec = load_preset(SMALL).replace(false_alarm_rate=1.0e-4, cfar_mode=mode)
    wr, wd = signal.windows(spec)
    snr = 10.0 ** (3.0 / 10.0)  # per antenna, in the range-Doppler cell
    mu = signal.noise_power_w(spec) * np.sum(wr ** 2) * np.sum(wd ** 2)
    amp = math.sqrt(snr * mu) / (np.sum(wr) * np.sum(wd))
    rbin, vbin = 20, 0
    path = 2 * rbin * spec.range_resolution_m
    # the range-Doppler coupling shifts the beat by f0 dtau: a velocity of 0 keeps the target on its bin
    echoes = signal.Echoes(np.array([amp + 0j]), np.array([path]), np.array([0.0]), np.array([[1.0, 0, 0]]),
                           np.array([[1.0, 0, 0]]), np.zeros(1, np.uint32), np.zeros(1, np.uint32), np.ones(1, np.uint8))
    # the beat sits at rbin only if S tau * samples / fs is an integer: check the geometry first
    assert spec.slope_hz_per_s * path / signal.C * spec.adc_samples / spec.sample_rate_hz == pytest.approx(rbin)
    rng = np.random.default_rng(11)
    trials, found = 400, 0
    for _ in range(trials):
        rd = signal.range_doppler(spec, signal.synthesize(spec, echoes, True, rng))
        det, _ = signal.cfar(spec, np.sum(np.abs(rd) ** 2, axis=0))
        found += bool(det[spec.loops_per_frame // 2 + vbin, rbin])
    pd, theory = found / trials, _pd_theory(spec, snr)
    assert 0.15 < theory < 0.85  # a test in the steep part of the curve
    assert abs(pd - theory) < 0.08, (pd, theory)


# ---- determinism and bad inputs -------------------------------------------------------------------------

def _approach_scene(tmp_path):
    def build(st):
        xform(st, "/World/Radar")
        xform(st, "/World/Target", samples={0: (8.0, 1.0, 0), 24: (6.0, 1.0, 0)})
        _rotated_trihedral(st, "/World/Target/Tri")
        plate(st, "/World/Wall", a=2.0, x=12.0, eps=5.0)

    return _scene(tmp_path, "approach2", build, time=12.0)


def test_same_seed_same_detections_any_thread_count(tmp_path):
    scene = _approach_scene(tmp_path)
    base = RadarSettings(preset=SMALL, time=12.0, seed=7)
    one = scan_frame(scene, "/World/Radar", replace(base, threads=1))
    two = scan_frame(scene, "/World/Radar", replace(base, threads=2))
    assert len(one.detections) >= 2
    assert np.array_equal(one.detections, two.detections)
    assert np.array_equal(one.cube, two.cube)
    other = scan_frame(scene, "/World/Radar", replace(base, seed=8))
    assert not np.array_equal(one.cube, other.cube)


def test_bad_inputs_give_one_line_errors(tmp_path):
    scene = _approach_scene(tmp_path)
    with pytest.raises(SettingsError, match="unknown radar preset"):
        scan(scene, "/World/Radar", RadarSettings(preset="no_such_radar"))
    with pytest.raises(StageError, match="no such prim"):
        scan(scene, "/World/Missing", RadarSettings(preset=SMALL))
    bad = _scene(tmp_path, "bad", lambda st: (xform(st, "/World/Radar"), plate(st, a=1.0, x=5.0, eps=-2.0)))
    with pytest.raises(StageError, match="radarPermittivity must be > 0"):
        scan(bad, "/World/Radar", RadarSettings(preset=SMALL))
    out = tmp_path / "d.ply"
    r = subprocess.run([sys.executable, "-m", "warp_rt.cli", "radar", str(tmp_path / "bad.usda"), "--sensor",
                        "/World/Radar", "--preset", SMALL, "-o", str(out)], capture_output=True, text=True, check=False)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and r.stderr.startswith("warp-rt: error:")
    assert not out.exists()


def test_cli_writes_ply_exr_and_cube(tmp_path):
    """The command's outputs hold what scan() returns (PLY fields, the map and the cube's shape)."""
    from warp_rt.sensors.lidar.output import read_ply

    _approach_scene(tmp_path)
    out, rd, cube = tmp_path / "d.ply", tmp_path / "rd.exr", tmp_path / "c.npy"
    r = subprocess.run([sys.executable, "-m", "warp_rt.cli", "radar", str(tmp_path / "approach2.usda"), "--sensor",
                        "/World/Radar", "--preset", SMALL, "-o", str(out), "--time", "12", "--range-doppler", str(rd),
                        "--adc-cube", str(cube), "--no-noise"], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    pts = read_ply(out)
    assert list(pts.dtype.names)[:11] == ["x", "y", "z", "range", "azimuth", "elevation", "radial_velocity",
                                          "rcs_dbsm", "snr_db", "instance_id", "semantic_id"]
    spec = load_preset(SMALL)
    assert np.load(cube).shape == (spec.virtual_antennas, spec.loops_per_frame, spec.adc_samples)
    import OpenEXR

    with OpenEXR.File(str(rd)) as f:
        assert f.channels()["power"].pixels.shape == (spec.loops_per_frame, spec.adc_samples)
    near = pts[np.argmin(np.abs(pts["range"] - 7.07))]
    assert abs(near["radial_velocity"] + 2.0 * 7.0 / math.hypot(7.0, 1.0)) < spec.velocity_resolution_mps


def test_snr_and_rcs_of_a_plate_follow_the_radar_equation(tmp_path):
    """A 5 cm conductor plate at 10 m on boresight (far field): the detection's SNR is the radar equation's
    (Pt G^2 lambda^2 sigma / ((4 pi)^3 R^4) over k T0 F fs, times the FFTs' coherent gains) and its
    rcs_dbsm the plate's 4 pi A^2 / lambda^2, each within 1 dB."""
    a, r = 0.05, 10.0
    spec = load_preset(SMALL).replace(azimuth_fov_deg=1.0, elevation_fov_deg=1.0, tube_spacing_deg=0.005)

    def build(st):
        xform(st, "/World/Radar")
        plate(st, a=a, x=r)

    scene = _scene(tmp_path, "snr", build)
    d = scan(scene, "/World/Radar", RadarSettings(spec=spec, noise=False))
    best = d[np.argmax(d["snr_db"])]
    lam = spec.wavelength_m
    sigma = 4 * math.pi * a ** 4 / lam ** 2
    g = 10 ** (spec.gain_dbi / 10)
    p_r = 10 ** (spec.tx_power_dbm / 10) * 1e-3 * g * g * lam ** 2 * sigma / ((4 * math.pi) ** 3 * r ** 4)
    wr, wd = signal.windows(spec)
    gain = np.sum(wr) ** 2 / np.sum(wr ** 2) * np.sum(wd) ** 2 / np.sum(wd ** 2)
    snr = p_r / signal.noise_power_w(spec) * gain
    print(f"snr {best['snr_db']:.2f} dB vs {_db(snr):.2f}; rcs {best['rcs_dbsm']:.2f} vs {_db(sigma):.2f} dBsm")
    assert abs(best["range"] - r) < spec.range_resolution_m
    assert abs(best["snr_db"] - _db(snr)) < 1.0
    assert abs(best["rcs_dbsm"] - _db(sigma)) < 1.0


def test_omniverse_radar_attributes_are_read(tmp_path):
    """omni:sensor:WpmDmat:waveLengthMm moves the carrier, traceTreeDepth sets the bounces."""
    from pxr import Sdf

    def build(st):
        prim = xform(st, "/World/Radar").GetPrim()
        prim.CreateAttribute("omni:sensor:WpmDmat:waveLengthMm", Sdf.ValueTypeNames.Float).Set(3.8)
        prim.CreateAttribute("omni:sensor:WpmDmat:traceTreeDepth", Sdf.ValueTypeNames.Int).Set(1)
        xform(st, "/World/Target", translate=(6.0, 0, 0))
        _rotated_trihedral(st, "/World/Target/Tri")

    scene = _scene(tmp_path, "omni", build)
    res = scan_frame(scene, "/World/Radar", RadarSettings(preset=SMALL, noise=False))
    assert res.spec.wavelength_m == pytest.approx(3.8e-3, rel=1e-5)
    assert res.spec.max_bounces == 1
    assert len(res.echoes.bounces) and res.echoes.bounces.max() == 1  # no triple bounce: the corner is weak


def test_multipath_ghost_in_a_metal_wall(tmp_path):
    """A metal wall along the line of sight (y = 2 m) and a 0.3 m plate at (8, 0) turned to face the radar's
    mirror image (0, 4): the radar -> wall -> plate -> wall -> radar path is a ghost at the plate's range
    from the image, 8.94 m, and azimuth atan(4 / 8) = 26.6 deg, labelled with 3 bounces."""
    h = 0.15
    n = np.array([-8.0, 4.0, 0.0]) / math.hypot(8.0, 4.0)  # toward the image radar
    u = np.array([-n[1], n[0], 0.0])
    c = np.array([8.0, 0.0, 0.0])
    corners = [tuple(c + a * h * u + b * h * np.array([0, 0, 1.0])) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]

    def build(st):
        from .radar_stages import mesh

        xform(st, "/World/Radar")
        mesh(st, "/World/Plate", corners, [(0, 1, 2, 3)])
        mesh(st, "/World/Wall", [(0, 2, -2), (20, 2, -2), (20, 2, 2), (0, 2, 2)], [(0, 1, 2, 3)])

    scene = _scene(tmp_path, "ghost", build)
    spec = load_preset(SMALL)
    d = scan(scene, "/World/Radar", RadarSettings(preset=SMALL, noise=False))
    ghost = d[d["bounces"] == 3]
    assert len(ghost)
    g = ghost[np.argmax(ghost["snr_db"])]
    assert abs(g["range"] - math.hypot(8.0, 4.0)) < spec.range_resolution_m
    assert abs(g["azimuth"] - math.atan2(4.0, 8.0)) < math.radians(4)
    assert g["snr_db"] > d[d["bounces"] == 1]["snr_db"].max()  # the plate faces away from the radar itself


def test_smooth_wall_at_grazing_incidence_stays_dark(tmp_path):
    """A 20 x 4 m metal wall along the line of sight (y = 2 m) has no specular point in the field of view:
    its PO return, coherently summed over thousands of tubes, stays below -30 dBsm in every detection
    (regression: merged echoes once lost their relative carrier phases and added up to 0 .. +14 dBsm)."""
    from .radar_stages import mesh

    def build(st):
        xform(st, "/World/Radar")
        mesh(st, "/World/Wall", [(0, 2, -2), (20, 2, -2), (20, 2, 2), (0, 2, 2)], [(0, 1, 2, 3)])

    d = scan(_scene(tmp_path, "wall", build), "/World/Radar", RadarSettings(preset=SMALL, noise=False))
    assert len(d) == 0 or d["rcs_dbsm"].max() < -30.0


def test_cli_frames_advance_the_stage_time(tmp_path):
    """--frames 2 writes NAME_0000.ply and NAME_0001.ply, the second 1 / frame_rate later: the trihedral
    moving at 1 m/s toward the radar (over 24 time codes) is 1 / 20 m closer in the interpolated range."""
    from warp_rt.sensors.lidar.output import read_ply

    _approach_scene(tmp_path)
    out = tmp_path / "f.ply"
    r = subprocess.run([sys.executable, "-m", "warp_rt.cli", "radar", str(tmp_path / "approach2.usda"), "--sensor",
                        "/World/Radar", "--preset", SMALL, "-o", str(out), "--time", "6", "--frames", "2",
                        "--no-noise"], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    a, b = read_ply(tmp_path / "f_0000.ply"), read_ply(tmp_path / "f_0001.ply")
    ra = a["range"][np.argmin(np.abs(a["range"] - 7.57))]  # the trihedral (the wall at 12 m is static)
    rb = b["range"][np.argmin(np.abs(b["range"] - 7.57))]
    dt = 1.0 / load_preset(SMALL).frame_rate_hz
    assert rb - ra == pytest.approx(-2.0 * 7.5 / math.hypot(7.5, 1.0) * dt, abs=0.03)


def test_permittivity_is_inherited_from_an_ancestor(tmp_path):
    """primvars:warp_rt:radarPermittivity = 4 on a parent Xform applies to the plate under it (1/9 of PEC)."""
    from .radar_stages import conductor

    def build(st):
        parent = xform(st, "/World/Group")
        conductor(parent.GetPrim(), 4.0)
        plate(st, "/World/Group/Plate", a=0.2, eps=None)

    die = monostatic_rcs(_scene(tmp_path, "inherit", build), (1, 0, 0), (0, 0, 0), 0.3, 0.01, LAM)
    pec = monostatic_rcs(_scene(tmp_path, "pec2", lambda st: plate(st, a=0.2)), (1, 0, 0), (0, 0, 0), 0.3, 0.01, LAM)
    assert die / pec == pytest.approx(1.0 / 9.0, rel=1e-4)


def test_camera_prim_with_camera_axes(tmp_path):
    """A UsdGeom.Camera looks down its -Z: with axes="camera" a trihedral 6 m down -Z is on boresight."""
    from pxr import Gf, UsdGeom

    def build(st):
        UsdGeom.Camera.Define(st, "/World/Cam")
        from .radar_stages import trihedral

        xform(st, "/World/Target", translate=(0.0, 0.0, -6.0))
        trihedral(st, "/World/Target/Tri", a=0.1)
        r = Gf.Rotation(Gf.Vec3d(1, 1, 1).GetNormalized(), Gf.Vec3d(0, 0, 1))  # boresight toward the camera
        UsdGeom.Xformable(st.GetPrimAtPath("/World/Target/Tri")).AddOrientOp().Set(Gf.Quatf(r.GetQuat()))

    scene = _scene(tmp_path, "cam", build)
    d = scan(scene, "/World/Cam", RadarSettings(preset=SMALL, noise=False, axes="camera"))
    best = d[np.argmax(d["snr_db"])]
    assert abs(best["range"] - 6.0) < load_preset(SMALL).range_resolution_m
    assert abs(best["azimuth"]) < math.radians(3) and best["bounces"] == 3
