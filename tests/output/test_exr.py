"""EXR writer: channels, pixel types, values, metadata, sidecars, atomicity.

Files are read back with OpenImageIO, a reader independent of the OpenEXR
Python bindings the writer uses.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

import warp_rt
from warp_rt.output import atomic, exr
from warp_rt.core.errors import SettingsError
from warp_rt.core.film import Film
from warp_rt.core.settings import AOV_CHANNELS

oiio = pytest.importorskip("OpenImageIO")

H, W = 6, 8
#: Relative rounding error bound of IEEE half (11 significand bits, round to nearest).
HALF_REL_TOL = 2.0**-11
BIG_ID = 4_000_000_000  # above int32 range: must survive as UINT

EXPECTED_CHANNELS = {
    "R", "G", "B", "A",
    "distance_to_image_plane.Z", "distance_to_camera.Z",
    "normals.X", "normals.Y", "normals.Z",
    "albedo.R", "albedo.G", "albedo.B",
    "position.X", "position.Y", "position.Z",
    "instance_id.I", "semantic_id.I",
}  # fmt: skip


def make_film() -> Film:
    """A Film with known values in every pass."""
    y, x = np.mgrid[0:H, 0:W].astype(np.float32)
    beauty = np.stack([x / W, y / H, np.full_like(x, 2.5) + x * 100.0, (x > 3).astype(np.float32)], axis=-1)
    depth = 1.0 + x * 0.123456789 + y * 1000.0
    depth[0, 0] = np.inf
    depth[H - 1, W - 1] = np.inf
    distance = depth * 1.01
    normals = np.stack([-(x / W), np.full_like(x, -1.0), y / H - 0.5], axis=-1)
    albedo = np.stack([x / W, np.full_like(x, 0.18), np.full_like(x, 0.9)], axis=-1)
    position = np.stack([x * 1234.5678, -y * 0.001, np.full_like(x, -98765.4321)], axis=-1)
    instance = np.zeros((H, W), np.uint32)
    instance[1:, 2:] = 7
    instance[2, 3] = BIG_ID
    instance[3, 4] = np.iinfo(np.uint32).max
    semantic = (x.astype(np.uint32) % 3) + 1
    return Film(
        beauty=beauty.astype(np.float32),
        aovs={
            "distance_to_image_plane": depth.astype(np.float32),
            "distance_to_camera": distance.astype(np.float32),
            "normals": normals.astype(np.float32),
            "albedo": albedo.astype(np.float32),
            "position": position.astype(np.float32),
            "instance_id": instance,
            "semantic_id": semantic.astype(np.uint32),
        },
        metadata={
            "stage": "/data/cornell_box.usda",
            "camera": "/World/Camera",
            "fov": 39.3077,
            "spp": 4,
            "worldToCamera": np.arange(16, dtype=np.float64).reshape(4, 4) * 0.5 - 1.0,
            "worldToNDC": np.diag([2.0, 3.0, 4.0, 1.0]),
        },
        instance_map={0: {"prim": "/World/Floor", "index": -1}, 7: {"prim": "/World/Box", "index": -1},
                      BIG_ID: {"prim": "/World/Trees", "index": 12}},
        semantic_map={1: "floor", 2: "box", 3: "tree"},
    )


def expected_planes(film: Film) -> dict[str, np.ndarray]:
    """Channel name -> the Film's [H, W] values, built from AOV_CHANNELS independently of exr.py."""
    planes = {c: film.beauty[..., i] for i, c in enumerate("RGBA")}
    for name, array in film.aovs.items():
        suffixes = AOV_CHANNELS[name][0]
        stack = array[..., None] if array.ndim == 2 else array
        for i, c in enumerate(suffixes):
            planes[f"{name}.{c}"] = stack[..., i]
    return planes


