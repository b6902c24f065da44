"""Ray path debugging (warp_rt.debug): the recorded rays obey optics, and the 3D view / VTK files show them.

The optics checks use nothing of the renderer's own math: the incoming direction is
the previous segment of the same sample (end - origin), the normal the one recorded at
its end, and the expectations are the law of reflection and Snell's law; which side of
the glass a ray is on comes from the sphere's centre and radius in the stage file.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import STAGES
from PIL import Image

import warp_rt
from warp_rt.debug import KIND_COLORS, SEGMENT_KINDS, sample_pixels, save_vtm, show, summary_table, trace_pixels
from warp_rt.debug.trace import FLAG_BLOCKED, FLAG_MISS, KIND_INDEX, LIGHT_KINDS
from warp_rt.debug.vtk_io import frustum_polydata, hit_mask, light_glyphs, scene_meshes, shape_meshes
from warp_rt.rendering.device.constants import RAY_OFFSET_ABSOLUTE, RAY_OFFSET_RELATIVE

STAGE = STAGES / "mirror_glass.usda"
#: Authored in stages/mirror_glass.usda.
MIRROR_CENTER, MIRROR_RADIUS = np.array([-1.4, 0.6, 0.0]), 0.6
GLASS_CENTER, GLASS_RADIUS, GLASS_IOR = np.array([0.1, 0.6, 0.9]), 0.6, 1.5
RECT_LIGHT = ("/World/Lights/Panel", 1.5, 1.0)  # path, width (local X), height (local Y)
#: Float32 directions from segment end points a few units long: errors ~2e-7 measured; 50x headroom.
ANGLE_TOL = 1e-5
#: GGX with the smallest alpha (warp_rt.rendering.bsdf.microfacet.ALPHA_MIN = 1e-4) stands in for a
#: perfect mirror in the path tracer: reflected directions spread by a few alpha.
GGX_MIRROR_TOL = 2e-3
SIZE = (40, 30)
SHOT = (400, 300)
#: A colour counts as a kind's when no channel differs by more than this (0..255).
COLOR_TOL = 12


@pytest.fixture(scope="module")
def scene():
    return warp_rt.load_stage(str(STAGE))


def _ids(scene, path):
    return next(i for i, (p, _) in scene.instance_paths.items() if p == path)


@pytest.fixture(scope="module")
def object_pixels(scene):
    """Every 3rd pixel whose camera ray hits the mirror or the glass sphere (pixel-centre instance id)."""
    film = warp_rt.render(scene, warp_rt.RenderSettings(width=SIZE[0], height=SIZE[1], aovs=("instance_id",)))
    ids = film.aovs["instance_id"]
    wanted = [_ids(scene, "/World/Shapes/Mirror"), _ids(scene, "/World/Shapes/Glass")]
    ys, xs = np.nonzero(np.isin(ids, wanted))
    return [(int(x), int(y)) for x, y in zip(xs, ys)][::3]


@pytest.fixture(scope="module", params=[("whitted", 2), ("path", 4)], ids=["whitted", "path"])
def records(request, scene, object_pixels):
    integrator, spp = request.param
    settings = warp_rt.RenderSettings(width=SIZE[0], height=SIZE[1], spp=spp, integrator=integrator, aovs=(), seed=3)
    return trace_pixels(scene, object_pixels, settings)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _with_parents(rays, kind_name):
    """(child rows, parent rows) for every segment of a kind: the parent is the latest earlier
    segment of the same sample one level up that can spawn rays (not a ray toward a light)."""
    kind, depth, sample = rays["kind"], rays["depth"], rays["sample"]
    children, parents = [], []
    for i in np.nonzero(kind == KIND_INDEX[kind_name])[0]:
        cand = np.nonzero((sample[:i] == sample[i]) & (depth[:i] == depth[i] - 1) & ~np.isin(kind[:i], LIGHT_KINDS))[0]
        assert len(cand), f"{kind_name} segment {i} has no parent"
        children.append(i)
        parents.append(cand[-1])
    return np.array(children, int), np.array(parents, int)


def _checked_geometry(rays, child, parent):
    """Incoming / outgoing unit directions and the recorded normal at the parent's end."""
    assert not np.any(rays["flags"][parent] & FLAG_MISS), "a ray that left the scene spawned a segment"
    p_end = rays["end"][parent].astype(np.float64)
    origin = rays["origin"][child].astype(np.float64)
    # the child starts where its parent ended, moved off the surface by the ray offset
    bound = RAY_OFFSET_ABSOLUTE + RAY_OFFSET_RELATIVE * np.abs(p_end).max(-1) * 1.01 + 1e-6
    assert np.all(np.linalg.norm(origin - p_end, axis=-1) <= bound)
    d_in = _unit(p_end - rays["origin"][parent].astype(np.float64))
    d_out = _unit(rays["end"][child].astype(np.float64) - origin)
    n = rays["normal"][parent].astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-5)
    assert np.all(np.sum(d_in * n, -1) < 0.0), "recorded normals face the incoming ray"
    return d_in, d_out, n


