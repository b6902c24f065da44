"""The settings the cost study sweeps, one knob at a time and in the combinations that matter.

A knob is a name, its default values and a builder that turns values into sweep
:class:`Point` s.  Every point is a set of RenderSettings changes on top of the
study's base (size, camera, AOVs, seed) plus, for the tessellation knob, a level at
which the analytic shapes are turned into triangles.  Single knobs move from the
base path tracer (``BASE_PATH``) or, for the Whitted-only knobs, from the default
Whitted settings (``BASE_WHITTED``); two combinations are swept in full:
samples per pixel x sampler, and integrator x max depth.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from ..core.errors import SettingsError
from ..core.scene import Scene

#: Samples per pixel of the base path tracer every single path knob moves from:
#: enough that a knob's bias shows above the noise at study sizes, cheap enough to repeat.
BASE_SPP = 16


@dataclass(frozen=True)
class Point:
    """One configuration of the sweep.

    Attributes:
        knob: the knob (or combination) it belongs to, e.g. "spp x sampler".
        value: the knob's value as shown in the table, e.g. "64 independent".
        changes: RenderSettings field -> value, applied on top of the study's base settings.
        tessellation: None for analytic shapes, else the level given to tessellate_analytic.
        baseline: whether this is the knob's reference setting (the base configuration).
    """

    knob: str
    value: str
    changes: tuple[tuple[str, object], ...]
    tessellation: int | None = None
    baseline: bool = False

    @property
    def settings(self) -> dict:
        return dict(self.changes)


def _point(knob: str, value: str, tessellation: int | None = None, baseline: bool = False, **changes) -> Point:
    return Point(knob, value, tuple(sorted(changes.items())), tessellation, baseline)


def base_path(spp: int) -> dict:
    """The base path tracer (RenderSettings defaults otherwise: Sobol, max depth 8, Russian roulette)."""
    return {"integrator": "path", "spp": spp}


#: The Whitted base: one camera ray per pixel, RenderSettings' default shadow and glossy samples.
BASE_WHITTED = {"integrator": "whitted", "spp": 1}


@dataclass(frozen=True)
class Knob:
    """A knob: what it sweeps by default, how, and a one-line description (what it costs, what it buys)."""

    name: str
    defaults: tuple
    build: Callable[[Scene, Sequence, int], list[Point]]
    doc: str
    applies: Callable[[Scene], bool] = field(default=lambda scene: True)


def _spp(scene: Scene, values: Sequence, base_spp: int) -> list[Point]:
    return [
        _point("spp x sampler", f"{n} {sampler}", baseline=(n == base_spp and sampler == "sobol"),
               integrator="path", spp=int(n), sampler=sampler)
        for sampler in ("sobol", "independent") for n in values
    ]


def _integrator(scene: Scene, values: Sequence, base_spp: int) -> list[Point]:
    points = [_point("integrator x max_depth", "raycast", integrator="raycast", spp=1)]
    points += [_point("integrator x max_depth", f"whitted depth {d}", baseline=False, **BASE_WHITTED, max_depth=int(d))
               for d in values if d <= 8]
    points += [_point("integrator x max_depth", f"path depth {d}", baseline=(d == 8), **base_path(base_spp),
                      max_depth=int(d)) for d in values]
    return points


def _whitted_samples(name: str) -> Callable[[Scene, Sequence, int], list[Point]]:
    def build(scene: Scene, values: Sequence, base_spp: int) -> list[Point]:
        from ..rendering.integrators.whitted import GLOSSY_SAMPLES_CAP

        def label(n: int) -> str:  # whitted traces at most GLOSSY_SAMPLES_CAP glossy rays: say what was measured
            if name == "glossy_samples" and n > GLOSSY_SAMPLES_CAP:
                return f"{n} ({GLOSSY_SAMPLES_CAP} traced)"
            return str(n)

        return [_point(name, label(n), baseline=(n == 4), **BASE_WHITTED, **{name: int(n)}) for n in values]

    return build


def _min_weight(scene: Scene, values: Sequence, base_spp: int) -> list[Point]:
    return [_point("min_weight", f"{w:g}", baseline=(w == 1e-3), **BASE_WHITTED, min_weight=float(w)) for w in values]


def _roulette(scene: Scene, values: Sequence, base_spp: int) -> list[Point]:
    return [_point("russian_roulette", "on" if v else "off", baseline=bool(v), **base_path(base_spp),
                   russian_roulette=bool(v)) for v in values]


def _fresnel(scene: Scene, values: Sequence, base_spp: int) -> list[Point]:
    points = []
    for integrator, base in (("path", base_path(base_spp)), ("whitted", BASE_WHITTED)):
        points += [_point("fresnel", f"{mode} {integrator}", baseline=(mode == "exact"), **base, fresnel=mode)
                   for mode in values]
    return points


def _tessellation(scene: Scene, values: Sequence, base_spp: int) -> list[Point]:
    points = [_point("tessellation", "analytic", baseline=True, **base_path(base_spp))]
    points += [_point("tessellation", f"level {lv}", tessellation=int(lv), **base_path(base_spp)) for lv in values]
    return points


def _denoise(scene: Scene, values: Sequence, base_spp: int) -> list[Point]:
    points = [_point("denoise", f"{base_spp} spp noisy", baseline=True, **base_path(base_spp))]
    points += [_point("denoise", f"{n} spp denoised", **dict(base_path(base_spp), spp=int(n)), denoise=True)
               for n in values]
    return points


def _has_oidn(scene: Scene) -> bool:
    import importlib.util

    return importlib.util.find_spec("pyoidn") is not None


#: Effects that --no-<effect> switches off, per integrator that reads them.
EFFECTS = {"whitted": ("shadows", "reflection", "refraction", "glossy"), "path": ("shadows", "refraction")}


def _effects(scene: Scene, values: Sequence, base_spp: int) -> list[Point]:
    points = []
    for integrator, base in (("whitted", BASE_WHITTED), ("path", base_path(base_spp))):
        names = [e for e in EFFECTS[integrator] if e in values]
        points.append(_point("effects off", f"none {integrator}", baseline=True, **base))
        points += [_point("effects off", f"--no-{e} {integrator}", **base, **{e: False}) for e in names]
        if len(names) > 1:
            points.append(_point("effects off", f"all {integrator}", **base, **{e: False for e in names}))
    return points


def _dof(scene: Scene, values: Sequence, base_spp: int) -> list[Point]:
    """Path samples with the camera's thin lens, against the pinhole (--no-dof) at the base samples."""
    points = [_point("dof spp", f"pinhole {base_spp}", **base_path(base_spp), dof=False)]
    points += [_point("dof spp", f"{n}", baseline=(n == base_spp), integrator="path", spp=int(n)) for n in values]
    return points


