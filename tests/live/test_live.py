"""warp_rt.live: a moved live scene equals the batch path of the stage with that transform authored, bit for bit;
updates refit (no upload, no kernel build); envs are independent; bad input changes nothing."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

import warp_rt
from warp_rt import RenderSettings, SettingsError
from warp_rt.live import LiveScene
from warp_rt.sensors.lidar import LidarSettings, scan

from .stages import BALL_AT, BODY_AT, translation, write_stage

LIDAR = LidarSettings(preset="velodyne_vlp16", noise=False, threads=2)
AOVS = ("distance_to_camera", "distance_to_image_plane", "normals", "albedo", "position", "instance_id",
        "semantic_id")
MOVE_BODY = translation(3.0, 1.0, 0.5, yaw_deg=30.0)
MOVE_BALL = translation(5.0, -1.0, 1.0, scale=1.5)


@pytest.fixture(scope="module")
def stage(tmp_path_factory):
    return write_stage(tmp_path_factory.mktemp("live") / "live.usda")


@pytest.fixture(scope="module")
def moved(tmp_path_factory):
    return write_stage(tmp_path_factory.mktemp("live") / "moved.usda", body=MOVE_BODY, ball=MOVE_BALL)


def settings(integrator: str) -> RenderSettings:
    return RenderSettings(width=40, height=28, spp=2, integrator=integrator, aovs=AOVS, threads=2, seed=3)


def test_lidar_after_move_equals_batch_scan_of_the_authored_stage(stage, moved):
    live = LiveScene.open(stage)
    lidar = live.lidar("/World/Lidar", LIDAR)
    before = lidar.scan()
    assert np.array_equal(before, scan(warp_rt.load_stage(stage), "/World/Lidar", LIDAR))
    live.set_transform("/World/Body", MOVE_BODY)  # an Xform parent: both meshes under it move
    live.set_transform("/World/Ball", MOVE_BALL)  # an analytic sphere, scaled
    after = lidar.scan()
    ref = scan(warp_rt.load_stage(moved), "/World/Lidar", LIDAR)
    assert len(ref) > 1000
    assert not np.array_equal(before, ref)  # the move is visible
    assert np.array_equal(after, ref)
    live.set_transform("/World/Body", BODY_AT)  # and back
    live.set_transform("/World/Ball", BALL_AT)
    assert np.array_equal(lidar.scan(), before)


@pytest.mark.parametrize("integrator", ["raycast", "path"])
def test_camera_after_move_equals_batch_render_for_every_aov(stage, moved, integrator):
    live = LiveScene.open(stage)
    cam = live.camera("/World/Camera", settings(integrator))
    live.set_transform("/World/Body", MOVE_BODY)
    live.set_transform("/World/Ball", MOVE_BALL)
    film = cam.capture()
    ref = warp_rt.render(warp_rt.load_stage(moved), settings(integrator))
    assert np.array_equal(film.beauty, ref.beauty)
    for name in AOVS:
        assert np.array_equal(film.aovs[name], ref.aovs[name], equal_nan=True), name
    hit = ref.aovs["instance_id"]
    assert len(np.unique(hit)) >= 3  # ground, body meshes and the ball are in view


def test_env_k_equals_the_single_env_scene_with_env_k_pose(stage, monkeypatch):
    import warp_rt.sensors.lidar.kernels as lk

    launches = []
    trace = lk.trace_beams
    monkeypatch.setattr(lk, "trace_beams", lambda dev, *a, **k: launches.append(dev) or trace(dev, *a, **k))
    multi = LiveScene.open(stage, envs=3, env_spacing=(10.0, 0.0, 0.0))
    single = LiveScene.open(stage)
    poses = [translation(3.0 + k, 0.5 * k, 0.5, yaw_deg=20.0 * k) for k in range(3)]
    multi.set_transforms("/World/Body", np.stack(poses))
    lidar_m = multi.lidar("/World/Lidar", LIDAR)
    lidar_s = single.lidar("/World/Lidar", LIDAR)
    cam_m = multi.camera("/World/Camera", settings("raycast"))
    cam_s = single.camera("/World/Camera", settings("raycast"))
    clouds = lidar_m.scan_all()
    assert len(launches) == 1 and len(launches[0]) == 3  # every env's beams in one trace
    films = cam_m.capture_all()
    for k in range(3):
        single.set_transform("/World/Body", poses[k])
        assert np.array_equal(clouds[k], lidar_s.scan())
        f = cam_s.capture()
        assert np.array_equal(films[k].beauty, f.beauty)
        assert np.array_equal(films[k].aovs["distance_to_camera"], f.aovs["distance_to_camera"], equal_nan=True)
        # world positions are reported in the world: env k sits at k * env_spacing
        expect = f.aovs["position"] + np.float32([10.0 * k, 0.0, 0.0])
        assert np.array_equal(films[k].aovs["position"], expect.astype(np.float32), equal_nan=True)
    assert not np.array_equal(clouds[0], clouds[2])


@pytest.mark.parametrize("integrator", ["raycast", "path"])
def test_capture_all_is_one_launch_equal_to_each_capture_and_to_the_batch_render(stage, moved, integrator,
                                                                                 monkeypatch):
    """capture_all traces every env in one camera launch (the envs' rows interleaved in one film), and env e's Film
    equals capture(env=e) and the batch render of the stage with env e's poses, every AOV, bit for bit; the
    envs differ (a moved body in env 1, a moved camera in env 2)."""
    from warp_rt.rendering.integrators import shell

    launches = []
    real = shell.launch_samples
    monkeypatch.setattr(shell, "launch_samples", lambda k, p, dev, cam, *a, **kw: launches.append(
        (len(dev) if isinstance(dev, list) else 1, a[4])) or real(k, p, dev, cam, *a, **kw))
    live = LiveScene.open(stage, envs=3, env_spacing=(0.0, 30.0, 0.0))
    live.set_transform("/World/Body", MOVE_BODY, env=1)
    live.set_transform("/World/Ball", MOVE_BALL, env=1)
    eye = np.array([[0, -1, 0, 0], [0, 0, 1, 0], [-1, 0, 0, 0], [-2.0, 0.5, 1.5, 1]])
    live.set_transform("/World/Camera", eye, env=2)
    cam = live.camera("/World/Camera", settings(integrator))
    films = cam.capture_all()
    assert [n for n, _ in launches] == [3] * len(launches) and len(launches) >= 1  # every pass: all 3 envs
    assert launches[0][1] == 3 * 28  # every env's rows in one film
    launches.clear()
    ref = warp_rt.render(warp_rt.load_stage(moved), settings(integrator))
    for k, film in enumerate(films):
        one = cam.capture(env=k)
        assert launches.pop() == (1, 28)
        assert np.array_equal(film.beauty, one.beauty), k
        for name in AOVS:
            assert np.array_equal(film.aovs[name], one.aovs[name], equal_nan=True), (k, name)
        assert np.array_equal(film.metadata["cameraToWorld"], one.metadata["cameraToWorld"])
    assert np.array_equal(films[1].beauty, ref.beauty)
    for name in AOVS:
        expect = ref.aovs[name] + np.float32([0.0, 30.0, 0.0]) if name == "position" else ref.aovs[name]
        assert np.array_equal(films[1].aovs[name], expect.astype(ref.aovs[name].dtype), equal_nan=True), name
    assert not np.array_equal(films[0].beauty, films[1].beauty)
    assert not np.array_equal(films[0].aovs["distance_to_camera"], films[2].aovs["distance_to_camera"],
                              equal_nan=True)
    assert not np.array_equal(films[0].metadata["cameraToWorld"], films[2].metadata["cameraToWorld"])


def test_aov_only_capture_equals_the_batch_render_aovs(stage, moved, monkeypatch):
    """beauty=False traces only the AOVs (the AOV-only kernel, no camera kernel launch): every AOV equals the
    batch render's, bit for bit, alone and in capture_all; the beauty is zeros."""
    from warp_rt.rendering.integrators import shell

    launches = []
    real = shell.launch_samples
    monkeypatch.setattr(shell, "launch_samples", lambda *a, **k: launches.append(1) or real(*a, **k))
    live = LiveScene.open(stage, envs=2)
    live.set_transform("/World/Body", MOVE_BODY, env=1)
    live.set_transform("/World/Ball", MOVE_BALL, env=1)
    s = settings("raycast").replace(spp=1)
    cam = live.camera("/World/Camera", s, beauty=False)
    films = cam.capture_all()
    one = cam.capture(env=1)
    assert not launches  # no camera-kernel pass
    ref = warp_rt.render(warp_rt.load_stage(moved), s)
    ref0 = warp_rt.render(warp_rt.load_stage(stage), s)
    for name in AOVS:
        assert np.array_equal(films[1].aovs[name], ref.aovs[name], equal_nan=True), name
        assert np.array_equal(one.aovs[name], ref.aovs[name], equal_nan=True), name
        assert np.array_equal(films[0].aovs[name], ref0.aovs[name], equal_nan=True), name
    assert not np.any(films[1].beauty) and films[1].beauty.shape == ref.beauty.shape
    assert np.isfinite(ref.aovs["distance_to_camera"]).mean() > 0.3 and len(np.unique(ref.aovs["instance_id"])) >= 3
    with pytest.raises(SettingsError, match="aovs is empty"):
        live.camera("/World/Camera", s.replace(aovs=()), beauty=False)


def test_flat_mesh_stage_equals_the_batch_render_without_flattening():
    """A stage the batch upload flattens into one world-space BVH (geom.flat_mesh: several static meshes, no
    analytic shapes) is traced by the live scene in object space: it equals, bit for bit, the batch render of a
    device scene built without that flattening (build_device_scene(flat=False)), so the flattening is the only
    difference between live and batch there (docs/live.md: within 1.4e-6 of the flattened render)."""
    from pathlib import Path

    from warp_rt.rendering.device_scene import _DEVICE_SCENES, build_device_scene

    path = str(Path(__file__).resolve().parents[2] / "stages" / "cornell_box.usda")
    s = RenderSettings(width=32, height=32, spp=1, integrator="raycast", aovs=("distance_to_camera", "normals",
                                                                               "instance_id"), threads=2)
    live = LiveScene.open(path)
    film = live.camera(None, s).capture()
    batch = warp_rt.load_stage(path)
    flat = build_device_scene(batch, "cpu")
    assert flat.data.geom.flat_mesh != 0  # the batch path flattens this stage ...
    _DEVICE_SCENES[batch] = {"cpu": build_device_scene(batch, "cpu", flat=False)}  # ... here it does not
    ref = warp_rt.render(batch, s)
    assert _DEVICE_SCENES[ref.plan.scene]["cpu"].data.geom.flat_mesh == 0  # the unflattened one was traced
    assert np.isfinite(ref.aovs["distance_to_camera"]).mean() > 0.8
    assert np.array_equal(film.beauty, ref.beauty)
    for name in s.aovs:
        assert np.array_equal(film.aovs[name], ref.aovs[name], equal_nan=True), name


def test_no_crosstalk_with_zero_spacing(stage):
    """Envs overlap in the world (spacing 0) yet each sees only its own objects."""
    live = LiveScene.open(stage, envs=2, env_spacing=(0.0, 0.0, 0.0))
    live.set_transform("/World/Body", translation(2.0, 0.0, 0.5), env=1)  # in front of the lidar in env 1 only
    lidar = live.lidar("/World/Lidar", LIDAR)
    a, b = lidar.scan_all()
    ref = scan(warp_rt.load_stage(stage), "/World/Lidar", LIDAR)
    assert np.array_equal(a, ref)
    assert not np.array_equal(b, ref)


def test_updates_refit_without_upload_or_kernel_build(stage, monkeypatch):
    import warp_rt.sensors.lidar.kernels as lk
    import warp_rt.rendering.accel.padded_mesh as pm
    from warp_rt.rendering import device_scene as upload
    from warp_rt.rendering.integrators import shell

    live = LiveScene.open(stage, envs=2)
    lidar = live.lidar("/World/Lidar", LIDAR)
    cam = live.camera("/World/Camera", settings("raycast"))
    lidar.scan_all()
    cam.capture_all()  # the first step compiles
    calls = {"kernel": 0, "upload": 0, "mesh": 0, "refit": 0}

    def count(name, fn):
        def wrapper(*a, **k):
            calls[name] += 1
            return fn(*a, **k)
        return wrapper

    monkeypatch.setattr(shell, "_build_camera_kernel", count("kernel", shell._build_camera_kernel))
    monkeypatch.setattr(upload, "build_device_scene", count("upload", upload.build_device_scene))
    monkeypatch.setattr(pm, "make_padded_mesh", count("mesh", pm.make_padded_mesh))
    monkeypatch.setattr(wp.Bvh, "refit", count("refit", wp.Bvh.refit))
    kernels = (dict(shell._KERNELS), lk.make_lidar_kernel.cache_info().misses)
    for step in range(3):
        live.set_transforms("/World/Body", np.stack([translation(3.0 + 0.1 * step, 0, 0.5)] * 2))
        live.set_transform("/World/Ball", translation(5.0, 0.1 * step, 1.0), env=1)
        lidar.scan_all()
        cam.capture_all()
    assert calls["refit"] == 3 * 2  # one refit per env per step, however many prims moved
    assert calls["kernel"] == calls["upload"] == calls["mesh"] == 0
    assert dict(shell._KERNELS) == kernels[0]  # the same camera kernel objects
    assert lk.make_lidar_kernel.cache_info().misses == kernels[1]  # no lidar kernel built (functools.cache)


def test_wp_array_transforms_equal_numpy(stage):
    a = LiveScene.open(stage, envs=2)
    b = LiveScene.open(stage, envs=2)
    q = wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), 0.5)
    xf = wp.array([wp.transform(wp.vec3(3.0, 1.0, 0.5), q), wp.transform(wp.vec3(2.5, -1.0, 0.5), q)],
                  dtype=wp.transform, device="cpu")
    a.set_transforms("/World/Body", xf)
    # the same poses as USD row-convention matrices, from Warp's own transform_point
    ms = []
    for t in xf.numpy():
        m = np.eye(4)
        tr = wp.transform(wp.vec3(*t[:3]), wp.quat(*t[3:]))
        for i, e in enumerate(np.eye(3)):
            m[i, :3] = np.array(wp.transform_vector(tr, wp.vec3(*e)))
        m[3, :3] = t[:3]
        ms.append(m)
    b.set_transforms("/World/Body", np.stack(ms))
    la, lb = a.lidar("/World/Lidar", LIDAR), b.lidar("/World/Lidar", LIDAR)
    for k in range(2):
        pa, pb = la.scan(k), lb.scan(k)
        assert len(pa) == len(pb)
        assert np.abs(pa["x"] - pb["x"]).max() < 1e-4  # float32 quaternion vs its float64 matrix
    m44 = wp.array(np.stack(ms).astype(np.float32), dtype=wp.mat44, device="cpu")
    b.set_transforms("/World/Body", m44)
    assert len(lb.scan(1)) == len(la.scan(1))