def test_kind_table_matches_the_device_record():
    from warp_rt.rendering.record import device as record

    assert SEGMENT_KINDS == record.SEGMENT_KINDS
    assert (FLAG_BLOCKED, FLAG_MISS) == (int(record.FLAG_BLOCKED), int(record.FLAG_MISS))
    assert set(KIND_COLORS) == set(SEGMENT_KINDS)
    assert len(set(KIND_COLORS.values())) == len(SEGMENT_KINDS)


def test_reflections_obey_the_law_of_reflection(scene, records):
    mirror, glass = _ids(scene, "/World/Shapes/Mirror"), _ids(scene, "/World/Shapes/Glass")
    checked = {mirror: 0, glass: 0}
    for rays in records.rays:
        assert not rays["truncated"]
        child, parent = _with_parents(rays, "reflection")
        if not len(child):
            continue
        d_in, d_out, n = _checked_geometry(rays, child, parent)
        cos_in, cos_out = -np.sum(d_in * n, -1), np.sum(d_out * n, -1)
        plane = _unit(np.cross(d_in, n))  # normal of the plane of incidence
        surface = rays["instance_id"][parent]
        # a perfect mirror in whitted; in path only the smooth dielectric's branch is a delta
        tol = np.where((surface == mirror) & (records.settings.integrator.value == "path"), GGX_MIRROR_TOL, ANGLE_TOL)
        assert np.all(np.abs(cos_in - cos_out) <= tol), np.abs(cos_in - cos_out).max()
        assert np.all(np.abs(np.sum(d_out * plane, -1)) <= tol)
        for obj in checked:
            checked[obj] += int(np.count_nonzero(surface == obj))
    assert checked[mirror] >= 20 and checked[glass] >= 5, checked  # the test saw both kinds of reflector


def test_refractions_obey_snell(scene, records):
    glass = _ids(scene, "/World/Shapes/Glass")
    entering_seen, leaving_seen = 0, 0
    for rays in records.rays:
        child, parent = _with_parents(rays, "refraction")
        if not len(child):
            continue
        assert np.all(rays["instance_id"][parent] == glass)
        d_in, d_out, n = _checked_geometry(rays, child, parent)
        hit = rays["end"][parent].astype(np.float64)
        outward = (hit - GLASS_CENTER) / GLASS_RADIUS
        np.testing.assert_allclose(np.linalg.norm(hit - GLASS_CENTER, axis=-1), GLASS_RADIUS, atol=1e-5)
        np.testing.assert_allclose(np.abs(np.sum(n * outward, -1)), 1.0, atol=1e-5)  # the sphere's normal
        entering = np.sum(d_in * outward, -1) < 0.0
        n1 = np.where(entering, 1.0, GLASS_IOR)
        n2 = np.where(entering, GLASS_IOR, 1.0)
        sin_in = np.linalg.norm(np.cross(d_in, n), axis=-1)
        sin_out = np.linalg.norm(np.cross(d_out, n), axis=-1)
        assert np.all(np.abs(n1 * sin_in - n2 * sin_out) <= 2 * ANGLE_TOL), np.abs(n1 * sin_in - n2 * sin_out).max()
        assert np.all(np.sum(d_out * n, -1) < 0.0)  # through the surface, not back
        assert np.all(np.abs(np.sum(d_out * _unit(np.cross(d_in, n)), -1)) <= ANGLE_TOL)  # coplanar
        entering_seen += int(entering.sum())
        leaving_seen += int((~entering).sum())
    assert entering_seen >= 10 and leaving_seen >= 10, (entering_seen, leaving_seen)


