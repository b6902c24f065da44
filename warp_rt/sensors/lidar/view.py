"""A pyvista view of a lidar cloud with the scene: points coloured by intensity, ring or label.

Works off screen (``screenshot=``) without a display, as ``warp-rt rays`` does.
"""

from __future__ import annotations

import numpy as np

from ...core.errors import SettingsError

COLOR_BY = ("intensity", "ring", "label", "range")
BACKGROUND = (0.12, 0.12, 0.14)
MESH_OPACITY = 0.25
POINT_SIZE = 3.0


def cloud_plotter(scene, result, color_by: str = "intensity", off_screen: bool = True,
                  window_size: tuple[int, int] = (1024, 768), max_triangles: int = 200_000):
    """A pyvista Plotter with the scene's surfaces (semi-transparent) and the scan's points.

    ``color_by``: ``intensity`` (log of the raw intensity), ``ring``, ``label`` (semantic id, else
    instance id) or ``range``.
    """
    import pyvista as pv

    from ...debug.vtk_io import scene_meshes, shape_meshes

    if color_by not in COLOR_BY:
        raise SettingsError(f"--color {color_by}: expected one of {', '.join(COLOR_BY)}")
    pts = result.points
    plotter = pv.Plotter(off_screen=off_screen, window_size=list(window_size))
    plotter.set_background(BACKGROUND)
    meshes, _ = scene_meshes(scene, max_triangles)
    for entry in list(meshes) + list(shape_meshes(scene)):
        mesh = entry[1]
        plotter.add_mesh(mesh, color=(0.8, 0.8, 0.8), opacity=MESH_OPACITY)
    if len(pts):
        cloud = pv.PolyData(np.asarray(result.world_xyz, np.float64))
        if color_by == "intensity":
            values = np.log10(np.maximum(pts["intensity"].astype(np.float64), 1e-12))
            label = "log10 intensity"
        elif color_by == "ring":
            values, label = pts["ring"].astype(np.float64), "ring"
        elif color_by == "label":
            sem = pts["semantic_id"]
            values = np.where(sem > 0, sem, pts["instance_id"]).astype(np.float64)
            label = "semantic / instance id"
        else:
            values = np.sqrt(pts["x"].astype(np.float64) ** 2 + pts["y"] ** 2 + pts["z"] ** 2)
            label = "range [m]"
        cloud[label] = values
        plotter.add_mesh(cloud, scalars=label, point_size=POINT_SIZE, render_points_as_spheres=False,
                         cmap="turbo" if color_by != "label" else "tab20")
    plotter.camera_position = "iso"
    if len(pts):
        plotter.reset_camera(bounds=cloud.bounds)  # frame the cloud, not the whole (maybe huge) ground
    return plotter


def show_cloud(scene, result, screenshot: str | None = None, color_by: str = "intensity",
               window_size: tuple[int, int] = (1024, 768)):
    """Show the cloud (interactive with a display and no screenshot), or render it to ``screenshot``."""
    from ...debug.view import _quiet_headless_vtk, has_display

    off = screenshot is not None or not has_display()
    if off and not has_display():
        _quiet_headless_vtk()
    plotter = cloud_plotter(scene, result, color_by, off, window_size)
    if screenshot is not None:
        from ...output.atomic import atomic_write

        with atomic_write(screenshot) as tmp:
            plotter.screenshot(tmp + ".png")
            import os

            os.replace(tmp + ".png", tmp)
    elif not off:
        plotter.show(title="warp-rt lidar")
    plotter.close()
    return plotter