def test_wp_array_transforms_are_checked_on_the_device_without_a_host_read(stage, monkeypatch):
    """set_transforms(path, wp.array) never reads the array on the host (no .numpy(), list() or __array__ of
    it: a kernel converts and checks it), and the staged matrices and the object rows they write equal the
    numpy path's (rows.quat_to_matrix + check_matrices) bit for bit; a refused array changes nothing."""
    from warp_rt.live.rows import check_matrices, quat_to_matrix

    rng = np.random.default_rng(7)
    envs = 4
    q = rng.normal(size=(envs, 4)) * rng.uniform(0.1, 3.0, size=(envs, 1))  # not unit: both paths normalise
    p = rng.uniform(-3.0, 3.0, size=(envs, 3)) + np.array([3.0, 0.0, 0.5])
    rows32 = np.concatenate([p, q], axis=1).astype(np.float32)
    m44 = np.tile(np.eye(4), (envs, 1, 1))
    m44[:, :3, :3] = rng.normal(size=(envs, 3, 3))
    m44[:, 3, :3] = p
    m44 = m44.astype(np.float32)
    xf = wp.array(rows32, dtype=wp.transform, device="cpu")
    mats = wp.array(m44, dtype=wp.mat44, device="cpu")
    mats_d = wp.array(m44.astype(np.float64), dtype=wp.mat44d, device="cpu")
    refs = {id(xf): np.transpose(quat_to_matrix(rows32[:, :3], rows32[:, 3:])[0], (0, 2, 1)), id(mats): m44,
            id(mats_d): m44.astype(np.float64)}
    inputs = {id(xf), id(mats), id(mats_d)}
    reads = []
    for name in ("numpy", "list", "__array__"):
        real = getattr(wp.array, name, None)
        if real is not None:
            monkeypatch.setattr(wp.array, name, lambda self, *a, _r=real, **k: (reads.append(id(self)), _r(self, *a,
                                                                                                              **k))[1])
    for arr in (xf, mats, mats_d):
        dev, host = LiveScene.open(stage, envs=envs), LiveScene.open(stage, envs=envs)
        dev.set_transforms("/World/Body", arr)
        assert reads  # the hook sees reads (the staged matrices, the flag) ...
        assert not set(reads) & inputs, "the input array was read on the host"  # ... and none of the input
        expect = refs[id(arr)]
        host.set_transforms("/World/Body", expect)
        assert not set(reads) & inputs
        for k in range(envs):
            assert np.array_equal(dev.inst_o2w[k], host.inst_o2w[k])
            assert np.array_equal(dev.tables[k].o2w, host.tables[k].o2w)
            for name in ("obj_object_to_world", "obj_world_to_object"):
                a, b = getattr(dev.tables[k].geom, name), getattr(host.tables[k].geom, name)
                assert np.array_equal(a.numpy(), b.numpy())  # the float32 rows the kernels read
        assert np.array_equal(np.stack(dev.inst_o2w), np.stack(host.inst_o2w))
    staged = check_matrices(refs[id(xf)], "/World/Body")
    live = LiveScene.open(stage, envs=envs)
    live.set_transforms("/World/Body", xf)
    assert np.array_equal(np.stack([live.tables[k].o2w[live.layout.obj_of_inst[live.index.rows("/World/Body").inst[0]]]
                                    for k in range(envs)]), staged)
    before = [t.o2w.copy() for t in live.tables]
    bad = rows32.copy()
    bad[2, 5] = np.nan  # env 2's quaternion
    with pytest.raises(SettingsError, match=r"/World/Body.*env 2.*NaN"):
        live.set_transforms("/World/Body", wp.array(bad, dtype=wp.transform, device="cpu"))
    sing = m44.copy()
    sing[1, :3, 2] = sing[1, :3, 0]  # env 1: two equal columns
    with pytest.raises(SettingsError, match=r"env 1.*singular"):
        live.set_transforms("/World/Body", wp.array(sing, dtype=wp.mat44, device="cpu"))
    notaff = m44.copy()
    notaff[3, 0, 3] = 0.5
    with pytest.raises(SettingsError, match=r"env 3.*not affine"):
        live.set_transforms("/World/Body", wp.array(notaff, dtype=wp.mat44, device="cpu"))
    assert all(np.array_equal(a, t.o2w) for a, t in zip(before, live.tables))


