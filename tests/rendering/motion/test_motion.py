"""Motion blur and rolling shutter (issue 13 items 3-4): closed forms on tiny orthographic renders."""

from __future__ import annotations

import numpy as np
import pytest

pxr = pytest.importorskip("pxr")
from pxr import Gf, Usd, UsdGeom  # noqa: E402

from warp_rt import RenderSettings  # noqa: E402
from warp_rt.core.errors import SettingsError, StageError  # noqa: E402

import warp as wp  # noqa: E402

from warp_rt.rendering.motion.device import key_transform  # noqa: E402
from warp_rt.rendering.device.types import MotionData  # noqa: E402


@wp.kernel
def _key_transform_kernel(md: MotionData, times: wp.array(dtype=float), out: wp.array2d(dtype=wp.mat44)):
    i, j = wp.tid()
    out[i, j] = key_transform(md, md.obj_key_first[i], md.obj_key_count[i], times[j])

W, H = 48, 32
UNITS_PER_PX = 0.5
AOVS = ("distance_to_camera", "instance_id")  # every render shares one kernel per Features  # orthographic aperture 240 x 160 tenths = 24 x 16 units over 48 x 32 px


def make_stage(path, translate_keys=None, rotate_keys=None, size=6.0, half_height=None, shutter=(0.0, 1.0),
               rolling=None, tcps=24.0, deform_shift=None):
    """A square (or bar) of side ``size`` at z = 0 seen by an orthographic camera from +z."""
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetTimeCodesPerSecond(tcps)
    UsdGeom.SetStageUpAxis(stage, "Y")
    cam = UsdGeom.Camera.Define(stage, "/cam")
    cam.CreateProjectionAttr("orthographic")
    cam.CreateHorizontalApertureAttr(240.0)
    cam.CreateVerticalApertureAttr(160.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100.0))
    cam.CreateShutterOpenAttr(shutter[0])
    cam.CreateShutterCloseAttr(shutter[1])
    UsdGeom.Xformable(cam).AddTranslateOp().Set(Gf.Vec3d(0, 0, 10))
    if rolling is not None:
        prim = cam.GetPrim()
        prim.CreateAttribute("omni:rtx:rollingShutter:scanOrder", pxr.Sdf.ValueTypeNames.Token).Set(rolling[0])
        prim.CreateAttribute("omni:rtx:rollingShutter:lineOffset", pxr.Sdf.ValueTypeNames.Double2).Set(
            Gf.Vec2d(*rolling[1]))
    mesh = UsdGeom.Mesh.Define(stage, "/sq")
    hx = 0.5 * size
    hy = half_height if half_height is not None else hx
    square = [(-hx, -hy, 0), (hx, -hy, 0), (hx, hy, 0), (-hx, hy, 0)]
    mesh.CreatePointsAttr(square)
    if deform_shift is not None:  # time-sampled points: the square slides by deform_shift over [0, 1]
        attr = mesh.GetPointsAttr()
        attr.Set([(x - 0.5 * deform_shift, y, z) for x, y, z in square], 0.0)
        attr.Set([(x + 0.5 * deform_shift, y, z) for x, y, z in square], 1.0)
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    mesh.CreateSubdivisionSchemeAttr("none")  # a polygon (subdivision surfaces: test_deforming_subdivision_...)
    if translate_keys:
        op = mesh.AddTranslateOp()
        for t, v in translate_keys.items():
            op.Set(Gf.Vec3d(*v), t)
    if rotate_keys:
        op = mesh.AddRotateZOp()
        for t, v in rotate_keys.items():
            op.Set(float(v), t)
    stage.GetRootLayer().Save()
    return str(path)


def render_alpha(path, spp=64, **kw):
    from warp_rt.rendering.renderer import render
    from warp_rt.usd import load_stage

    scene = load_stage(path, time=0.0)
    film = render(scene, RenderSettings(width=W, height=H, spp=spp, aovs=AOVS, **kw))
    return scene, film, film.beauty[..., 3]


def ramp_width(profile: np.ndarray) -> float:
    """10-90% width of a rising ramp [px] / 0.8: the full width of a linear ramp."""
    x = np.arange(len(profile)) + 0.5

    def cross(level):
        i = int(np.nonzero(profile >= level)[0][0])
        return x[i - 1] + (level - profile[i - 1]) / (profile[i] - profile[i - 1])

    return (cross(0.9) - cross(0.1)) / 0.8