def test_records_hold_each_pixels_value(scene, records):
    spp = records.settings.spp
    for rays, value in zip(records.rays, records.values):
        np.testing.assert_allclose(rays["contribution"].sum(0) / spp, value[:3], rtol=1e-4, atol=1e-6)
        assert np.count_nonzero(rays["kind"] == KIND_INDEX["camera"]) == spp


def test_sparse_sample_contributions_sum_to_the_rendered_pixels(scene):
    pixels = sample_pixels(*SIZE, 20, seed=11)
    assert len(set(pixels)) == 20 and all(0 <= x < SIZE[0] and 0 <= y < SIZE[1] for x, y in pixels)
    assert pixels == sample_pixels(*SIZE, 20, seed=11) and pixels != sample_pixels(*SIZE, 20, seed=12)
    settings = warp_rt.RenderSettings(width=SIZE[0], height=SIZE[1], spp=2, integrator="path", aovs=(), seed=7)
    records = trace_pixels(scene, pixels, settings)
    plain = warp_rt.render(scene, settings)  # recording off: the reference values
    assert records.pixels == tuple(pixels)
    for (x, y), rays, value in zip(pixels, records.rays, records.values):
        np.testing.assert_array_equal(value, plain.beauty[y, x])
        np.testing.assert_allclose(rays["contribution"].sum(0) / 2, plain.beauty[y, x, :3], rtol=1e-4, atol=1e-6)


def test_bad_pixels_and_samples_raise_settings_errors(scene):
    settings = warp_rt.RenderSettings(width=SIZE[0], height=SIZE[1], aovs=())
    for bad in ([(40, 0)], [(0, -1)], []):
        with pytest.raises(warp_rt.SettingsError, match="pixel"):
            trace_pixels(scene, bad, settings)
    with pytest.raises(warp_rt.SettingsError, match="random-pixels"):
        sample_pixels(4, 3, 13)


@pytest.fixture(scope="module")
def whitted_records(scene, object_pixels):
    settings = warp_rt.RenderSettings(width=SIZE[0], height=SIZE[1], spp=1, integrator="whitted", aovs=(), seed=3)
    return trace_pixels(scene, object_pixels[::4], settings)


def _color_count(img: np.ndarray, rgb) -> int:
    return int(np.count_nonzero(np.abs(img[..., :3].astype(int) - np.array(rgb)).max(-1) <= COLOR_TOL))


def test_screenshot_shows_the_kind_colours(scene, whitted_records, tmp_path):
    with_rays, without = tmp_path / "rays.png", tmp_path / "scene.png"
    show(whitted_records, scene, screenshot=str(with_rays), window_size=SHOT, legend=False, text=False)
    show(whitted_records.without_rays(), scene, screenshot=str(without), window_size=SHOT, legend=False, text=False)
    a = np.asarray(Image.open(with_rays).convert("RGB"))
    b = np.asarray(Image.open(without).convert("RGB"))
    assert a.shape == (SHOT[1], SHOT[0], 3)
    seg = whitted_records.concatenated()
    unblocked = (seg["flags"] & FLAG_BLOCKED) == 0
    present = sorted(set(seg["kind"][unblocked].tolist()))
    assert {KIND_INDEX[k] for k in ("camera", "shadow", "reflection", "refraction")} <= set(present)
    for k in present:
        rgb = KIND_COLORS[SEGMENT_KINDS[k]]
        assert _color_count(a, rgb) >= 20, SEGMENT_KINDS[k]
        assert _color_count(b, rgb) <= 2, SEGMENT_KINDS[k]  # the colour comes from the rays, not the scene
    absent = [name for i, name in enumerate(SEGMENT_KINDS) if i not in set(seg["kind"].tolist())]
    for name in absent:  # whitted traces no diffuse bounces and no light samples
        assert _color_count(a, KIND_COLORS[name]) <= 2, name
    # with legend and values it still renders (the legend lists the kinds present)
    full = tmp_path / "full.png"
    show(whitted_records, scene, screenshot=str(full), window_size=SHOT)
    assert Image.open(full).size == SHOT