def test_set_time_equals_load_at_that_time(tmp_path):
    from pxr import Gf, Usd, UsdGeom

    path = write_stage(tmp_path / "timed.usda")
    st = Usd.Stage.Open(path)
    op = UsdGeom.Xformable(st.GetPrimAtPath("/World/Ball")).GetOrderedXformOps()[0]
    op.Set(Gf.Matrix4d(*BALL_AT.reshape(-1).tolist()), 0.0)
    op.Set(Gf.Matrix4d(*translation(2.0, 0.0, 1.0).reshape(-1).tolist()), 10.0)
    st.GetRootLayer().Save()
    live = LiveScene.open(path, time=0.0)
    lidar = live.lidar("/World/Lidar", LIDAR)
    live.set_time(5.0)
    ref = scan(warp_rt.load_stage(path, time=5.0), "/World/Lidar", LIDAR)
    assert np.array_equal(lidar.scan(), ref)
    assert not np.array_equal(ref, scan(warp_rt.load_stage(path, time=0.0), "/World/Lidar", LIDAR))


def test_moving_an_emissive_mesh_moves_its_light(tmp_path):
    a = write_stage(tmp_path / "e0.usda", emissive_body=True)
    b = write_stage(tmp_path / "e1.usda", body=MOVE_BODY, emissive_body=True)
    live = LiveScene.open(a)
    s = RenderSettings(width=32, height=24, spp=2, integrator="path", threads=2)
    cam = live.camera("/World/Camera", s)
    live.set_transform("/World/Body", MOVE_BODY)
    assert np.array_equal(cam.capture().beauty, warp_rt.render(warp_rt.load_stage(b), s).beauty)


