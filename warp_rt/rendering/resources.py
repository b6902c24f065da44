"""Memory a render needs, estimated before anything is allocated, and the memory there is.

A render that cannot fit is refused with one line naming the size and what is
available (``ResourceError``, exit code 2 on the command line) instead of failing
inside Warp's allocator (a traceback, or the kernel's OOM killer).  The estimate is
deliberately simple and on the generous side; its parts:

* image buffers: the device film (beauty [H, W] vec4 plus each AOV's [H, W] buffer)
  and the host copies made while resolving it into a Film (one Film-sized copy, one
  transient copy of the beauty sums: every integrator accumulates samples in passes;
  the pass snapshot for ``--keep-partial``).  The shell always keeps the squared-luminance
  sums (``film.variance``), asked for as an AOV or not.  With ``--tile N`` only one band of N rows is resident.
* the device scene (built once per Scene and device, so counted only when it is not
  built yet): per triangle the padded BVH corners, the BVH nodes and the shading
  data; per instance and analytic shape its transforms and BVH leaf; textures with
  their mip chain; light and emitter tables.
* ray records of ``warp-rt rays``: the pixel-slot table and the segment arrays.

On ``cpu`` everything counts against the host's available memory (``MemAvailable``
of /proc/meminfo, bounded by the cgroup's limit); on ``cuda`` the device parts count
against the device's free memory and the host copies against the host.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from ..core.errors import ResourceError, SettingsError

GIB = float(1 << 30)

#: Device bytes of one beauty pixel: wp.vec4 of float32.
BEAUTY_BYTES = 16
#: Device bytes per pixel of each AOV buffer (see warp_rt.rendering.film.device).
AOV_BYTES = {
    "distance_to_image_plane": 4, "distance_to_camera": 4, "normals": 12, "albedo": 12, "position": 12,
    "instance_id": 4, "semantic_id": 4, "variance": 4, "occlusion": 4,
}
#: Device bytes per triangle: padded build and exact corners (2 x 36), the index buffer (12),
#: wp.Mesh's BVH (2 nodes of 32 bytes per leaf, plus its item lists, ~80), corner normals (36),
#: corner uvs (24) and the material index (4), rounded up.
TRIANGLE_BYTES = 256
#: Device bytes per vertex (the source points uploaded before padding).
VERTEX_BYTES = 12
#: Device bytes per instance or analytic shape: transforms, inverse, bounds, top-level BVH node.
INSTANCE_BYTES = 320
#: Device bytes per light table row (LightData, with its texture and shaping fields).
LIGHT_BYTES = 256
#: A mip chain adds at most a third to a texture's base level.
MIP_FACTOR = 4.0 / 3.0
#: Device bytes per recorded segment of warp_rt.rendering.record.device (8 fields of vec3/int).
SEGMENT_BYTES = 4 * 12 + 4 * 4 + 4 * 4


@dataclass(frozen=True)
class MemoryEstimate:
    """Bytes a render needs, by part and by where it lives.

    Attributes:
        image_device: film buffers on the render device [bytes].
        image_host: host copies made while resolving and returning the Film [bytes].
        scene_device: the device scene (0 when it is already built) [bytes].
        records_device: ray-record buffers [bytes].
    """

    image_device: int
    image_host: int
    scene_device: int = 0
    records_device: int = 0

    @property
    def device(self) -> int:
        return self.image_device + self.scene_device + self.records_device

    @property
    def total(self) -> int:
        return self.device + self.image_host



def check_device(device: str) -> None:
    """SettingsError naming --device when Warp has no such device."""
    import warp as wp

    known = ["cpu"] + [f"cuda:{i}" for i in range(wp.get_cuda_device_count())] + (["cuda"] if wp.is_cuda_available() else [])
    if device not in known:
        raise SettingsError(f"--device {device}: not available here (available: {', '.join(known)})")


def gib(n: float) -> str:
    """Bytes as a short GiB figure: '149 GiB', '2.3 GiB', '0.02 GiB'."""
    g = n / GIB
    return f"{g:.0f} GiB" if g >= 10 else f"{g:.2g} GiB"


def film_bytes_per_pixel(aovs: tuple[str, ...]) -> int:
    """Device bytes per pixel of the film: beauty plus each enabled AOV."""
    return BEAUTY_BYTES + sum(AOV_BYTES.get(a, 16) for a in aovs)


def image_estimate(width: int, height: int, aovs: tuple[str, ...], keep_partial: bool = False,
                   rows: int | None = None) -> tuple[int, int]:
    """(device, host) bytes of the image buffers of a ``width`` x ``height`` render.

    Args:
        rows: rows resident at once (a ``--tile`` band); None: the whole image.
    """
    pixels = int(width) * int(rows if rows is not None else height)
    per_pixel = film_bytes_per_pixel(aovs if "variance" in aovs else (*aovs, "variance"))
    device = pixels * per_pixel
    host = pixels * per_pixel  # the Film's own arrays
    host += pixels * BEAUTY_BYTES  # sums / n before the Film takes it (every integrator renders in passes)
    if keep_partial:
        host += pixels * (BEAUTY_BYTES + AOV_BYTES["variance"])  # the last finished pass
    return device, host


def scene_estimate(scene) -> int:
    """Device bytes of the device scene of ``scene`` (a warp_rt.core.scene.Scene)."""
    total = 0
    for proto in scene.prototypes:
        total += proto.num_triangles * TRIANGLE_BYTES + int(proto.points.shape[0]) * VERTEX_BYTES
    total += (len(scene.instances) + len(scene.shapes.kind)) * INSTANCE_BYTES
    total += len(scene.lights) * LIGHT_BYTES
    for tex in getattr(scene, "textures", ()):
        total += int(tex.pixels.size * 4 * MIP_FACTOR)
    return total


def record_estimate(width: int, height: int, pixels: int, max_segments: int) -> int:
    """Device bytes of a ray record for ``pixels`` recorded pixels of ``max_segments`` each."""
    return int(width) * int(height) * 4 + max(pixels, 1) * (int(max_segments) * SEGMENT_BYTES + 4)


def host_available() -> int:
    """Bytes of host memory a new allocation can use now: MemAvailable, bounded by the cgroup limit."""
    available = None
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    available = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    if available is None:
        try:
            available = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            return 1 << 62  # unknown: do not refuse
    try:  # cgroup v2: a container's limit may be far below the machine's memory
        with open("/sys/fs/cgroup/memory.max", encoding="ascii") as f:
            limit = f.read().strip()
        if limit != "max":
            with open("/sys/fs/cgroup/memory.current", encoding="ascii") as f:
                used = int(f.read().strip())
            available = min(available, max(int(limit) - used, 0))
    except (OSError, ValueError):
        pass
    return int(available)


def device_available(device: str) -> int:
    """Bytes free on a Warp device (the host's available memory for ``cpu``)."""
    if str(device).startswith("cpu"):
        return host_available()
    import warp as wp

    from .device import init_warp

    init_warp()
    check_device(device)
    return int(wp.get_device(device).free_memory)


def render_estimate(scene, settings, width: int, height: int, record_pixels=None, max_segments: int = 512,
                    scene_on_device: bool = False, rows: int | None = None) -> MemoryEstimate:
    """What a render of ``scene`` with ``settings`` at ``width`` x ``height`` needs (see the module docstring)."""
    image_device, image_host = image_estimate(width, height, settings.aovs, settings.keep_partial, rows)
    records = record_estimate(width, height, len(record_pixels), max_segments) if record_pixels else 0
    return MemoryEstimate(image_device, image_host, 0 if scene_on_device else scene_estimate(scene), records)


def check_estimate(estimate: MemoryEstimate, device: str, width: int, height: int, tile_hint: bool = True) -> None:
    """Raise ResourceError naming the size when ``estimate`` does not fit the memory available.

    The message names the image size and the largest part, e.g.
    ``--width 100000 --height 100000: the image buffers need 447 GiB, 21 GiB available``.
    """
    if str(device).startswith("cpu"):
        checks = [(estimate.total, host_available(), "", estimate.image_device + estimate.image_host)]
    else:
        checks = [(estimate.device, device_available(device), f" on {device}", estimate.image_device),
                  (estimate.image_host, host_available(), " on the host", estimate.image_host)]
    for need, available, where, image in checks:
        if need <= available:
            continue
        images_dominate = image >= 0.5 * need
        what = f"the image buffers need {gib(need)}" if images_dominate else f"the render needs {gib(need)}"
        parts = []
        if estimate.scene_device and not images_dominate:
            parts.append(f"scene {gib(estimate.scene_device)}")
        if estimate.records_device:
            parts.append(f"ray records {gib(estimate.records_device)}")
        detail = f" ({', '.join(parts)})" if parts else ""
        hint = " (--tile N renders N rows at a time)" if tile_hint and images_dominate else ""
        raise ResourceError(f"--width {width} --height {height}: {what}{detail}, {gib(available)} available{where}"
                            f"{hint}")


def check_render_memory(scene, settings, width: int, height: int, record_pixels=None, max_segments: int = 512,
                        scene_on_device: bool = False, rows: int | None = None) -> MemoryEstimate:
    """Estimate a render and refuse it (ResourceError) when it does not fit; return the estimate."""
    estimate = render_estimate(scene, settings, width, height, record_pixels, max_segments, scene_on_device, rows)
    check_estimate(estimate, settings.device, width, height, tile_hint=rows is None and not record_pixels)
    return estimate
