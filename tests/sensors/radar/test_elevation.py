"""Elevation from a virtual array with rows in z (TI AWR1843: TX2 half a wavelength up), and elevation 0
from an azimuth-only array; x y z consistent with range, azimuth and elevation (REP 103)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import warp_rt
from warp_rt.core.errors import SettingsError
from warp_rt.sensors.radar import RadarSettings, load_preset, scan

from .radar_stages import new_stage, trihedral, xform

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

SMALL = str(Path(__file__).with_name("small_radar.toml"))


def _corner_scene(tmp_path, r: float, az_deg: float, el_deg: float):
    """A trihedral (a = 10 cm) with its corner at range r, azimuth az, elevation el, boresight on the radar."""
    from pxr import Gf, UsdGeom

    az, el = math.radians(az_deg), math.radians(el_deg)
    d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    p = tmp_path / f"corner_{az_deg}_{el_deg}.usda"
    st = new_stage(p)
    xform(st, "/World/Radar")
    xform(st, "/World/Target", translate=tuple(r * d))
    trihedral(st, "/World/Target/Tri", a=0.1)
    rot = Gf.Rotation(Gf.Vec3d(1, 1, 1).GetNormalized(), Gf.Vec3d(*(-d)))
    UsdGeom.Xformable(st.GetPrimAtPath("/World/Target/Tri")).AddOrientOp().Set(Gf.Quatf(rot.GetQuat()))
    st.Save()
    return warp_rt.load_stage(str(p), default_light=False), r * d


def test_awr1843_array_has_an_elevation_row():
    """The preset's virtual array: 8 elements in azimuth and 4 half a wavelength up over elements 2..5."""
    spec = load_preset("ti_awr1843")
    iy, iz = spec.virtual_grid()
    assert spec.virtual_antennas == 12 and spec.has_elevation
    assert sorted(zip(iy, iz)) == sorted([(y, 0) for y in range(8)] + [(y, 1) for y in range(2, 6)])
    assert spec.azimuth_resolution_deg == pytest.approx(math.degrees(2 / 8))
    assert spec.elevation_resolution_deg == pytest.approx(math.degrees(1.0))
    assert not load_preset("continental_ars408").has_elevation
    assert load_preset("continental_ars408").elevation_resolution_deg == math.inf


@pytest.mark.parametrize("az, el", [(8.0, 10.0), (-12.0, -9.0)])
def test_corner_reflector_at_known_elevation(tmp_path, az, el):
    """AWR1843 (field of view narrowed to 40 deg for speed): a corner reflector at 5 m, (az, el) comes out
    at that elevation within the preset's elevation resolution (57 deg) and, measured, within 0.5 deg (the
    array's 2-D FFT peak, noise-free); x y z = range (cos el cos az, cos el sin az, sin el) and z within
    5 m x 0.5 deg + one range bin of the corner's height."""
    spec = load_preset("ti_awr1843").replace(azimuth_fov_deg=40.0)
    scene, corner = _corner_scene(tmp_path, 5.0, az, el)
    d = scan(scene, "/World/Radar", RadarSettings(spec=spec, noise=False))
    best = d[np.argmax(d["snr_db"])]
    assert best["bounces"] == 3
    assert abs(best["range"] - 5.0) < spec.range_resolution_m
    assert abs(math.degrees(best["elevation"]) - el) < spec.elevation_resolution_deg
    assert abs(math.degrees(best["elevation"]) - el) < 0.5
    assert abs(math.degrees(best["azimuth"]) - az) < 0.5
    r, a, e = float(best["range"]), float(best["azimuth"]), float(best["elevation"])
    xyz = np.array([best["x"], best["y"], best["z"]], np.float64)
    assert np.allclose(xyz, r * np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)]),
                       atol=1e-5)
    assert abs(best["z"] - corner[2]) < 5.0 * math.radians(0.5) + spec.range_resolution_m


def test_azimuth_only_array_reports_elevation_zero(tmp_path):
    """The test radar (2 x 4 along +Y, no rows in z): a corner 10 deg up is found at its range and azimuth
    with elevation 0 and z 0 (the array cannot tell; the docs and presets say so)."""
    spec = load_preset(SMALL).replace(elevation_fov_deg=30.0, azimuth_fov_deg=30.0, tube_spacing_deg=0.2)
    assert not spec.has_elevation
    scene, _ = _corner_scene(tmp_path, 6.0, 5.0, 10.0)
    d = scan(scene, "/World/Radar", RadarSettings(spec=spec, noise=False))
    best = d[np.argmax(d["snr_db"])]
    assert abs(best["range"] - 6.0) < spec.range_resolution_m
    assert np.all(d["elevation"] == 0.0) and np.all(d["z"] == 0.0)
    # the array measures u_y = cos(el) sin(az): the azimuth it reports is asin(cos 10 deg sin 5 deg)
    assert abs(best["azimuth"] - math.asin(math.cos(math.radians(10)) * math.sin(math.radians(5)))) < math.radians(1)


def test_bad_array_positions_name_the_option(tmp_path):
    base = load_preset(SMALL)
    with pytest.raises(SettingsError, match="tx_positions_halfwl must be 2 pairs"):
        base.replace(tx_positions_halfwl=((0, 0),)).validate()
    with pytest.raises(SettingsError, match="rx_positions_halfwl must be 4 pairs"):
        base.replace(rx_positions_halfwl=((0, 0), (1, 0), (2, 0), (3.5, 0))).validate()
    bad = tmp_path / "bad.toml"
    bad.write_text(Path(SMALL).read_text().replace("rx = 4", "rx = 4\ntx_positions_halfwl = [[0, 0], [4]]"))
    with pytest.raises(SettingsError, match="tx_positions_halfwl"):
        load_preset(str(bad))
