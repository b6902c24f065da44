"""Device side of a live scene: one object table and top-level BVH per environment over shared prototypes.

Each env is a ``SceneData`` of its own whose ``geom`` points at its own object rows
(``obj_world_to_object``, ``obj_object_to_world``) and its own ``wp.Bvh``, while every other array handle
(prototype meshes, triangle tables, materials, textures, lights, motion) is env 0's: N envs cost N small
tables and N top-level BVHs, never N copies of a mesh.  An update writes the moved rows and the padded
world boxes (upload.bounds.pad_object_bounds, as a batch build computes them), then ``wp.Bvh.refit``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from ..core.scene import Scene, shape_local_bounds, transform_bounds
from ..rendering.device_scene import DeviceScene
from ..rendering.accel.bounds import pad_object_bounds
from ..rendering.accel.upload import scene_box


def copy_struct(s):
    """A new Warp struct instance holding the same field values (array handles shared, not copied)."""
    out = type(s)()
    for name in s._cls.vars:
        setattr(out, name, getattr(s, name))
    return out


@wp.kernel(enable_backward=False)
def _scatter_rows(rows: wp.array(dtype=int), o2w: wp.array(dtype=wp.mat44), w2o: wp.array(dtype=wp.mat44),
                  dst_o2w: wp.array(dtype=wp.mat44), dst_w2o: wp.array(dtype=wp.mat44)):
    i = wp.tid()
    dst_o2w[rows[i]] = o2w[i]
    dst_w2o[rows[i]] = w2o[i]


class ObjectLayout:
    """Which object row (the device table) each instance and shape row of a Scene is (upload.geometry's order:
    drawn mesh placements, then the analytic shapes not cut out), and each row's local box."""

    def __init__(self, uploaded: Scene):
        inst, shapes = uploaded.instances, uploaded.shapes
        drawn = np.array([len(uploaded.prototypes[int(p)].triangles) > 0 for p in inst.prototype], bool)
        self.inst_rows = np.nonzero(drawn)[0]
        self.n_mesh = len(self.inst_rows)
        self.n_shape = len(shapes)
        self.obj_of_inst = np.full(len(inst), -1, np.int64)
        self.obj_of_inst[self.inst_rows] = np.arange(self.n_mesh)
        lo, hi = [], []
        for row in self.inst_rows:
            p = uploaded.prototypes[int(inst.prototype[row])].points
            lo.append(p.min(0))
            hi.append(p.max(0))
        for i in range(len(shapes)):
            a, b = shape_local_bounds(int(shapes.kind[i]), shapes.params[i])
            lo.append(a)
            hi.append(b)
        self.local_lo = np.array(lo, np.float64).reshape(-1, 3)
        self.local_hi = np.array(hi, np.float64).reshape(-1, 3)

    @property
    def num_objects(self) -> int:
        return self.n_mesh + self.n_shape


class EnvTables:
    """One environment's object table and top-level BVH (env 0 uses the base DeviceScene's arrays)."""

    def __init__(self, base: DeviceScene, layout: ObjectLayout, o2w: np.ndarray, raw_lo: np.ndarray,
                 raw_hi: np.ndarray, own: bool):
        self.device = base.device
        self.layout = layout
        self.o2w = o2w  # [O, 4, 4] float64 column convention, the object rows' matrices
        self.raw_lo = raw_lo  # [O, 3] float64 unpadded world boxes
        self.raw_hi = raw_hi
        geom = copy_struct(base.data.geom)
        if own:
            geom.obj_object_to_world = wp.clone(base.data.geom.obj_object_to_world)
            geom.obj_world_to_object = wp.clone(base.data.geom.obj_world_to_object)
            self.bvh = wp.Bvh(wp.clone(base.bvh.lowers), wp.clone(base.bvh.uppers))
            geom.bvh = self.bvh.id
        else:
            self.bvh = base.bvh
        self.geom = geom
        data = copy_struct(base.data)
        data.geom = geom
        self.dirty = False
        self.light_keep: list = []  # arrays of a rebuilt light table (LiveScene._rebuild_lights)
        self.keep = [geom.obj_object_to_world, geom.obj_world_to_object, self.bvh]
        self.dev = DeviceScene(data, base.device, base.meshes, self.bvh, base.keep + self.keep,
                               base.num_objects, base.memory_bytes, base.texture_bytes, base.camera_keys)

    def write(self, obj_rows: np.ndarray, mats: np.ndarray, inverses: np.ndarray | None = None) -> None:
        """Object rows ``obj_rows`` take the column-convention float64 matrices ``mats`` [n, 4, 4]: their rows
        (float32, inverse from float64 as a batch upload computes it; ``inverses``: ``np.linalg.inv(mats)``
        already computed by the caller) and raw world boxes; ``refit`` follows."""
        if len(obj_rows) == 0:
            return
        self.o2w[obj_rows] = mats
        w2o = np.linalg.inv(mats) if inverses is None else inverses
        o2w32 = mats.astype(np.float32)
        w2o32 = w2o.astype(np.float32)
        geom = self.geom
        if self.device == "cpu":  # the table is host memory: write the rows in place
            geom.obj_object_to_world.numpy()[obj_rows] = o2w32
            geom.obj_world_to_object.numpy()[obj_rows] = w2o32
        else:
            wp.launch(_scatter_rows, dim=len(obj_rows), device=self.device,
                      inputs=[wp.array(obj_rows.astype(np.int32), dtype=int, device=self.device),
                              wp.array(o2w32, dtype=wp.mat44, device=self.device),
                              wp.array(w2o32, dtype=wp.mat44, device=self.device),
                              geom.obj_object_to_world, geom.obj_world_to_object])
        lay = self.layout
        for r, m in zip(obj_rows, mats):
            self.raw_lo[r], self.raw_hi[r] = transform_bounds(lay.local_lo[r], lay.local_hi[r], m)
        self.dirty = True

    def refit(self) -> None:
        """After writes: every padded box and the scene box (as a batch upload pads them), one ``wp.Bvh.refit``.
        Called once before a sensor reads the env, however many prims moved since."""
        if not self.dirty:
            return
        lo, hi, s_lo, s_hi, size = pad_object_bounds(self.raw_lo, self.raw_hi)
        self.bvh.lowers.assign(wp.array(lo, dtype=wp.vec3, device=self.device))
        self.bvh.uppers.assign(wp.array(hi, dtype=wp.vec3, device=self.device))
        self.bvh.refit()
        self.geom.box = scene_box(s_lo, s_hi, size)
        self.dev.data.geom = self.geom
        self.dirty = False


def env_scene(scene: Scene, inst_o2w: np.ndarray, shape_o2w: np.ndarray, lights: tuple, cameras: tuple) -> Scene:
    """The host Scene of one env's current pose (a cheap dataclass copy: new matrices, shared meshes)."""
    return scene.replace(instances=dataclasses.replace(scene.instances, object_to_world=inst_o2w),
                         shapes=dataclasses.replace(scene.shapes, object_to_world=shape_o2w),
                         lights=lights, cameras=cameras)
