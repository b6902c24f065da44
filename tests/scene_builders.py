"""Hand-built host Scenes for tests (no USD), so kernels are tested apart from the importer."""

from __future__ import annotations

import numpy as np

from warp_rt.core.camera_model import look_at  # noqa: F401  (re-exported for the tests)
from warp_rt.core.scene import (
    AnalyticShapes,
    Camera,
    Instances,
    Light,
    LightKind,
    Material,
    MeshPrototype,
    Projection,
    Scene,
    ShapeKind,
    StageMetrics,
    WarningLog,
)


def translate(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def quad_prototype(size: float = 1.0, material: int = 0, path: str = "/Quad", double_sided=False) -> MeshPrototype:
    """A square in the z = 0 plane, normal +Z, from -size/2 to size/2."""
    h = 0.5 * size
    points = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], np.float32)
    tris = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    return MeshPrototype(path, points, tris, None, np.full(2, material, np.int32), double_sided)


def make_scene(
    prototypes=(),
    placements=(),  # (prototype index, 4x4 matrix)
    shapes=(),  # (ShapeKind, 4x4 matrix, params tuple, material index)
    materials=(Material(),),
    lights=(),
    cameras=(),
    labels=("",),
    semantic_of_object=None,
) -> Scene:
    n = len(placements)
    inst = Instances(
        np.array([p for p, _ in placements], np.int32).reshape(n),
        np.array([m for _, m in placements], np.float64).reshape(n, 4, 4),
        np.arange(1, n + 1, dtype=np.uint32),
        np.zeros(n, np.uint32) if semantic_of_object is None else np.array(semantic_of_object[:n], np.uint32),
    )
    s = len(shapes)
    sh = AnalyticShapes(
        np.array([int(k) for k, _, _, _ in shapes], np.int32).reshape(s),
        np.array([m for _, m, _, _ in shapes], np.float64).reshape(s, 4, 4),
        np.array([list(p) + [0.0] * (4 - len(p)) for _, _, p, _ in shapes], np.float32).reshape(s, 4),
        np.array([mat for _, _, _, mat in shapes], np.int32).reshape(s),
        np.zeros(s, bool),
        np.arange(n + 1, n + s + 1, dtype=np.uint32),
        np.zeros(s, np.uint32) if semantic_of_object is None else np.array(semantic_of_object[n:], np.uint32),
        tuple(f"/Shape{i}" for i in range(s)),
    )
    paths = {i + 1: (f"/Mesh{i}", -1) for i in range(n)}
    paths.update({n + i + 1: (f"/Shape{i}", -1) for i in range(s)})
    return Scene(
        source="<test>",
        time=0.0,
        metrics=StageMetrics(1.0, "Y"),
        materials=tuple(materials),
        prototypes=tuple(prototypes),
        instances=inst,
        shapes=sh,
        lights=tuple(lights),
        cameras=tuple(cameras),
        semantic_labels=tuple(labels),
        instance_paths=paths,
        warnings=WarningLog(),
    )


def camera(eye=(0, 0, 5), target=(0, 0, 0), focal=50.0, h_ap=20.955, v_ap=None, projection=Projection.PERSPECTIVE,
           clip=(0.01, 1000.0), path="/Camera") -> Camera:
    v_ap = h_ap if v_ap is None else v_ap
    return Camera(path, look_at(eye, target), projection, focal, h_ap, v_ap, 0.0, 0.0, clip)


def point_light(pos, intensity=(10.0, 10.0, 10.0), path="/Light") -> Light:
    return Light(path, LightKind.POINT, translate(*pos), tuple(intensity))


SPHERE = ShapeKind.SPHERE
CYLINDER = ShapeKind.CYLINDER
PLANE = ShapeKind.PLANE
