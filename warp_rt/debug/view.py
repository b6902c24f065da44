"""The 3D ray view: recorded rays with the scene, in a pyvista window, a notebook or a PNG.

Drawn: scene meshes and analytic shapes (semi-transparent, in their material's
diffuse colour), lights (markers, outlines, arrows), the render camera's frustum
(grey), the rays coloured by kind (``KIND_COLORS``; blocked shadow / light-sample
rays darker and thinner), surface hits (white points) with their shading normals
(light grey arrows), a legend and each recorded pixel's rendered value.
"""

from __future__ import annotations

import os
import sys

import numpy as np

from ..core.errors import SettingsError
from ..core.scene import Scene
from .trace import FLAG_BLOCKED, FLAG_MISS, SEGMENT_KINDS, RayRecords
from .vtk_io import (
    BLOCKED_SHADE,
    GLYPH_SCALE,
    KIND_COLORS,
    MAX_TRIANGLES_SHOWN,
    frustum_polydata,
    hits_polydata,
    light_glyphs,
    rays_polydata,
    scene_depth,
    scene_meshes,
    shape_meshes,
)

#: Background of the view (dark, so the ray colours stand out) and other fixed colours (0..1 RGB).
BACKGROUND = (0.12, 0.12, 0.14)
LIGHT_COLOR = (1.0, 0.95, 0.6)
FRUSTUM_COLOR = (0.75, 0.75, 0.75)
HIT_COLOR = (1.0, 1.0, 1.0)
NORMAL_COLOR = (0.85, 0.85, 0.85)
#: Opacity of scene surfaces (rays behind and inside them stay visible).
MESH_OPACITY = 0.3
#: Line widths [pixels]: traced rays, blocked light rays, frustum and outlines.
RAY_WIDTH = 3.0
BLOCKED_WIDTH = 1.5
OUTLINE_WIDTH = 2.0
#: Hit point size [pixels] and normal arrow length (fraction of the framed region's diagonal).
HIT_POINT_SIZE = 7.0
NORMAL_LENGTH = 0.04
#: Direction the view looks from, in the render camera's frame (right, up, back): from
#: the right of and above the camera, so that camera rays are seen from the side.
VIEW_FROM = (1.0, 0.8, 0.6)
#: Margin around the framed region, as a fraction of its diagonal.
FRAME_PAD = 0.05
#: Rays drawn this close to the miss length (relative) count as endless when framing.
FRAME_ENDLESS_TOL = 1.0e-3
#: Pixels listed in the value text at most (the rest are summarised).
MAX_PIXELS_LISTED = 12


