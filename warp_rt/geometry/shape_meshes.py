"""Triangle meshes for the implicit shapes that are not intersected analytically.

All shapes are built in their canonical frame (axis = +Z, centred on the origin)
and are closed, outward-facing and counter-clockwise (right-handed).  The caller
rotates them onto the USD ``axis`` (see ``geometry.axis_rotation``).

* Cube: exact, 8 points and 12 triangles, faceted (no shading normals).
* Cone: apex at z = +height/2, base disc at z = -height/2; ``ROUND_SEGMENTS``
  around the axis; smooth normals on the side, flat on the base.
* Capsule: a cylinder of ``height`` between two hemispheres of ``radius``;
  ``ROUND_SEGMENTS`` around, ``CAPSULE_CAP_RINGS`` latitude steps per hemisphere;
  exact unit normals of the smooth surface at every corner.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Segments around the axis of cones and capsules.  A chord of a circle of radius
#: r cut into 48 segments deviates from the circle by r * (1 - cos(pi / 48)) =
#: 0.21 % of r; shading uses the smooth normals, so only silhouettes show it.
ROUND_SEGMENTS = 48

#: Latitude steps from the equator to the pole of each capsule hemisphere
#: (7.5 degrees each; sagitta 0.21 % of r like the segments around).
CAPSULE_CAP_RINGS = 12


@dataclass(frozen=True)
class TriMesh:
    """A small triangle mesh in the shape's canonical frame.

    Attributes:
        points: [V, 3] float64 positions.
        triangles: [T, 3] int64 indices, CCW seen from outside.
        corner_normals: [T, 3, 3] float64 unit shading normals, or None (faceted).
    """

    points: np.ndarray
    triangles: np.ndarray
    corner_normals: np.ndarray | None


def cube(size: float) -> TriMesh:
    """Axis-aligned cube of edge ``size`` centred on the origin: 12 triangles, faceted."""
    h = 0.5 * size
    corners = np.array([[x, y, z] for z in (-h, h) for y in (-h, h) for x in (-h, h)], dtype=np.float64)
    # Corner index = x + 2y + 4z (bits); each face listed CCW seen from outside.
    quads = np.array(
        [
            [0, 2, 3, 1],  # -Z
            [4, 5, 7, 6],  # +Z
            [0, 1, 5, 4],  # -Y
            [2, 6, 7, 3],  # +Y
            [0, 4, 6, 2],  # -X
            [1, 3, 7, 5],  # +X
        ],
        dtype=np.int64,
    )
    tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    return TriMesh(corners, tris, None)


@dataclass(frozen=True)
class _Ring:
    """One profile ring of a surface of revolution: radius rho at height z, normal (n_rho, n_z)."""

    rho: float
    z: float
    n_rho: float
    n_z: float


def _revolve(profile: list[_Ring], segments: int) -> TriMesh:
    """Sweep a profile (listed from the bottom pole up, outside on the right) around +Z.

    Rings with rho == 0 become single pole points (triangle fans); consecutive rings
    at the same place (a crease such as a cone's base rim) produce no triangles,
    only a change of shading normal.
    """
    theta = 2.0 * np.pi * np.arange(segments) / segments
    mid = theta + np.pi / segments
    points, first = [], []
    for r, ring in enumerate(profile):
        if r and (ring.rho, ring.z) == (profile[r - 1].rho, profile[r - 1].z):
            first.append(first[-1])  # crease: share the previous ring's points
            continue
        first.append(len(points))
        if ring.rho == 0.0:
            points.append((0.0, 0.0, ring.z))
        else:
            points.extend((ring.rho * np.cos(t), ring.rho * np.sin(t), ring.z) for t in theta)
    tris, normals = [], []

    def vertex(r: int, i: int) -> int:
        return first[r] if profile[r].rho == 0.0 else first[r] + i % segments

    def normal(r: int, angle: float) -> tuple[float, float, float]:
        ring = profile[r]
        return (ring.n_rho * np.cos(angle), ring.n_rho * np.sin(angle), ring.n_z)

    for a in range(len(profile) - 1):
        b = a + 1
        if (profile[a].rho, profile[a].z) == (profile[b].rho, profile[b].z):
            continue  # crease: same place, new normal
        for i in range(segments):
            t0, t1, tm = theta[i], theta[i] + 2.0 * np.pi / segments, mid[i]
            ta0 = tm if profile[a].rho == 0.0 else t0
            tb0 = tm if profile[b].rho == 0.0 else t0
            ta1 = tm if profile[a].rho == 0.0 else t1
            tb1 = tm if profile[b].rho == 0.0 else t1
            quad = [(a, i, ta0), (a, i + 1, ta1), (b, i + 1, tb1), (b, i, tb0)]
            for tri in ([quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]):
                idx = [vertex(r, j) for r, j, _ in tri]
                if len(set(idx)) < 3:
                    continue  # collapsed at a pole
                tris.append(idx)
                normals.append([normal(r, ang) for r, _, ang in tri])
    return TriMesh(
        np.asarray(points, np.float64).reshape(-1, 3),
        np.asarray(tris, np.int64).reshape(-1, 3),
        np.asarray(normals, np.float64).reshape(-1, 3, 3),
    )


def cone(radius: float, height: float, segments: int = ROUND_SEGMENTS) -> TriMesh:
    """Cone along +Z: apex at +height/2, base disc (capped) of ``radius`` at -height/2."""
    h2 = 0.5 * height
    slant = np.hypot(radius, height)
    n_rho, n_z = (height / slant, radius / slant) if slant > 0.0 else (0.0, 1.0)
    profile = [
        _Ring(0.0, -h2, 0.0, -1.0),  # base centre
        _Ring(radius, -h2, 0.0, -1.0),  # base rim, cap normal
        _Ring(radius, -h2, n_rho, n_z),  # base rim, side normal
        _Ring(0.0, h2, n_rho, n_z),  # apex
    ]
    return _revolve(profile, segments)


def capsule(
    radius: float, height: float, segments: int = ROUND_SEGMENTS, cap_rings: int = CAPSULE_CAP_RINGS
) -> TriMesh:
    """Capsule along +Z: a cylinder of ``height`` capped by hemispheres of ``radius``."""
    h2 = 0.5 * height
    profile = []
    for k in range(cap_rings + 1):  # bottom pole to equator
        phi = -0.5 * np.pi + 0.5 * np.pi * k / cap_rings
        rho = 0.0 if k == 0 else radius * np.cos(phi)
        profile.append(_Ring(rho, -h2 + radius * np.sin(phi), np.cos(phi), np.sin(phi)))
    for k in range(cap_rings + 1):  # equator to top pole
        phi = 0.5 * np.pi * k / cap_rings
        rho = 0.0 if k == cap_rings else radius * np.cos(phi)
        profile.append(_Ring(rho, h2 + radius * np.sin(phi), np.cos(phi), np.sin(phi)))
    return _revolve(profile, segments)