def _motion_blur(scene: Scene, values: Sequence, base_spp: int) -> list[Point]:
    """Path samples with the stage's shutter (motion blur), against the sharp frame (--no-motion-blur)."""
    points = [_point("motion_blur spp", f"sharp {base_spp}", **base_path(base_spp), motion_blur=False)]
    points += [_point("motion_blur spp", f"{n}", baseline=(n == base_spp), integrator="path", spp=int(n))
               for n in values]
    return points


def _has_motion_blur(scene: Scene) -> bool:
    from ..core.shutter import motion_features
    from ..core.settings import RenderSettings

    return bool(motion_features(scene, RenderSettings())[0].get("motion_blur"))


def _sensor_noise(scene: Scene, values: Sequence, base_spp: int) -> list[Point]:
    """The base path tracer through a camera sensor preset, its noise off (baseline) and on.

    The errors of these rows are the sensor image's (warp_rt.cost.study: the ISP's 8-bit sRGB
    image, decoded to linear, against the reference through the same sensor without noise), so
    the "on" row adds the sensor's photon, dark and read noise to the render's own.
    """
    points = []
    for preset in values:
        points.append(_point("sensor_noise", f"{preset} off", baseline=True, **base_path(base_spp), sensor=str(preset),
                             sensor_noise=False))
        points.append(_point("sensor_noise", f"{preset} on", **base_path(base_spp), sensor=str(preset),
                             sensor_noise=True))
    return points


#: The sensor preset the sensor_noise knob uses by default (warp_rt/sensors/presets).
SENSOR_NOISE_PRESET = "sony_imx174"