def oiio_read(path) -> tuple[object, dict[str, np.ndarray], dict[str, str]]:
    """Read an EXR with OpenImageIO: (spec, channel -> [H, W] array, channel -> format name)."""
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    try:
        spec = inp.spec()
        names = list(spec.channelnames)
        formats = list(spec.channelformats) or [spec.format] * len(names)
        planes, kinds = {}, {}
        for i, (name, fmt) in enumerate(zip(names, formats)):
            kind = str(fmt)
            read_as = oiio.UINT32 if kind == "uint" else oiio.FLOAT
            data = inp.read_image(0, 0, i, i + 1, read_as)
            planes[name] = np.asarray(data).reshape(spec.height, spec.width)
            kinds[name] = kind
        return spec, planes, kinds
    finally:
        inp.close()


@pytest.fixture
def film() -> Film:
    return make_film()


def test_channel_names_and_types_half(film, tmp_path):
    path = tmp_path / "out.exr"
    exr.write_exr(film, str(path))
    spec, planes, kinds = oiio_read(path)
    assert set(spec.channelnames) == EXPECTED_CHANNELS
    assert len(spec.channelnames) == len(EXPECTED_CHANNELS)
    assert (spec.width, spec.height) == (W, H)
    for name in EXPECTED_CHANNELS:
        if name in "RGBA" or name.startswith("albedo."):
            assert kinds[name] == "half", name
        elif name.endswith(".I"):
            assert kinds[name] == "uint", name
        else:
            assert kinds[name] == "float", name


def test_channel_types_full_float(film, tmp_path):
    path = tmp_path / "out.exr"
    exr.write_exr(film, str(path), half=False)
    _, planes, kinds = oiio_read(path)
    for name in EXPECTED_CHANNELS:
        assert kinds[name] == ("uint" if name.endswith(".I") else "float"), name
    expected = expected_planes(film)
    for name in ("R", "G", "B", "A", "albedo.R", "albedo.G", "albedo.B"):
        np.testing.assert_array_equal(planes[name], expected[name])


def test_values_round_trip(film, tmp_path):
    path = tmp_path / "out.exr"
    exr.write_exr(film, str(path))
    _, planes, kinds = oiio_read(path)
    expected = expected_planes(film)
    for name, want in expected.items():
        got = planes[name]
        if kinds[name] == "half":
            np.testing.assert_allclose(got, want, rtol=HALF_REL_TOL, atol=0, err_msg=name)
        else:
            np.testing.assert_array_equal(got, want, err_msg=name)  # exact, inf included
    assert np.isposinf(planes["distance_to_image_plane.Z"][0, 0])
    assert np.isposinf(planes["distance_to_camera.Z"][H - 1, W - 1])
    assert planes["instance_id.I"].dtype == np.uint32
    assert planes["instance_id.I"][2, 3] == BIG_ID
    assert planes["instance_id.I"][3, 4] == 2**32 - 1
    assert planes["normals.Y"].max() == -1.0
    # Depth to 1e-7 relative would be lost in half: float storage keeps large depths exactly.
    assert planes["distance_to_image_plane.Z"][5, 1] == np.float32(1.0 + 0.123456789 + 5000.0)


def test_read_exr_matches_oiio(film, tmp_path):
    path = tmp_path / "out.exr"
    exr.write_exr(film, str(path))
    ours = exr.read_exr(str(path))
    _, theirs, _ = oiio_read(path)
    assert set(ours) == EXPECTED_CHANNELS
    assert ours["R"].dtype == np.float16 and ours["position.X"].dtype == np.float32
    assert ours["semantic_id.I"].dtype == np.uint32
    for name in EXPECTED_CHANNELS:
        np.testing.assert_array_equal(ours[name].astype(theirs[name].dtype), theirs[name], err_msg=name)