def test_a_moved_camera_follows(stage, tmp_path):
    m = np.array([[0, -1, 0, 0], [0, 0, 1, 0], [-1, 0, 0, 0], [-2.0, 0.5, 1.5, 1]])
    from pxr import Gf, Usd, UsdGeom

    path = write_stage(tmp_path / "cam.usda")
    st = Usd.Stage.Open(path)
    UsdGeom.Xformable(st.GetPrimAtPath("/World/Camera")).GetOrderedXformOps()[0].Set(
        Gf.Matrix4d(*m.reshape(-1).tolist()))
    st.GetRootLayer().Save()
    live = LiveScene.open(stage)
    cam = live.camera("/World/Camera", settings("raycast"))
    live.set_transform("/World/Camera", m)
    ref = warp_rt.render(warp_rt.load_stage(path), settings("raycast"))
    assert np.array_equal(cam.capture().aovs["distance_to_camera"], ref.aovs["distance_to_camera"], equal_nan=True)


def test_warnings_once_per_live_scene(tmp_path, caplog):
    from pxr import Usd

    path = write_stage(tmp_path / "nocam.usda")
    st = Usd.Stage.Open(path)
    st.RemovePrim("/World/Camera")
    st.GetRootLayer().Save()
    live = LiveScene.open(path)
    cam = live.camera(None, RenderSettings(width=16, height=12, integrator="raycast", threads=1))
    with caplog.at_level("WARNING", logger="warp_rt"):
        for _ in range(3):
            live.set_transform("/World/Ball", translation(1.0, 0.0, 1.0))
            cam.capture()
    auto = [r for r in caplog.records if "automatic camera" in r.getMessage()]
    assert len(auto) == 1
    live.close()