def test_translating_square_edge_ramp_equals_displacement(tmp_path):
    d_units = 3.0  # 6 px over the shutter
    path = make_stage(tmp_path / "t.usda", translate_keys={0.0: (-0.5 * d_units, 0, 0), 1.0: (0.5 * d_units, 0, 0)})
    scene, film, alpha = render_alpha(path)
    assert "on  motion_blur" in film.metadata["features"]
    rows = alpha[10:22].mean(axis=0)  # rows inside the square
    left = rows[: W // 2]
    width = ramp_width(left)
    assert abs(width - d_units / UNITS_PER_PX) < 1.0, width
    # coverage is conserved: the blurred row integrates to the square's width
    assert abs(rows.sum() - 6.0 / UNITS_PER_PX) < 0.5
    # off: the sharp square at the render time (edge ramp <= 1 px)
    _, film_off, alpha_off = render_alpha(path, motion_blur=False)
    assert "on  motion_blur" not in film_off.metadata["features"]
    assert ramp_width(alpha_off[10:22].mean(axis=0)[: W // 2]) <= 1.0


def test_deforming_mesh_blurs_like_its_vertices(tmp_path):
    d_units = 3.0
    path = make_stage(tmp_path / "d.usda", deform_shift=d_units)
    scene, film, alpha = render_alpha(path)
    assert 0 in scene.motion.prototypes and "deforming" in film.metadata["features"]
    rows = alpha[10:22].mean(axis=0)
    assert abs(ramp_width(rows[: W // 2]) - d_units / UNITS_PER_PX) < 1.0
    assert abs(ramp_width(rows[::-1][: W // 2]) - d_units / UNITS_PER_PX) < 1.0
    assert abs(rows.sum() - 6.0 / UNITS_PER_PX) < 0.5


def test_static_scene_is_unchanged_bit_for_bit(tmp_path):
    path = make_stage(tmp_path / "s.usda")  # shutter open for a frame, nothing moves
    _, a, _ = render_alpha(path, spp=4)
    _, b, _ = render_alpha(path, spp=4, motion_blur=False)
    _, c, _ = render_alpha(path, spp=4, motion_blur=True)
    assert "on  timed" not in a.metadata["features"] and "on  motion_blur" not in a.metadata["features"]
    assert np.array_equal(a.beauty, b.beauty) and np.array_equal(a.beauty, c.beauty)


def test_rolling_shutter_slants_vertical_bar(tmp_path):
    v = 2.0  # units per time code
    line_s = 1.0 / 2400.0  # seconds per line: 0.01 time codes at 24 tc/s
    path = make_stage(tmp_path / "r.usda", translate_keys={0.0: (0, 0, 0), 1.0: (v, 0, 0)}, size=2.0,
                      half_height=20.0, shutter=(0.0, 0.0), rolling=("topToBottom", (1, 2400)))
    _, film, alpha = render_alpha(path, spp=16)
    assert "on  rolling_shutter" in film.metadata["features"]
    x = np.arange(W) + 0.5
    centroid = (alpha * x).sum(axis=1) / alpha.sum(axis=1)
    slope = np.polyfit(np.arange(H), centroid, 1)[0]
    expected = v * line_s * 24.0 / UNITS_PER_PX  # px per row
    assert abs(slope - expected) < 0.02 * expected + 1e-3, (slope, expected)
    # the same from the API, bottom to top: the slant reverses
    _, film2, alpha2 = render_alpha(path, spp=16, rolling_shutter="bottomToTop")
    c2 = (alpha2 * x).sum(axis=1) / alpha2.sum(axis=1)
    assert abs(np.polyfit(np.arange(H), c2, 1)[0] + expected) < 0.02 * expected + 1e-3


def test_rotation_keys_follow_slerp_on_device():
    from scipy.spatial.transform import Rotation, Slerp

    from warp_rt.rendering.motion.upload import motion_rows, upload_motion
    from warp_rt.core.motion_keys import SceneMotion, interpolate, make_keys

    def rz(deg):
        m = np.eye(4)
        m[:3, :3] = Rotation.from_euler("z", deg, degrees=True).as_matrix()
        return m

    keys90 = make_keys([0.0, 1.0], [rz(0), rz(90)])
    keys180 = make_keys([0.0, 1.0], [rz(0), rz(180)])  # degenerate: two shortest arcs
    keys0 = make_keys([0.0, 1.0], [rz(30), rz(30)])  # equal keys: no division by sin 0
    motion = SceneMotion(instances={0: keys90, 1: keys180, 2: keys0})
    table, _, _ = motion_rows(motion, np.arange(3), 0, [])
    keep = []
    md = upload_motion(table, "cpu", keep)
    times = np.linspace(0.0, 1.0, 9).astype(np.float32)
    out = wp.zeros((3, len(times)), dtype=wp.mat44, device="cpu")

    wp.launch(_key_transform_kernel, dim=(3, len(times)), inputs=[md, wp.array(times, dtype=float), out], device="cpu")
    got = out.numpy()
    assert np.all(np.isfinite(got))
    ref = Slerp([0.0, 1.0], Rotation.from_matrix([rz(0)[:3, :3], rz(90)[:3, :3]]))
    for j, t in enumerate(times):
        assert np.allclose(got[0, j][:3, :3], ref([t]).as_matrix()[0], atol=1e-5)
        assert np.allclose(got[0, j], interpolate(keys90, float(t)), atol=1e-5)
        assert np.allclose(got[2, j], rz(30), atol=1e-5)
        r180 = got[1, j][:3, :3]
        assert np.allclose(r180 @ r180.T, np.eye(3), atol=1e-5)  # a rotation, never a shrunk blend
    lerp = 0.5 * (rz(0) + rz(90))  # a linear blend of the matrices shrinks by cos 45 deg
    assert not np.allclose(got[0, 4], lerp, atol=1e-2)
    assert np.isclose(np.linalg.det(got[0, 4][:3, :3]), 1.0, atol=1e-5)


def test_bad_shutter_values_are_one_line_errors(tmp_path):
    from warp_rt.usd import load_stage

    path = make_stage(tmp_path / "b.usda", shutter=(1.0, 0.0))
    with pytest.raises(StageError, match="shutter:close"):
        load_stage(path, time=0.0)
    with pytest.raises(SettingsError, match="--rolling-shutter"):
        RenderSettings(rolling_shutter="sideways").validate()
    with pytest.raises(SettingsError, match="--line-time"):
        RenderSettings(line_time=-1.0).validate()
    path = make_stage(tmp_path / "b2.usda", rolling=("diagonal", (1, 100)))
    with pytest.raises(StageError, match="scanOrder"):
        load_stage(path, time=0.0)


def test_huge_velocity_and_closed_shutter_give_no_nan(tmp_path):
    path = make_stage(tmp_path / "h.usda", translate_keys={0.0: (-1e20, 0, 0), 1.0: (1e20, 0, 0)})
    _, film, alpha = render_alpha(path, spp=4)
    assert np.all(np.isfinite(film.beauty))
    path = make_stage(tmp_path / "c.usda", translate_keys={0.0: (0, 0, 0), 1.0: (4, 0, 0)}, shutter=(0.5, 0.5))
    _, film, alpha = render_alpha(path, spp=4)
    assert np.all(np.isfinite(film.beauty))
    assert "on  motion_blur" not in film.metadata["features"]


def test_aovs_see_the_middle_of_the_exposure(tmp_path):
    """A square flying toward the camera (z 0 -> 2 over the shutter): depth at mid-exposure is 10 - 1."""
    from warp_rt.rendering.renderer import render
    from warp_rt.usd import load_stage

    path = make_stage(tmp_path / "z.usda", translate_keys={0.0: (0, 0, 0), 1.0: (0, 0, 2.0)})
    scene = load_stage(path, time=0.0)
    film = render(scene, RenderSettings(width=W, height=H, spp=4, aovs=AOVS))
    depth = film.aovs["distance_to_camera"]
    assert np.allclose(depth[H // 2, W // 2], 9.0, atol=1e-4)
    assert film.aovs["instance_id"][H // 2, W // 2] > 0


def grey_quad(stage, name: str, pts, grey: float):
    """A quad of diffuse grey ``grey`` (no specular lobe) with corners ``pts``."""
    from pxr import Sdf, UsdShade

    mesh = UsdGeom.Mesh.Define(stage, name)
    mesh.CreatePointsAttr(pts)
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    mesh.CreateSubdivisionSchemeAttr("none")
    mat = UsdShade.Material.Define(stage, name + "_mat")
    sh = UsdShade.Shader.Define(stage, name + "_mat/pbr")
    sh.CreateIdAttr("UsdPreviewSurface")
    sh.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(grey, grey, grey))
    sh.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0, 0, 0))
    sh.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
    mat.CreateSurfaceOutput().ConnectToSource(sh.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)
    return mesh


def make_shadow_stage(path, d_units: float, height: float = 5.0):
    """A black bar (x in [-3, 3], y in [-6, -3]) at z = ``height`` translating by ``d_units`` in x over the
    shutter, above a white floor at z = 0, under a distant light tilted 45 degrees about x (towards +y):
    the bar's shadow falls ``height`` units further along +y (y in [-1, 2]), apart from the bar itself."""

    from pxr import UsdLux

    path = make_stage(path, size=1e-3)  # the orthographic camera of make_stage; its square is negligible
    stage = Usd.Stage.Open(path)
    grey_quad(stage, "/floor", [(-40, -40, 0), (40, -40, 0), (40, 40, 0), (-40, 40, 0)], 0.8)
    bar = grey_quad(stage, "/bar", [(-3, -6, height), (3, -6, height), (3, -3, height), (-3, -3, height)], 0.0)
    op = bar.AddTranslateOp()
    op.Set(Gf.Vec3d(-0.5 * d_units, 0, 0), 0.0)
    op.Set(Gf.Vec3d(0.5 * d_units, 0, 0), 1.0)
    sun = UsdLux.DistantLight.Define(stage, "/sun")
    sun.CreateIntensityAttr(2.0)
    sun.CreateAngleAttr(0.0)
    UsdGeom.Xformable(sun).AddRotateXOp().Set(45.0)
    stage.GetRootLayer().Save()
    return path


@pytest.mark.parametrize("integrator", [pytest.param("whitted", marks=pytest.mark.slow), "path"])
def test_moving_occluder_shadow_blurs_like_the_occluder(tmp_path, integrator):
    """Shadow rays at the camera sample's time: the shadow's edge ramp is as wide as the bar's own
    (its image-space displacement), not the sharp shadow of the bar at the render time."""
    from warp_rt.rendering.renderer import render
    from warp_rt.usd import load_stage

    d_units = 3.0  # 6 px over the shutter
    path = make_shadow_stage(tmp_path / "shadow.usda", d_units)
    scene = load_stage(path, time=0.0)
    film = render(scene, RenderSettings(width=W, height=H, spp=64, integrator=integrator, max_depth=2,
                                        aovs=AOVS))
    assert "on  motion_blur" in film.metadata["features"]
    lum = film.beauty[..., :3].mean(axis=-1)
    lit = np.median(lum[:4])  # rows y > 6: the lit floor
    assert lit > 0.05

    def rows_at(y0, y1):  # image rows whose centres lie in y in (y0, y1) (row r: y = 8 - 0.5 (r + 0.5))
        y = 8.0 - UNITS_PER_PX * (np.arange(H) + 0.5)
        return lum[(y > y0 + 0.5) & (y < y1 - 0.5)].mean(axis=0)

    want = d_units / UNITS_PER_PX
    for name, (y0, y1) in {"bar": (-6.0, -3.0), "shadow": (-1.0, 2.0)}.items():
        dark = 1.0 - rows_at(y0, y1) / lit  # 1 where the bar or its shadow covers the floor at every time
        assert dark.max() > 0.9, (name, dark.max())
        left = dark[: W // 2]
        assert abs(ramp_width(left) - want) < 1.0, (name, ramp_width(left))
        assert abs(ramp_width(dark[::-1][: W // 2]) - want) < 1.0, name


@pytest.mark.parametrize("integrator", ["whitted", "path"])
def test_shadow_linked_light_blurs_the_shadow_of_a_moving_occluder(tmp_path, integrator):
    """Shadow links and motion compose in the one scene query: the sun's shadow link leaves out a static
    ghost quad (its shadow is absent), and the moving bar's shadow under that linked light still has the
    edge ramp of the bar's displacement (time-averaged), not the sharp shadow of its render-time pose."""
    from pxr import Sdf, UsdLux

    from warp_rt.rendering.renderer import render
    from warp_rt.usd import load_stage

    d_units = 3.0  # 6 px over the shutter
    path = make_shadow_stage(tmp_path / "linked_shadow.usda", d_units)
    stage = Usd.Stage.Open(path)
    # off the frame (y < -8), its shadow would fall on the floor at x in [7, 11], y in [-6, -4]
    grey_quad(stage, "/ghost", [(7, -11, 5), (11, -11, 5), (11, -9, 5), (7, -9, 5)], 0.0)
    shadow_link = UsdLux.LightAPI(stage.GetPrimAtPath("/sun")).GetShadowLinkCollectionAPI()
    shadow_link.GetExcludesRel().AddTarget(Sdf.Path("/ghost"))
    stage.GetRootLayer().Save()
    scene = load_stage(path, time=0.0)
    film = render(scene, RenderSettings(width=W, height=H, spp=64, integrator=integrator, max_depth=2,
                                        aovs=AOVS))
    assert "on  motion_blur" in film.metadata["features"]
    assert "on  light_linking" in film.metadata["features"]
    lum = film.beauty[..., :3].mean(axis=-1)
    lit = np.median(lum[:4])  # rows y > 6: the lit floor
    assert lit > 0.05
    y = 8.0 - UNITS_PER_PX * (np.arange(H) + 0.5)  # row centres
    x = -12.0 + UNITS_PER_PX * (np.arange(W) + 0.5)  # column centres
    ghost_shadow = lum[np.ix_((y > -5.5) & (y < -4.5), (x > 7.5) & (x < 10.5))]
    assert np.abs(ghost_shadow / lit - 1.0).max() < 0.1  # left out of the sun's shadow link: lit floor
    shadow = 1.0 - lum[(y > -0.5) & (y < 1.5)].mean(axis=0) / lit  # the bar's shadow, y in (-1, 2)
    assert shadow.max() > 0.9
    want = d_units / UNITS_PER_PX
    assert abs(ramp_width(shadow[: W // 2]) - want) < 1.0, ramp_width(shadow[: W // 2])
    assert abs(ramp_width(shadow[::-1][: W // 2]) - want) < 1.0, ramp_width(shadow[::-1][: W // 2])


def make_instancer_stage(path, positions=None, velocities=None, tcps=24.0):
    """make_stage's camera over a PointInstancer of one square (side 6) with time-sampled ``positions``
    ({time: [(x, y, z), ...]}) or positions at 0 plus ``velocities`` [units per second]."""
    from pxr import Vt

    path = make_stage(path, size=1e-3, tcps=tcps)  # the camera; its own square is negligible
    stage = Usd.Stage.Open(path)
    inst = UsdGeom.PointInstancer.Define(stage, "/inst")
    proto = UsdGeom.Mesh.Define(stage, "/inst/protos/sq")
    proto.CreatePointsAttr([(-3, -3, 0), (3, -3, 0), (3, 3, 0), (-3, 3, 0)])
    proto.CreateFaceVertexCountsAttr([4])
    proto.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    proto.CreateSubdivisionSchemeAttr("none")
    inst.CreatePrototypesRel().SetTargets([proto.GetPath()])
    inst.CreateProtoIndicesAttr([0])
    attr = inst.CreatePositionsAttr()
    if positions is not None:
        for t, p in positions.items():
            attr.Set(Vt.Vec3fArray([Gf.Vec3f(*v) for v in p]), t)
    else:
        attr.Set(Vt.Vec3fArray([Gf.Vec3f(0, 0, 0)]), 0.0)
        inst.CreateVelocitiesAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*v) for v in velocities]), 0.0)
    stage.GetRootLayer().Save()
    return path


def test_point_instancer_motion_gives_the_ramp_of_its_displacement(tmp_path):
    """Time-sampled positions, and velocities (units per second, UsdGeomPointInstancer), both blur an
    instance by its displacement over the shutter; no "not blurred" warning."""
    d_units = 3.0  # 6 px
    want = d_units / UNITS_PER_PX
    sampled = make_instancer_stage(tmp_path / "p.usda", positions={0.0: [(-0.5 * d_units, 0, 0)],
                                                                   1.0: [(0.5 * d_units, 0, 0)]})
    moving = make_instancer_stage(tmp_path / "v.usda", velocities=[(d_units * 24.0, 0, 0)])  # 1 frame at 24 tc/s
    for path, shift in ((sampled, 0.0), (moving, 0.5 * d_units)):
        scene, film, alpha = render_alpha(path)
        assert "on  motion_blur" in film.metadata["features"], path
        assert not any("not blurred" in line or "not motion blurred" in line for line in scene.warnings.summary())
        rows = alpha[10:22].mean(axis=0)
        assert abs(ramp_width(rows[: W // 2]) - want) < 1.0, (path, ramp_width(rows[: W // 2]))
        assert abs(ramp_width(rows[::-1][: W // 2]) - want) < 1.0, path
        assert abs(rows.sum() - 6.0 / UNITS_PER_PX) < 0.5
        x = np.arange(W) + 0.5
        centre = (rows * x).sum() / rows.sum()  # the square's mean position over the shutter
        assert abs(centre - (W / 2 + shift / UNITS_PER_PX)) < 0.25, (path, centre)


def make_subdiv_stage(path, stretch: float):
    """A Catmull-Clark 2 x 2 quad grid (side 8) whose cage stretches in x by ``stretch`` over [0, 1]."""
    path = make_stage(path, size=1e-3)
    stage = Usd.Stage.Open(path)
    mesh = UsdGeom.Mesh.Define(stage, "/blob")
    grid = [(x, y, 0.0) for y in (-4.0, 0.0, 4.0) for x in (-4.0, 0.0, 4.0)]
    mesh.CreateFaceVertexCountsAttr([4, 4, 4, 4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 4, 3, 1, 2, 5, 4, 3, 4, 7, 6, 4, 5, 8, 7])
    mesh.CreateSubdivisionSchemeAttr("catmullClark")
    attr = mesh.CreatePointsAttr()
    attr.Set(grid, 0.0)
    attr.Set([(x * stretch, y, z) for x, y, z in grid], 1.0)
    stage.GetRootLayer().Save()
    return path


def test_deforming_subdivision_surface_blurs_like_the_average_of_its_keys(tmp_path):
    """Time-sampled cage points of a Catmull-Clark mesh: each key refined (usd/subdiv.py), blended per
    ray; the blurred coverage equals the mean of static renders across the shutter (refinement is
    linear in the cage, so the refined keys' blend is the refinement of the blended cage)."""
    from warp_rt.rendering.renderer import render
    from warp_rt.usd import load_stage

    path = make_subdiv_stage(tmp_path / "s.usda", stretch=1.6)
    scene = load_stage(path, time=0.0, subdiv_level=2)
    film = render(scene, RenderSettings(width=W, height=H, spp=64, aovs=AOVS))
    alpha = film.beauty[..., 3]
    assert "deforming" in film.metadata["features"] and 1 in scene.motion.prototypes
    assert scene.prototypes[1].subdivision.startswith("catmullClark level 2")
    assert not any("not motion blurred" in line for line in scene.warnings.summary())
    times = (np.arange(16) + 0.5) / 16
    static = []
    for t in times:
        s = load_stage(path, time=float(t), subdiv_level=2)
        static.append(render(s, RenderSettings(width=W, height=H, spp=16, aovs=AOVS, motion_blur=False))
                      .beauty[..., 3])
    mean = np.mean(static, axis=0)
    assert np.abs(alpha - mean).mean() < 0.01, np.abs(alpha - mean).mean()
    cols, cols_mean = alpha[8:24].mean(axis=0), mean[8:24].mean(axis=0)  # coverage across x (rows average noise)
    assert np.abs(cols - cols_mean).max() < 0.05, np.abs(cols - cols_mean).max()
    mid = static[8][8:24].mean(axis=0)  # a sharp frame differs from the blur along the moving sides
    assert np.abs(cols - mid).max() > 0.2, np.abs(cols - mid).max()


def test_rotating_bar_sweeps_the_slerp_sector(tmp_path):
    """A bar (half-length 6, half-width 0.5) turning 0 -> 90 degrees about z over the shutter: each pixel's
    coverage equals the fraction of the shutter the rotating bar covers it (numpy, 4 x 4 sub-pixels x 512
    times). A linear blend of the two matrices would shrink the bar to cos 45 of its length half way:
    the tips' arc at 45 degrees (radius 5.5, never reached by the blend) must be covered."""
    path = make_stage(tmp_path / "rot.usda", size=12.0, half_height=0.5, rotate_keys={0.0: 0.0, 1.0: 90.0})
    _, film, alpha = render_alpha(path, spp=256)
    sub = (np.arange(4) + 0.5) / 4
    jj = (np.arange(W)[:, None] + sub[None, :]).ravel()
    ii = (np.arange(H)[:, None] + sub[None, :]).ravel()
    x = -12.0 + UNITS_PER_PX * jj[None, :] + 0.0 * ii[:, None]
    y = 8.0 - UNITS_PER_PX * ii[:, None] + 0.0 * jj[None, :]
    cover = np.zeros_like(x)
    for a in np.radians(90.0 * (np.arange(512) + 0.5) / 512):  # the bar at angle a: rotate the point by -a
        xr = np.cos(a) * x + np.sin(a) * y
        yr = -np.sin(a) * x + np.cos(a) * y
        cover += (np.abs(xr) <= 6.0) & (np.abs(yr) <= 0.5)
    expected = (cover / 512).reshape(H, 4, W, 4).mean(axis=(1, 3))
    assert np.abs(alpha - expected).mean() < 0.01, np.abs(alpha - expected).mean()
    # the tips' arc at 45 degrees: (5.5 cos 45, 5.5 sin 45) = (3.9, 3.9) -> pixel (row 8, col 31)
    r, c = int((8.0 - 3.9) / UNITS_PER_PX), int((12.0 + 3.9) / UNITS_PER_PX)
    assert expected[r, c] > 0.05 and abs(alpha[r, c] - expected[r, c]) < 0.05, (alpha[r, c], expected[r, c])


def make_moving_light_stage(path, half_travel: float, height: float = 3.0):
    """A point light (SphereLight, treatAsPoint) at z = ``height`` translating from x = -half_travel to
    +half_travel over the shutter [0, 1], above a diffuse floor (albedo 0.8) at z = 0."""
    from pxr import UsdLux

    path = make_stage(path, size=1e-3)
    stage = Usd.Stage.Open(path)
    grey_quad(stage, "/floor", [(-40, -40, 0), (40, -40, 0), (40, 40, 0), (-40, 40, 0)], 0.8)
    bulb = UsdLux.SphereLight.Define(stage, "/bulb")
    bulb.CreateTreatAsPointAttr(True)
    bulb.CreateRadiusAttr(0.0)
    bulb.CreateIntensityAttr(10.0)
    op = bulb.AddTranslateOp()
    op.Set(Gf.Vec3d(-half_travel, 0, height), 0.0)
    op.Set(Gf.Vec3d(half_travel, 0, height), 1.0)
    stage.GetRootLayer().Save()
    return path


def point_light_floor_radiance(intensity: float, height: float, x0: float, x1: float) -> np.ndarray:
    """[H, W] floor radiance 0.8 / pi * E averaged over the shutter, E = I h / r^3 from a point light
    moving uniformly in x from x0 to x1 (x0 = x1: at rest), on a 4 x 4 grid per pixel: the time average
    of I h / (u^2 + c^2)^1.5 over u = x - x_light is I h [u / (c^2 sqrt(u^2 + c^2))] / (x1 - x0)."""
    sub = (np.arange(4) + 0.5) / 4
    x = -12.0 + UNITS_PER_PX * (np.arange(W)[:, None] + sub).ravel()[None, :]
    y = 8.0 - UNITS_PER_PX * (np.arange(H)[:, None] + sub).ravel()[:, None]
    c2 = y ** 2 + height ** 2
    if x1 == x0:
        e = intensity * height / ((x - x0) ** 2 + c2) ** 1.5
    else:
        def f(u):
            return intensity * height * u / (c2 * np.sqrt(u ** 2 + c2))
        e = (f(x - x0) - f(x - x1)) / (x1 - x0)
    return (0.8 / np.pi * e).reshape(H, 4, W, 4).mean(axis=(1, 3))


@pytest.mark.parametrize("integrator", ["raycast", "path", pytest.param("whitted", marks=pytest.mark.slow)])
def test_moving_light_lights_the_floor_with_its_time_average(tmp_path, integrator):
    """A point light travelling from x = -4 to 4 (16 px) over the shutter [0, 1]: the floor shows the time
    average of the irradiance along its path (closed form), not the light at its render-time pose
    (x = -4, 2.8x brighter below it): per-column means within 3%, per-pixel median within 3%.  Without
    motion blur the floor is lit from the render-time pose."""
    from warp_rt.rendering.renderer import render
    from warp_rt.usd import load_stage

    path = make_moving_light_stage(tmp_path / "bulb.usda", half_travel=4.0)
    scene = load_stage(path, time=0.0)
    assert list(scene.motion.lights) == ["/bulb"]
    assert not [w for w in scene.warnings.summary() if "light" in w]
    intensity = float(scene.lights[0].radiance[0])
    film = render(scene, RenderSettings(width=W, height=H, spp=512, integrator=integrator, max_depth=2, aovs=AOVS))
    assert "on  moving_lights" in film.metadata["features"]
    got = film.beauty[..., 0]
    want = point_light_floor_radiance(intensity, 3.0, -4.0, 4.0)
    posed = point_light_floor_radiance(intensity, 3.0, -4.0, -4.0)
    below = int((-4.0 + 12.0) / UNITS_PER_PX)
    assert posed[H // 2, below] > 2.5 * want[H // 2, below]  # the blur is far from the render-time pose
    # the time sampling's noise: 1.0% per column, 1.4% per pixel (median) at 512 spp, measured
    np.testing.assert_allclose(got.mean(axis=0), want.mean(axis=0), rtol=0.03)
    assert np.median(np.abs(got / want - 1.0)) < 0.03
    assert abs(got.mean() / want.mean() - 1.0) < 0.01
    film = render(scene, RenderSettings(width=W, height=H, spp=16, integrator=integrator, max_depth=2, aovs=AOVS,
                                        motion_blur=False))
    np.testing.assert_allclose(film.beauty[..., 0].mean(axis=0), posed.mean(axis=0), rtol=0.03)


def test_static_light_scene_compiles_no_moving_lights(tmp_path):
    """Only lights that move turn on the moving-light posing: a moving occluder under a still sun does not."""
    from warp_rt.rendering.features import compute_features
    from warp_rt.usd import load_stage

    scene = load_stage(make_shadow_stage(tmp_path / "shadow.usda", 3.0), time=0.0)
    assert scene.motion.instances and not scene.motion.lights
    f = compute_features(scene, RenderSettings(width=W, height=H, integrator="path"))
    assert f.timed and f.motion_blur and not f.moving_lights


def test_turning_dome_light_is_reported_not_silently_static(tmp_path):
    """A DomeLight turning over the shutter is lit from its render-time pose: one warning names it; a
    moving DistantLight is blurred instead (keys, no warning)."""
    from pxr import UsdLux

    from warp_rt.usd import load_stage

    path = make_shadow_stage(tmp_path / "shadow.usda", 3.0)
    stage = Usd.Stage.Open(path)
    op = UsdGeom.Xformable(stage.GetPrimAtPath("/sun")).AddRotateYOp()
    op.Set(-10.0, -1.0)
    op.Set(10.0, 1.0)
    dome = UsdLux.DomeLight.Define(stage, "/sky")
    dome.CreateIntensityAttr(0.1)
    spin = dome.AddRotateYOp()
    spin.Set(-30.0, -1.0)
    spin.Set(30.0, 1.0)
    stage.GetRootLayer().Save()
    scene = load_stage(path, time=0.0)
    lines = [w for w in scene.warnings.summary() if "over the shutter" in w]
    assert len(lines) == 1 and "/sky" in lines[0] and "DomeLight" in lines[0], lines
    assert list(scene.motion.lights) == ["/sun"]


def make_moving_emitter_stage(path, half_travel: float, height: float = 3.0, side: float = 0.2,
                              glow: float = 100.0, deform: bool = False):
    """A small emissive square (side ``side``, emitting downwards, black otherwise) at z = ``height``
    translating from x = -half_travel to +half_travel over the shutter (or, with ``deform``, its points
    time-sampled), above the diffuse floor (albedo 0.8)."""
    from pxr import Sdf, UsdShade

    path = make_stage(path, size=1e-3)
    stage = Usd.Stage.Open(path)
    grey_quad(stage, "/floor", [(-40, -40, 0), (40, -40, 0), (40, 40, 0), (-40, 40, 0)], 0.8)
    h = 0.5 * side
    square = [(-h, -h, height), (-h, h, height), (h, h, height), (h, -h, height)]  # normal -z
    glow_quad = grey_quad(stage, "/glow", square, 0.0)
    sh = UsdShade.Shader.Get(stage, "/glow_mat/pbr")
    sh.CreateInput("emissiveColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(glow, glow, glow))
    if deform:
        attr = glow_quad.GetPointsAttr()
        attr.Set([(x, y, z) for x, y, z in square], 0.0)
        attr.Set([(x + 0.1, y, z) for x, y, z in square], 1.0)
    else:
        op = glow_quad.AddTranslateOp()
        op.Set(Gf.Vec3d(-half_travel, 0, 0), 0.0)
        op.Set(Gf.Vec3d(half_travel, 0, 0), 1.0)
    stage.GetRootLayer().Save()
    return path


def small_emitter_floor_radiance(power: float, height: float, x0: float, x1: float) -> np.ndarray:
    """[H, W] floor radiance 0.8 / pi * E averaged over the shutter under a small downward emitter of
    L * area = ``power`` moving in x from x0 to x1: E = L A cos cos / r^2 = L A h^2 / r^4, whose average
    over u = x - x_emitter is L A h^2 [u / (2 c^2 (u^2 + c^2)) + atan(u / c) / (2 c^3)] / (x1 - x0)."""
    sub = (np.arange(4) + 0.5) / 4
    x = -12.0 + UNITS_PER_PX * (np.arange(W)[:, None] + sub).ravel()[None, :]
    y = 8.0 - UNITS_PER_PX * (np.arange(H)[:, None] + sub).ravel()[:, None]
    c2 = y ** 2 + height ** 2
    c = np.sqrt(c2)

    def f(u):
        return power * height ** 2 * (u / (2 * c2 * (u ** 2 + c2)) + np.arctan(u / c) / (2 * c2 * c))
    e = (f(x - x0) - f(x - x1)) / (x1 - x0)
    return (0.8 / np.pi * e).reshape(H, 4, W, 4).mean(axis=(1, 3))


@pytest.mark.parametrize("integrator", ["raycast", "path", pytest.param("whitted", marks=pytest.mark.slow)])
def test_moving_emissive_mesh_lights_the_floor_with_its_time_average(tmp_path, integrator):
    """A small emissive square moving 8 units over the shutter: its next-event samples (the emitter rows,
    posed at each sample's time, device.motion.emitter_at) light the floor with the time average of its
    irradiance (closed form), as the moving point light does; no warning."""
    from warp_rt.rendering.renderer import render
    from warp_rt.usd import load_stage

    path = make_moving_emitter_stage(tmp_path / "glow.usda", half_travel=4.0)
    scene = load_stage(path, time=0.0)
    assert scene.motion.instances and not [w for w in scene.warnings.summary() if "emissive" in w]
    glow = next(m for m in scene.materials if m.is_emissive)
    film = render(scene, RenderSettings(width=W, height=H, spp=512, integrator=integrator, max_depth=2, aovs=AOVS))
    assert "on  moving_lights" in film.metadata["features"]
    want = small_emitter_floor_radiance(float(glow.emissive_color[0]) * 0.04, 3.0, -4.0, 4.0)
    y = 8.0 - UNITS_PER_PX * (np.arange(H) + 0.5)
    floor = np.abs(y) > 0.75  # rows away from the square's own (black) streak
    got = film.beauty[floor, :, 0]
    np.testing.assert_allclose(got.mean(axis=0), want[floor].mean(axis=0), rtol=0.04)
    assert np.median(np.abs(got / want[floor] - 1.0)) < 0.04
    assert abs(got.mean() / want[floor].mean() - 1.0) < 0.015


def test_deforming_emissive_mesh_is_reported(tmp_path):
    """An emissive mesh whose points are time-sampled: rays see it deform, its next-event light keeps
    its render-time shape: one warning names it."""
    from warp_rt.usd import load_stage

    scene = load_stage(make_moving_emitter_stage(tmp_path / "d.usda", 0.0, deform=True), time=0.0)
    assert scene.motion.prototypes
    lines = [w for w in scene.warnings.summary() if "emissive mesh deforming" in w]
    assert len(lines) == 1 and "/glow" in lines[0], lines


def test_nested_moving_instancer_is_reported(tmp_path):
    """A moving PointInstancer inside another one's prototype keeps only the outer motion: warned once."""
    from pxr import Vt

    from warp_rt.usd import load_stage

    path = make_instancer_stage(tmp_path / "outer.usda", positions={0.0: [(0, 0, 0)], 1.0: [(1, 0, 0)]})
    stage = Usd.Stage.Open(path)
    inner = UsdGeom.PointInstancer.Define(stage, "/inst/protos/inner")
    sq = UsdGeom.Mesh.Define(stage, "/inst/protos/inner/protos/sq")
    sq.CreatePointsAttr([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)])
    sq.CreateFaceVertexCountsAttr([4])
    sq.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    inner.CreatePrototypesRel().SetTargets([sq.GetPath()])
    inner.CreateProtoIndicesAttr([0])
    pos = inner.CreatePositionsAttr()
    pos.Set(Vt.Vec3fArray([Gf.Vec3f(0, 0, 0)]), 0.0)
    pos.Set(Vt.Vec3fArray([Gf.Vec3f(0, 2, 0)]), 1.0)
    outer = UsdGeom.PointInstancer(stage.GetPrimAtPath("/inst"))
    outer.GetPrototypesRel().AddTarget(inner.GetPath())
    stage.GetRootLayer().Save()
    scene = load_stage(path, time=0.0)
    lines = [w for w in scene.warnings.summary() if "inside another PointInstancer" in w]
    assert len(lines) == 1 and "/inst/protos/inner" in lines[0], scene.warnings.summary()
    plain = load_stage(make_instancer_stage(tmp_path / "plain.usda", positions={0.0: [(0, 0, 0)], 1.0: [(1, 0, 0)]}),
                       time=0.0)
    assert not [w for w in plain.warnings.summary() if "inside another PointInstancer" in w]