def test_metadata(film, tmp_path):
    path = tmp_path / "out.exr"
    exr.write_exr(film, str(path))
    spec, _, _ = oiio_read(path)
    assert spec.getattribute("stage") == "/data/cornell_box.usda"
    assert spec.getattribute("camera") == "/World/Camera"
    assert spec.getattribute("fov") == pytest.approx(39.3077, rel=1e-7)
    assert spec.getattribute("spp") == 4
    assert spec.getattribute("warp_rt_version") == warp_rt.__version__
    assert spec.getattribute("compression") == "zip"
    assert spec.tile_width == 0  # scanline
    types = {a.name: str(a.type) for a in spec.extra_attribs}
    for key in ("worldToCamera", "worldToNDC"):
        assert types[key] == "matrix", key  # M44f (float), not M44d
        want = np.asarray(film.metadata[key], dtype=np.float32).ravel()
        np.testing.assert_array_equal(np.array(spec.getattribute(key), dtype=np.float32), want)
    assert types["fov"] == "float"


def test_metadata_value_types(film, tmp_path):
    from warp_rt.core.settings import Integrator

    film.metadata = {
        "aovs": ("normals", "albedo"),
        "integrator": Integrator.RAYCAST,
        "threads": None,
        "settings": {"spp": 4, "seed": 0},
        "exposure32": np.float32(0.75),
        "progress": False,
        "cameraPosition": np.array([1.5, -2.0, 3.25]),
    }
    path = tmp_path / "out.exr"
    exr.write_exr(film, str(path))
    spec, _, _ = oiio_read(path)
    types = {a.name: str(a.type) for a in spec.extra_attribs}
    assert spec.getattribute("aovs") == ("normals", "albedo")
    assert spec.getattribute("integrator") == "raycast"
    assert "threads" not in types
    assert json.loads(spec.getattribute("settings")) == {"spp": 4, "seed": 0}
    assert spec.getattribute("exposure32") == 0.75 and types["exposure32"] == "float"
    assert spec.getattribute("progress") == 0 and types["progress"] == "int"
    assert spec.getattribute("cameraPosition") == (1.5, -2.0, 3.25) and types["cameraPosition"] == "vector"
    assert exr.read_exr_header(str(path))["integrator"] == "raycast"


def test_reserved_metadata_key_rejected(film, tmp_path):
    film.metadata = {"compression": "none"}
    with pytest.raises(ValueError, match="compression"):
        exr.write_exr(film, str(tmp_path / "out.exr"))
    assert os.listdir(tmp_path) == []


def test_sidecars(film, tmp_path):
    path = tmp_path / "shot.0001.exr"
    exr.write_exr(film, str(path))
    inst = json.loads((tmp_path / "shot.0001.instance_id.json").read_text())
    sem = json.loads((tmp_path / "shot.0001.semantic_id.json").read_text())
    assert inst == {"0": {"prim": "/World/Floor", "index": -1}, "7": {"prim": "/World/Box", "index": -1},
                    str(BIG_ID): {"prim": "/World/Trees", "index": 12}}
    assert sem == {"1": "floor", "2": "box", "3": "tree"}
    # Every id in the image has an entry.
    assert {str(int(i)) for i in np.unique(film.aovs["semantic_id"])} <= set(sem)


def test_no_sidecar_without_id_aovs(film, tmp_path):
    film.aovs = {"normals": film.aovs["normals"]}
    path = tmp_path / "out.exr"
    exr.write_exr(film, str(path))
    assert sorted(os.listdir(tmp_path)) == ["out.exr"]
    _, planes, _ = oiio_read(path)
    assert set(planes) == {"R", "G", "B", "A", "normals.X", "normals.Y", "normals.Z"}


def test_generic_aov_names(film, tmp_path):
    film.aovs = {
        "curvature": np.linspace(-1, 1, H * W, dtype=np.float32).reshape(H, W),
        "motion_color": np.full((H, W, 3), 0.25, np.float32),
    }
    path = tmp_path / "out.exr"
    exr.write_exr(film, str(path))
    _, planes, kinds = oiio_read(path)
    assert set(planes) == {"R", "G", "B", "A", "curvature.Y", "motion_color.R", "motion_color.G", "motion_color.B"}
    assert kinds["curvature.Y"] == "float"
    np.testing.assert_array_equal(planes["curvature.Y"], film.aovs["curvature"])