KNOBS: dict[str, Knob] = {
    k.name: k
    for k in (
        Knob("spp", (1, 4, 16, 64, 256), _spp,
             "path samples per pixel (x Sobol / independent sampler): time grows linearly, noise falls as 1/sqrt(spp) "
             "(faster with Sobol while the integrand is smooth)"),
        Knob("integrator", (1, 2, 3, 5, 8, 16), _integrator,
             "raycast / whitted / path and max depth: each bounce adds rays; cutting bounces removes light "
             "(a bias no sample count fixes)"),
        Knob("shadow_samples", (1, 2, 4, 8, 16), _whitted_samples("shadow_samples"),
             "whitted shadow rays per area light: cost per lit hit grows linearly, penumbra noise falls"),
        Knob("glossy_samples", (1, 2, 4, 8, 16), _whitted_samples("glossy_samples"),
             "whitted GGX rays at a glossy hit: cost grows linearly, glossy-reflection noise falls"),
        Knob("min_weight", (0.0, 1e-3, 1e-2, 1e-1), _min_weight,
             "whitted: secondary rays weaker than this are not traced: saves rays, drops faint reflections"),
        Knob("russian_roulette", (True, False), _roulette,
             "path: end weak paths at random after 5 segments: fewer deep segments, slightly more noise, no bias"),
        Knob("fresnel", ("exact", "schlick"), _fresnel,
             "dielectric Fresnel exact vs Schlick: a few flops per refractive hit; differs only on glass"),
        Knob("tessellation", (0, 1, 2, 3, 4), _tessellation,
             "analytic spheres/cylinders vs triangles (8 * 2**level segments): triangles move silhouettes, "
             "depth and normals; more of them cost memory and build time",
             applies=lambda scene: len(scene.shapes) > 0),
        Knob("denoise", (4, 16, 64), _denoise,
             "path + Open Image Denoise (--denoise) at these spp: far less noise for a fixed cost per image "
             "(the filter) but biased (blur where the albedo/normal guides show no edge); errors are the "
             "denoised layer's", applies=_has_oidn),
        Knob("effects", ("shadows", "reflection", "refraction", "glossy"), _effects,
             "--no-shadows/reflection/refraction/glossy: skip those rays (faster) and lose that light"),
        Knob("dof", (1, 4, 16, 64, 256), _dof,
             "depth of field (thin lens, the camera's fStop): samples a converged bokeh needs; --no-dof renders the "
             "sharp pinhole image (cheaper, and wrong out of focus)",
             applies=lambda scene: any(c.f_stop > 0.0 for c in scene.cameras)),
        Knob("motion_blur", (1, 4, 16, 64, 256), _motion_blur,
             "motion blur (the camera's shutter over moving prims): samples a converged blur needs; "
             "--no-motion-blur renders the sharp frame at the render time (cheaper, and wrong where things move)",
             applies=_has_motion_blur),
        Knob("sensor_noise", (SENSOR_NOISE_PRESET,), _sensor_noise,
             "--sensor PRESET with noise on vs --no-noise: the sensor + ISP after the render (a fixed cost per "
             "image); errors are of the ISP image against the noise-free sensor image of the reference"),
    )
}


def sweep_points(scene: Scene, knobs: Sequence[str] | Mapping[str, Sequence] | None, base_spp: int) -> list[Point]:
    """The points of the chosen knobs (all that apply to the scene when None).

    Args:
        scene: the scene (knobs that cannot apply, such as tessellation without analytic shapes, are left out).
        knobs: knob names, or name -> values replacing the knob's defaults.
        base_spp: samples per pixel of the base path tracer.

    Raises:
        SettingsError: an unknown knob name.
    """
    if knobs is None:
        chosen = {name: None for name in KNOBS}
    elif isinstance(knobs, Mapping):
        chosen = dict(knobs)
    else:
        chosen = {name: None for name in knobs}
    unknown = [name for name in chosen if name not in KNOBS]
    if unknown:
        raise SettingsError(f"unknown cost knob {unknown[0]!r} (known: {', '.join(KNOBS)})")
    points = []
    for name, values in chosen.items():
        knob = KNOBS[name]
        if knobs is None and not knob.applies(scene):
            continue
        points += knob.build(scene, tuple(knob.defaults if values is None else values), base_spp)
    return points