@pytest.mark.parametrize("wide", [False, True])
def test_set_points_refits_the_mesh_and_equals_the_authored_points(stage, tmp_path, monkeypatch, wide):
    """With ``wide`` the ground (2 triangles) gets a per-object wide BVH (WIDE_OBJECT_MIN_TRIANGLES 1): moving its
    points drops it (its objects go back to the refitted mesh's wp.mesh_query_ray), the scan as the authored one."""
    from pxr import Gf, Usd, UsdGeom

    import warp_rt.rendering.accel.padded_mesh as pm
    import warp_rt.rendering.accel.wide_bvh as wb

    if wide:
        if not wb.WIDE_BVH:
            pytest.skip("WARP_RT_WIDE_BVH=0")
        monkeypatch.setattr(wb, "WIDE_OBJECT_MIN_TRIANGLES", 1)

    s = 30.0
    raised = np.array([(-s, -s, 0.1), (s, -s, 0.4), (s, s, 0.4), (-s, s, 0.1)])  # a tilted plane
    path = write_stage(tmp_path / "pts.usda")
    st = Usd.Stage.Open(path)
    UsdGeom.Mesh(st.GetPrimAtPath("/World/Ground")).GetPointsAttr().Set([Gf.Vec3f(*p) for p in raised])
    st.GetRootLayer().Save()
    live = LiveScene.open(stage)
    ground = [i for i, p in enumerate(live._uploaded.prototypes) if p.path == "/World/Ground"][0]
    assert live.base.data.geom.proto_wide_on.numpy()[ground] == int(wide)
    lidar = live.lidar("/World/Lidar", LIDAR)
    lidar.scan()
    built = []
    monkeypatch.setattr(pm, "make_padded_mesh", lambda *a, **k: built.append(1))
    live.set_points("/World/Ground", raised)
    ref = scan(warp_rt.load_stage(path), "/World/Lidar", LIDAR)
    assert np.array_equal(lidar.scan(), ref)
    assert not built  # refitted, not rebuilt
    assert live.base.data.geom.proto_wide_on.numpy()[ground] == 0
    with pytest.raises(SettingsError, match="shape"):
        live.set_points("/World/Ground", raised[:3])
    with pytest.raises(SettingsError, match="/World/Nope"):
        live.set_points("/World/Nope", raised)