def test_wrong_channel_count_rejected(film, tmp_path):
    film.aovs = {"normals": np.zeros((H, W, 2), np.float32)}
    with pytest.raises(ValueError, match="normals"):
        exr.write_exr(film, str(tmp_path / "out.exr"))
    assert os.listdir(tmp_path) == []


def test_file_mode_follows_umask(film, tmp_path):
    path = tmp_path / "out.exr"
    exr.write_exr(film, str(path))
    mask = os.umask(0)
    os.umask(mask)
    assert os.stat(path).st_mode & 0o777 == 0o666 & ~mask


def test_missing_directory(film, tmp_path):
    path = tmp_path / "no_such_dir" / "out.exr"
    with pytest.raises(SettingsError, match="no_such_dir/out.exr"):
        exr.write_exr(film, str(path))
    assert not path.parent.exists()
    assert os.listdir(tmp_path) == []


def test_parent_is_a_file(film, tmp_path):
    blocker = tmp_path / "plain.txt"
    blocker.write_text("x")
    with pytest.raises(SettingsError, match="plain.txt/out.exr"):
        exr.write_exr(film, str(blocker / "out.exr"))
    assert os.listdir(tmp_path) == ["plain.txt"]


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root ignores directory permissions")
def test_read_only_directory(film, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(SettingsError, match="out.exr"):
            exr.write_exr(film, str(ro / "out.exr"))
        assert os.listdir(ro) == []
    finally:
        ro.chmod(0o755)


def test_permission_denied_is_settings_error(film, tmp_path, monkeypatch):
    """Directory not writable (simulated: the tests may run as root, which ignores mode bits)."""

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(atomic.tempfile, "mkstemp", denied)
    with pytest.raises(SettingsError, match=r"out\.exr: Permission denied"):
        exr.write_exr(film, str(tmp_path / "out.exr"))
    assert os.listdir(tmp_path) == []


class _PartialWriteError(RuntimeError):
    pass


def _failing_file(real_file):
    """An OpenEXR.File stand-in whose write() leaves a partial file and then fails."""

    class FailingFile:
        def __init__(self, header, channels):
            self._inner = real_file(header, channels)

        def write(self, target):
            with open(target, "wb") as f:
                f.write(b"v/1\x01 partial")
            raise _PartialWriteError("disk full (simulated)")

    return FailingFile


def test_failure_mid_write_leaves_nothing(film, tmp_path, monkeypatch):
    monkeypatch.setattr(exr.OpenEXR, "File", _failing_file(exr.OpenEXR.File))
    path = tmp_path / "out.exr"
    with pytest.raises(_PartialWriteError):
        exr.write_exr(film, str(path))
    assert os.listdir(tmp_path) == []  # no temp, no EXR, no sidecar


def test_failure_keeps_previous_files(film, tmp_path, monkeypatch):
    path = tmp_path / "out.exr"
    exr.write_exr(film, str(path))
    before = {name: (tmp_path / name).read_bytes() for name in os.listdir(tmp_path)}
    assert set(before) == {"out.exr", "out.instance_id.json", "out.semantic_id.json"}
    film.semantic_map = {1: "changed"}
    monkeypatch.setattr(exr.OpenEXR, "File", _failing_file(exr.OpenEXR.File))
    with pytest.raises(_PartialWriteError):
        exr.write_exr(film, str(path))
    after = {name: (tmp_path / name).read_bytes() for name in os.listdir(tmp_path)}
    assert after == before


def test_overwrite_replaces(film, tmp_path):
    path = tmp_path / "out.exr"
    exr.write_exr(film, str(path))
    film.beauty = np.zeros_like(film.beauty)
    exr.write_exr(film, str(path))
    _, planes, _ = oiio_read(path)
    assert planes["R"].max() == 0.0
    assert sorted(os.listdir(tmp_path)) == ["out.exr", "out.instance_id.json", "out.semantic_id.json"]


def test_read_exr_missing_file(tmp_path):
    with pytest.raises(SettingsError, match="nope.exr"):
        exr.read_exr(str(tmp_path / "nope.exr"))