def has_display() -> bool:
    """Whether an on-screen window can open (Linux needs DISPLAY or WAYLAND_DISPLAY)."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def check_png_path(path: str) -> None:
    """SettingsError unless ``path`` ends in .png in an existing folder."""
    folder = os.path.dirname(os.path.abspath(path))
    if not path.lower().endswith(".png"):
        raise SettingsError(f"--screenshot {path}: the file must end in .png")
    if not os.path.isdir(folder):
        raise SettingsError(f"--screenshot {path}: folder {folder} does not exist")


def _quiet_headless_vtk() -> None:
    """Headless VTK first tries X (and warns) before it falls back to EGL; keep stderr clean."""
    import vtk

    vtk.vtkLogger.SetStderrVerbosity(vtk.vtkLogger.VERBOSITY_ERROR)


def _framed_bounds(records: RayRecords, scene: Scene) -> np.ndarray:
    """[6] (xmin, xmax, ymin, ymax, zmin, zmax) to frame: camera, surface hits and light ends.

    Rays that leave the scene, and light rays toward the environment or a distant light,
    are drawn long (to show their direction) and are left out, as is a huge ground plane
    when the rays stay near the objects.
    """
    from ..rendering.record.device import MISS_LENGTH_SCALE

    endless = (1.0 - FRAME_ENDLESS_TOL) * MISS_LENGTH_SCALE * records.scene_radius
    pts = [records.camera.position[None, :]]
    for r in records.rays:
        length = np.linalg.norm(r["end"].astype(np.float64) - r["origin"], axis=-1)
        finite = ((r["flags"] & FLAG_MISS) == 0) & (length < endless)  # light rays toward a dome or sun: endless
        pts.append(r["origin"].astype(np.float64))
        pts.append(r["end"][finite].astype(np.float64))
    pts = np.concatenate(pts)
    if len(pts) < 2:
        lo, hi = scene.bounds()
        pts = np.vstack([pts, lo, hi])
    lo, hi = pts.min(0), pts.max(0)
    pad = FRAME_PAD * max(float(np.linalg.norm(hi - lo)), np.finfo(np.float32).eps)
    lo, hi = lo - pad, hi + pad
    return np.array([lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]])


def _value_text(records: RayRecords) -> str:
    s = records.settings
    lines = [f"{s.integrator.value}, {s.spp} spp, {records.width}x{records.height}, seed {s.seed}"]
    for (x, y), r, v in list(zip(records.pixels, records.rays, records.values))[:MAX_PIXELS_LISTED]:
        trunc = " (truncated)" if r["truncated"] else ""
        lines.append(f"pixel ({x}, {y}): RGB {v[0]:.4g} {v[1]:.4g} {v[2]:.4g}, {len(r['kind'])} segments{trunc}")
    if len(records.pixels) > MAX_PIXELS_LISTED:
        lines.append(f"... and {len(records.pixels) - MAX_PIXELS_LISTED} more pixels")
    return "\n".join(lines)


def _legend_entries(records: RayRecords) -> list[list]:
    seg = records.concatenated()
    present = {int(k) for k in np.unique(seg["kind"])}
    entries = [[name, tuple(c / 255.0 for c in KIND_COLORS[name])] for k, name in enumerate(SEGMENT_KINDS)
               if k in present]
    if np.any(seg["flags"] & FLAG_BLOCKED):
        entries.append(["blocked (darker)", tuple(BLOCKED_SHADE * c / 255.0 for c in KIND_COLORS["shadow"])])
    return entries


def _set_view(plotter, records: RayRecords, bounds: np.ndarray) -> None:
    c2w = np.asarray(records.camera.camera_to_world, np.float64)
    right, up, back = c2w[:3, 0], c2w[:3, 1], c2w[:3, 2]
    offset = VIEW_FROM[0] * right + VIEW_FROM[1] * up + VIEW_FROM[2] * back
    centre = 0.5 * (bounds[0::2] + bounds[1::2])
    plotter.camera.focal_point = tuple(centre)
    plotter.camera.position = tuple(centre + offset)
    plotter.camera.up = tuple(up)
    plotter.reset_camera(bounds=bounds)


def build_plotter(
    records: RayRecords,
    scene: Scene,
    off_screen: bool,
    window_size: tuple[int, int] = (1024, 768),
    legend: bool = True,
    text: bool = True,
    max_triangles: int = MAX_TRIANGLES_SHOWN,
):
    """A pyvista Plotter with the scene and the recorded rays (not yet shown)."""
    import pyvista as pv

    plotter = pv.Plotter(off_screen=off_screen, window_size=list(window_size))
    plotter.set_background(BACKGROUND)
    bounds = _framed_bounds(records, scene)
    size = float(np.linalg.norm(bounds[1::2] - bounds[0::2]))
    meshes, note = scene_meshes(scene, max_triangles)
    for name, poly in meshes + shape_meshes(scene):
        plotter.add_mesh(poly, scalars="rgb", rgb=True, opacity=MESH_OPACITY, show_scalar_bar=False, name=name)
    glyphs, light_notes = light_glyphs(scene, GLYPH_SCALE * size)
    for name, poly in glyphs:
        plotter.add_mesh(poly, color=LIGHT_COLOR, line_width=OUTLINE_WIDTH, lighting=False, name=f"light {name}")
    plotter.add_mesh(frustum_polydata(records, scene_depth(records, scene)), color=FRUSTUM_COLOR,
                     line_width=OUTLINE_WIDTH, lighting=False, name="camera frustum")
    rays = rays_polydata(records)
    if rays.n_cells:
        blocked = (rays.cell_data["flags"] & FLAG_BLOCKED) != 0
        for mask, width, label in ((~blocked, RAY_WIDTH, "rays"), (blocked, BLOCKED_WIDTH, "blocked rays")):
            if mask.any():
                part = rays.extract_cells(np.nonzero(mask)[0])
                plotter.add_mesh(part, scalars="rgb", rgb=True, line_width=width, lighting=False,
                                 show_scalar_bar=False, name=label)
    hits = hits_polydata(records)
    if hits.n_points:
        plotter.add_mesh(hits, color=HIT_COLOR, point_size=HIT_POINT_SIZE, render_points_as_spheres=True,
                         lighting=False, name="hits")
        arrows = hits.glyph(orient="normal", scale=False, factor=NORMAL_LENGTH * size, geom=pv.Arrow())
        plotter.add_mesh(arrows, color=NORMAL_COLOR, name="normals")
    if legend:
        entries = _legend_entries(records)
        if entries:
            plotter.add_legend(labels=entries, bcolor=(0.2, 0.2, 0.2), face="rectangle", size=(0.22, 0.04 *
                                                                                               len(entries)))
    if text:
        plotter.add_text(_value_text(records), position="upper_left", font_size=9, color="white", name="values")
        notes = ([note] if note else []) + light_notes
        if notes:
            plotter.add_text("\n".join(notes), position="lower_left", font_size=8, color="white", name="notes")
    # MSAA (pyvista's default) with depth peeling gives a blank image with headless EGL, and headless
    # FXAA falls back to SSAA, which thins the lines: no anti-aliasing (exact kind colours on the rays).
    plotter.disable_anti_aliasing()
    plotter.enable_depth_peeling()
    _set_view(plotter, records, bounds)
    return plotter


def show(
    records: RayRecords,
    scene: Scene,
    screenshot: str | None = None,
    off_screen: bool | None = None,
    window_size: tuple[int, int] = (1024, 768),
    legend: bool = True,
    text: bool = True,
    max_triangles: int = MAX_TRIANGLES_SHOWN,
):
    """Draw the recorded rays with the scene.

    Opens an interactive window when a display exists and no ``screenshot`` is asked
    for; otherwise renders off screen (to ``screenshot`` when given).  In a notebook,
    the returned plotter can be shown again (``plotter.show()``).

    Args:
        records: from :func:`warp_rt.debug.trace_pixels`.
        scene: the scene the records were traced in.
        screenshot: PNG path to write (renders off screen).
        off_screen: force off-screen (True) or on-screen (False); None: off screen
            without a display or with ``screenshot``.
        window_size: (width, height) of the view [pixels].
        legend, text: draw the kind legend / the pixel values.
        max_triangles: scene mesh triangles drawn at most.

    Returns:
        The pyvista Plotter (closed after an interactive window was shown).

    Raises:
        SettingsError: ``screenshot`` is not a .png path in an existing folder, or a bad window size.
    """
    if screenshot is not None:
        check_png_path(screenshot)
    if len(window_size) != 2 or min(int(v) for v in window_size) <= 0:
        raise SettingsError(f"--window must be two positive integers, got {tuple(window_size)!r}")
    if off_screen is None:
        off_screen = screenshot is not None or not has_display()
    if off_screen and not has_display():
        _quiet_headless_vtk()
    plotter = build_plotter(records, scene, off_screen, window_size, legend, text, max_triangles)
    if screenshot is not None:
        plotter.screenshot(screenshot)
    elif not off_screen:
        plotter.show(title="warp-rt rays")
    return plotter
