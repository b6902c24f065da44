"""Ray recording: the segments the integrators trace for chosen pixels, for debugging in 3D.

Recording is a Feature (``Features.record``): its code is compiled only when asked
for, so renders without it pay nothing.  The kernels call ``record_segment`` at the
exact places they trace rays, with the same random numbers and decisions, so the
record is the render's own light paths.

Each recorded pixel owns a slot of ``max_segments`` rows; ``count[slot]`` keeps
counting past the end so truncation can be reported.
"""

from __future__ import annotations

import warp as wp

#: Segment kinds (the legend of the 3D view).
SEG_CAMERA = wp.constant(0)
SEG_SHADOW = wp.constant(1)  # whitted shadow ray toward a light sample
SEG_REFLECTION = wp.constant(2)  # mirror reflection (also a dielectric's Fresnel reflection)
SEG_REFRACTION = wp.constant(3)
SEG_GLOSSY = wp.constant(4)  # GGX-sampled reflection
SEG_DIFFUSE = wp.constant(5)  # path: a bounce sampled from the diffuse lobe
SEG_LIGHT_SAMPLE = wp.constant(6)  # path: next-event estimation shadow ray

SEGMENT_KINDS = ("camera", "shadow", "reflection", "refraction", "glossy", "diffuse", "light_sample")

#: Segment flags.
FLAG_BLOCKED = wp.constant(1)  # a shadow / light-sample ray that something occluded
FLAG_MISS = wp.constant(2)  # a ray that left the scene (end = origin + MISS_LENGTH * direction)

#: Drawn length of rays that hit nothing, in units of the scene's bounding radius (set by the host).
MISS_LENGTH_SCALE = 1.5


@wp.struct
class RayRecord:
    slot_of_pixel: wp.array(dtype=int)  # [H * W] slot index, -1 = not recorded
    count: wp.array(dtype=int)  # [S] segments written (may exceed max_segments: truncated)
    origin: wp.array(dtype=wp.vec3)  # [S * max_segments]
    end: wp.array(dtype=wp.vec3)
    kind: wp.array(dtype=int)
    instance_id: wp.array(dtype=wp.uint32)  # what the segment hit (0: nothing / not tested)
    normal: wp.array(dtype=wp.vec3)  # shading normal at the end point (zero on a miss)
    weight: wp.array(dtype=wp.vec3)  # the ray's weight (whitted) or path throughput (path)
    contribution: wp.array(dtype=wp.vec3)  # radiance this segment's event added to the sample
    depth: wp.array(dtype=int)  # path segments from the camera (camera ray = 1)
    sample: wp.array(dtype=int)  # sample index within the pixel
    flags: wp.array(dtype=int)  # FLAG_BLOCKED | FLAG_MISS
    max_segments: int
    miss_length: float  # length drawn for rays that hit nothing [scene units]


@wp.func
def record_segment(
    rec: RayRecord,
    pixel: int,
    origin: wp.vec3,
    end: wp.vec3,
    kind: int,
    instance_id: wp.uint32,
    normal: wp.vec3,
    weight: wp.vec3,
    contribution: wp.vec3,
    depth: int,
    sample: int,
    flags: int,
) -> int:
    """Append one segment for ``pixel`` if it is recorded; returns its row (or -1)."""
    slot = rec.slot_of_pixel[pixel]
    if slot < 0:
        return -1
    k = rec.count[slot]
    rec.count[slot] = k + 1
    if k >= rec.max_segments:
        return -1
    row = slot * rec.max_segments + k
    rec.origin[row] = origin
    rec.end[row] = end
    rec.kind[row] = kind
    rec.instance_id[row] = instance_id
    rec.normal[row] = normal
    rec.weight[row] = weight
    rec.contribution[row] = contribution
    rec.depth[row] = depth
    rec.sample[row] = sample
    rec.flags[row] = flags
    return row


@wp.func
def record_add_contribution(rec: RayRecord, row: int, c: wp.vec3):
    """Add radiance to an already recorded segment (events found after it was written)."""
    if row >= 0:
        rec.contribution[row] = rec.contribution[row] + c