def test_saved_multiblock_reads_back(scene, whitted_records, tmp_path):
    import pyvista as pv

    out = tmp_path / "rays.vtm"
    files = save_vtm(str(out), whitted_records, scene)
    assert files[0] == str(out) and len(files) > 5
    block = pv.read(str(out))
    rays = block["rays"]
    seg = whitted_records.concatenated()
    assert rays.n_cells == whitted_records.num_segments == len(seg["kind"])
    for name in ("kind", "depth", "flags", "instance_id", "sample"):
        np.testing.assert_array_equal(rays.cell_data[name], seg[name])
    np.testing.assert_allclose(rays.cell_data["contribution"], seg["contribution"])
    np.testing.assert_allclose(rays.cell_data["weight"], seg["weight"])
    lines = rays.lines.reshape(-1, 3)
    np.testing.assert_allclose(rays.points[lines[:, 1]], seg["origin"], atol=1e-6)
    np.testing.assert_allclose(rays.points[lines[:, 2]], seg["end"], atol=1e-6)
    hits = block["hits"]
    keep = hit_mask(seg["kind"], seg["flags"])
    assert hits.n_points == int(keep.sum()) > 0
    np.testing.assert_allclose(hits.point_data["normal"], seg["normal"][keep])
    assert len(block["scene"]) == len(scene.instances) + len(scene.shapes)
    assert block["camera"].n_cells > 0 and len(block["lights"]) == 2  # the dome is not drawn
    with pytest.raises(warp_rt.SettingsError, match="vtm"):
        save_vtm(str(tmp_path / "rays.vtk"), whitted_records, scene)


def test_scene_meshes_match_pxr_world_bounds(scene):
    from pxr import Gf, Usd, UsdGeom

    stage = Usd.Stage.Open(str(STAGE))
    cache = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_], useExtentsHint=False)
    meshes = dict(scene_meshes(scene)[0] + shape_meshes(scene))
    for path in ("/World/Shapes/GoldTorus", "/World/Shapes/Block", "/World/Shapes/Floor"):
        box = cache.ComputeWorldBound(stage.GetPrimAtPath(path)).ComputeAlignedRange()
        lo, hi = np.array(box.GetMin()), np.array(box.GetMax())
        b = np.array(meshes[path].bounds).reshape(3, 2)
        np.testing.assert_allclose(b[:, 0], lo, atol=1e-5, err_msg=path)
        np.testing.assert_allclose(b[:, 1], hi, atol=1e-5, err_msg=path)
    for path, centre, radius in (("/World/Shapes/Mirror", MIRROR_CENTER, MIRROR_RADIUS),
                                 ("/World/Shapes/Glass", GLASS_CENTER, GLASS_RADIUS)):
        dist = np.linalg.norm(meshes[path].points - centre, axis=1)
        np.testing.assert_allclose(dist, radius, rtol=1e-5)
    # the rect light's outline: its corners moved by the prim's own world transform (pxr)
    xf = UsdGeom.Xformable(stage.GetPrimAtPath(RECT_LIGHT[0])).ComputeLocalToWorldTransform(Usd.TimeCode.Default())
    w, h = 0.5 * RECT_LIGHT[1], 0.5 * RECT_LIGHT[2]
    corners = np.array([xf.Transform(Gf.Vec3d(x, y, 0.0)) for x, y in ((-w, -h), (w, -h), (w, h), (-w, h))])
    glyph = dict(light_glyphs(scene, 0.1)[0])[RECT_LIGHT[0]]
    for c in corners:
        assert np.min(np.linalg.norm(glyph.points - c, axis=1)) < 1e-5