def test_same_seed_same_output_for_any_thread_or_env_count(stage):
    outs = []
    for envs, threads in ((1, 1), (3, 2)):
        live = LiveScene.open(stage, envs=envs)
        live.set_transform("/World/Body", MOVE_BODY, env=envs - 1)
        s = RenderSettings(width=40, height=28, spp=2, integrator="path", threads=threads, seed=3, aovs=AOVS)
        f = live.camera("/World/Camera", s).capture(envs - 1)
        ls = LidarSettings(preset="velodyne_vlp16", noise=True, seed=5, threads=threads)
        outs.append((f, live.lidar("/World/Lidar", ls).scan(envs - 1)))
    (f1, p1), (f2, p2) = outs
    assert np.array_equal(f1.beauty, f2.beauty)
    assert np.array_equal(p1, p2)


def test_depth_camera_after_move_equals_batch_depth_camera(stage, moved):
    from warp_rt.sensors.depth_camera import StructuredLight, depth_camera

    s = RenderSettings(width=40, height=28, threads=2)
    model = StructuredLight(min_depth_m=0.1, max_depth_m=40.0)
    live = LiveScene.open(stage, envs=2, env_spacing=(0.0, 25.0, 0.0))
    cam = live.depth_camera("/World/Camera", s, model, seed=4)
    live.set_transform("/World/Body", MOVE_BODY, env=1)
    live.set_transform("/World/Ball", MOVE_BALL, env=1)
    img = cam.capture(1)
    ref = depth_camera(warp_rt.load_stage(moved), s, model, seed=4)
    assert np.array_equal(img.depth, ref.depth) and np.array_equal(img.valid, ref.valid)
    assert img.valid.mean() > 0.5
    np.testing.assert_array_equal(img.position, (ref.position + np.float32([0.0, 25.0, 0.0])).astype(np.float32))
    both = cam.capture_all()  # one launch for the two envs' ideal depth, then each env's model
    for k, one in enumerate((cam.capture(0), img)):
        for name in ("depth", "valid", "ideal", "position", "incidence"):
            assert np.array_equal(getattr(both[k], name), getattr(one, name), equal_nan=True), (k, name)
    assert not np.array_equal(both[0].ideal, both[1].ideal)


