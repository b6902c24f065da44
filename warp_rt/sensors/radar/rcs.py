"""Monostatic radar cross section of what a stage holds, by SBR + PO under plane-wave incidence.

``monostatic_rcs(scene, direction, center, extent_m, spacing_m, wavelength_m)`` launches a square grid
of parallel ray tubes toward ``center`` along ``direction`` and sums their returns coherently:
sigma = |sum sqrt_rcs exp(-j 2 pi L / lambda)|^2 [m^2].  The closed forms it is tested against
(tests/sensors/radar/test_rcs.py): plate 4 pi A^2 / lambda^2, dihedral 8 pi a^2 b^2 / lambda^2,
triangular trihedral 4 pi a^4 / (3 lambda^2), sphere pi r^2.
"""

from __future__ import annotations

import numpy as np


def scene_tables(scene, time: float | None = None):
    """(permittivity [I], V [I, 3, 3], v0 [I, 3]) per instance id of ``scene`` (read from its stage)."""
    import os

    from ...usd.radar_sensor import RadarStage

    if not (isinstance(scene.source, str) and os.path.isfile(scene.source)):  # an in-memory scene: defaults
        size = max(scene.instance_paths) + 1 if scene.instance_paths else 1
        return np.zeros(size, np.float32), np.zeros((size, 3, 3), np.float32), np.zeros((size, 3), np.float32)
    st = RadarStage(scene.source)
    return (st.permittivity_table(scene.instance_paths, time), *st.velocity_tables(scene.instance_paths, time))


def monostatic_rcs(scene, direction, center, extent_m: float, spacing_m: float, wavelength_m: float,
                   max_bounces: int = 3, threads: int | None = None, scatterers: bool = False):
    """Monostatic RCS [m^2] seen from ``-direction`` (the incident wave travels along ``direction``).

    Args:
        scene: a warp_rt Scene (metres per unit 1 expected for lengths in metres; others are scaled).
        direction: [3] incident direction (world).  center: [3] a point of the target (world).
        extent_m: side of the square tube grid [m], covering the target.  spacing_m: tube width [m].
        wavelength_m: [m].  max_bounces: specular bounces per tube.
        scatterers: also return the :class:`~warp_rt.sensors.radar.sbr.Scatterers`.
    """
    from ...rendering.device import init_warp
    from ...rendering.device_scene import device_scene_for
    from .sbr import SbrFeatures, plane_wave_tubes, trace_tubes

    init_warp()
    mpu = float(scene.metrics.meters_per_unit) or 1.0
    origins, dirs, corner_o, corner_d = plane_wave_tubes(direction, center, extent_m / mpu, spacing_m / mpu)
    perm, vm, vo = scene_tables(scene)
    sc = trace_tubes(device_scene_for(scene, "cpu"), origins, dirs, corner_o, corner_d, True, np.zeros(3),
                     np.zeros(3), max_bounces, 4.0 * extent_m / mpu, mpu, wavelength_m, perm, vm * 0.0, vo * 0.0,
                     SbrFeatures(), threads=threads)
    sigma = abs(sc.complex_rcs(wavelength_m)) ** 2
    return (sigma, sc) if scatterers else sigma