def test_many_placements_merge_per_prototype_at_pxr_positions():
    """stages/instancing.usda: 400 PointInstancer placements, merged into one block per prototype."""
    from pxr import Usd, UsdGeom

    stage_path = STAGES / "instancing.usda"
    scene = warp_rt.load_stage(str(stage_path))
    meshes = dict(scene_meshes(scene)[0])
    stage = Usd.Stage.Open(str(stage_path))
    pi = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Instancer"))
    t = Usd.TimeCode.Default()
    xforms = np.array(pi.ComputeInstanceTransformsAtTime(t, t))  # [N, 4, 4] row-vector (pxr)
    proto_index = np.array(pi.GetProtoIndicesAttr().Get())
    assert len(xforms) > 256  # above MAX_PLACEMENT_BLOCKS
    for k, target in enumerate(pi.GetPrototypesRel().GetTargets()):
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(target))
        local = np.array(mesh.GetPointsAttr().Get(), np.float64)
        counts = np.array(mesh.GetFaceVertexCountsAttr().Get())
        homo = np.column_stack([local, np.ones(len(local))])
        world = np.concatenate([homo @ xforms[i] for i in np.nonzero(proto_index == k)[0]])[:, :3]
        block = meshes[f"{target} (merged placements)"]
        np.testing.assert_allclose(np.array(block.bounds).reshape(3, 2).T, [world.min(0), world.max(0)], atol=1e-4)
        assert block.n_cells == int(np.sum(counts - 2)) * int(np.count_nonzero(proto_index == k))


def test_triangle_cap_keeps_every_kth_triangle(scene):
    total = scene.num_instanced_triangles
    meshes, note = scene_meshes(scene, max_triangles=total // 4)
    shown = sum(m.n_cells for _, m in meshes)
    assert shown <= total // 4 + len(scene.instances) and shown >= total // 8
    assert note and "every 4th" in note
    assert scene_meshes(scene)[1] is None


def test_frustum_corners_lie_on_the_image_corner_rays(whitted_records):
    from warp_rt.core.camera_model import generate_rays

    model = whitted_records.camera
    w, h = whitted_records.width, whitted_records.height
    origins, dirs = generate_rays(model, np.array([0.0, w, w, 0.0]), np.array([0.0, 0.0, h, h]))
    frustum = frustum_polydata(whitted_records, depth=3.0)
    apex = frustum.points[0]
    np.testing.assert_allclose(apex, origins[0], atol=1e-9)
    corner_dirs = _unit(frustum.points[1:5] - apex)
    np.testing.assert_allclose(corner_dirs, dirs, atol=1e-9)
    depth_along_axis = (frustum.points[1:5] - apex) @ model.forward
    np.testing.assert_allclose(depth_along_axis, 3.0, rtol=1e-9)


def _cli(args, capsys):
    from warp_rt.cli import main

    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_end_to_end(scene, tmp_path, capsys):
    import pyvista as pv

    png, vtm = tmp_path / "rays.png", tmp_path / "rays.vtm"
    code, out, err = _cli(["rays", str(STAGE), "--pixel", "20", "15", "--pixel", "12", "17", "--integrator",
                           "whitted", "--width", "40", "--height", "30", "--seed", "3", "--screenshot", str(png),
                           "--save", str(vtm), "--window", "400", "300"], capsys)
    assert code == 0, err
    settings = warp_rt.RenderSettings(width=40, height=30, integrator="whitted", aovs=(), seed=3)
    reference = trace_pixels(scene, [(20, 15), (12, 17)], settings)
    assert summary_table(reference) in out
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line.split() and "," in line.split()[0]}
    assert set(rows) == {"20,15", "12,17"}
    for (x, y), rays in zip(reference.pixels, reference.rays):
        assert int(rows[f"{x},{y}"][4]) == len(rays["kind"])
    assert Image.open(png).size == (400, 300)
    assert pv.read(str(vtm))["rays"].n_cells == reference.num_segments


@pytest.mark.parametrize("args, message", [
    (["--pixel", "40", "3"], "--pixel 40 3: outside the 40x30 image"),
    (["--pixel", "-1", "3"], "--pixel -1 3: outside"),
    (["--pixel", "1", "x"], "--pixel"),
    ([], "no pixel"),
    (["--pixel", "1", "1", "--save", "out.vtk"], "--save out.vtk"),
    (["--pixel", "1", "1", "--screenshot", "out.jpg"], "--screenshot out.jpg"),
])
def test_cli_bad_input_is_one_line_and_exit_2(args, message, capsys):
    code, _, err = _cli(["rays", str(STAGE), "--width", "40", "--height", "30", *args], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err and err.startswith("warp-rt: error:")


def test_cli_missing_stage_exits_2(tmp_path, capsys):
    code, _, err = _cli(["rays", str(tmp_path / "nope.usda"), "--pixel", "1", "1"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "nope.usda" in err