def test_a_moved_lidar_follows_its_prim(stage, tmp_path):
    from pxr import Gf, Usd, UsdGeom

    path = write_stage(tmp_path / "lidar.usda")
    st = Usd.Stage.Open(path)
    UsdGeom.Xformable(st.GetPrimAtPath("/World/Lidar")).GetOrderedXformOps()[0].Set(Gf.Vec3d(1.0, -2.0, 0.8))
    st.GetRootLayer().Save()
    live = LiveScene.open(stage, envs=2)
    lidar = live.lidar("/World/Lidar", LIDAR)
    live.set_transform("/World/Lidar", translation(1.0, -2.0, 0.8), env=1)
    ref = scan(warp_rt.load_stage(path), "/World/Lidar", LIDAR)
    got = lidar.scan(1)
    assert len(got) == len(ref)
    for name in ("x", "y", "z"):  # the pose is composed in float64 (move @ load pose), USD's read directly
        np.testing.assert_allclose(got[name], ref[name], atol=1e-5)
    assert np.array_equal(got["instance_id"], ref["instance_id"])
    assert np.array_equal(lidar.scan(0), scan(warp_rt.load_stage(stage), "/World/Lidar", LIDAR))


def _shutter_stage(path, ball_samples=None):
    """The test stage with the camera's shutter open over [-1, 0]; ``ball_samples`` {time: matrix} animates it."""
    from pxr import Gf, Usd, UsdGeom

    write_stage(path)
    st = Usd.Stage.Open(str(path))
    cam = UsdGeom.Camera(st.GetPrimAtPath("/World/Camera"))
    cam.GetShutterOpenAttr().Set(-1.0)
    cam.GetShutterCloseAttr().Set(0.0)
    if ball_samples:
        op = UsdGeom.Xformable(st.GetPrimAtPath("/World/Ball")).GetOrderedXformOps()[0]
        op.GetAttr().Clear()
        for t, m in ball_samples.items():
            op.Set(Gf.Matrix4d(*np.asarray(m, np.float64).reshape(-1).tolist()), t)
    st.GetRootLayer().Save()
    return str(path)


def test_motion_blur_keys_the_previous_and_current_step_as_the_authored_samples(tmp_path):
    p1, p2 = translation(4.0, 1.5, 1.0), translation(6.0, -1.0, 1.2)
    live = LiveScene.open(_shutter_stage(tmp_path / "a.usda"), motion_blur=True)
    s = RenderSettings(width=40, height=28, spp=8, integrator="raycast", threads=2, seed=2,
                       aovs=("distance_to_camera",))
    cam = live.camera("/World/Camera", s)
    live.set_transform("/World/Ball", p1)
    cam.capture()  # step 1: the ball at p1
    live.set_transform("/World/Ball", p2)
    blurred = cam.capture()  # step 2: the ball swept from p1 (time -1) to p2 (time 0)
    ref = warp_rt.render(warp_rt.load_stage(_shutter_stage(tmp_path / "b.usda", {-1.0: p1, 0.0: p2}), time=0.0), s)
    assert np.array_equal(blurred.beauty, ref.beauty)
    sharp = warp_rt.render(warp_rt.load_stage(write_stage(tmp_path / "c.usda", ball=p2)), s)
    assert not np.array_equal(blurred.beauty, sharp.beauty)  # the sweep is visible
    # a step in which nothing moves: no blur, the same kernel
    from warp_rt.rendering.integrators import shell

    kernels = dict(shell._KERNELS)
    still = cam.capture()
    assert dict(shell._KERNELS) == kernels
    live.set_transform("/World/Body", MOVE_BODY)  # the ball stays at p2
    moved = cam.capture()
    assert not np.array_equal(still.beauty, moved.beauty)


def test_prim_transforms_read_through_the_session_layer(stage, moved):
    """A scene loaded with a session layer that moves the body: set_transform composes against that pose."""
    from pxr import Gf, Sdf, Usd, UsdGeom

    layer = Sdf.Layer.CreateAnonymous()
    st = Usd.Stage.Open(Sdf.Layer.FindOrOpen(stage), layer)
    with Usd.EditContext(st, layer):
        UsdGeom.Xformable(st.GetPrimAtPath("/World/Body")).GetOrderedXformOps()[0].Set(
            Gf.Matrix4d(*translation(1.0, 2.0, 0.5, yaw_deg=45.0).reshape(-1).tolist()))
    live = LiveScene.open(stage, session_layer=layer)
    lidar = live.lidar("/World/Lidar", LIDAR)
    live.set_transform("/World/Body", MOVE_BODY)
    live.set_transform("/World/Ball", MOVE_BALL)
    assert np.array_equal(lidar.scan(), scan(warp_rt.load_stage(moved), "/World/Lidar", LIDAR))
