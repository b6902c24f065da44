"""warp_rt's path tracer against Mitsuba 3's (scalar_rgb) on the same host Scene data.

Both renderers get the same loaded Scene through tests/mitsuba_bridge.py (so the
importer is not under test: a difference is in warp_rt's kernels or in a mapping
the bridge documents).  An image pair is compared in two ways:

* per-channel image means within 1 % (``MEAN_RTOL``), with both renderers' noise on
  the mean luminance required to be well below that (``MAX_MEAN_NOISE``), so a 1 %
  difference cannot hide in the noise;
* the mean luminance of every ``BLOCK`` x ``BLOCK`` block within the noise both
  renderers report: warp_rt's ``variance`` AOV (the squared standard error of each
  pixel's mean luminance) and Mitsuba's ``moment`` integrator (first and second
  moments of the samples, so the same estimate; for the Sobol sampler the AOV
  treats the samples as independent and overestimates the error, which only makes
  the test more lenient, never wrong).  Every block's z score
  (difference / combined standard error) must be below ``BLOCK_Z_MAX`` and their
  mean square (chi-square per block, 1 when the renderers agree) below
  ``1 + CHI2_SIGMAS * sqrt(2 / blocks)``.

Faithful configurations (model differences that would otherwise exceed the noise):

* Lambert surfaces use the specular workflow with ``specularColor = 0`` so the
  bridge maps them to Mitsuba's ``diffuse`` (exact); a metallic-workflow
  dielectric (F0 = 0.04) maps to ``principled`` whose diffuse lobe is Burley's, not
  Lambert's (retro-reflective at grazing angles, roughness-dependent).  The stages
  are built so.
* Metals (``metallic = 1``) map to ``principled`` with metallic 1: the same GGX
  (alpha = roughness^2, Smith masking) with Schlick Fresnel from the base colour.
  The glossy-metal scene has a bright F0 (as real metals): that is where the two
  single-scattering models coincide best.
* UsdLux lights are not geometry in warp_rt (rays pass through them) but opaque
  black shapes in Mitsuba.  In mirror_glass the RectLight's back hides part of the
  dim dome from the floor in Mitsuba only: measured -0.37 % R, -0.41 % G, -0.50 % B
  of the image mean (Mitsuba with and without a black panel under the dome alone),
  and visible as a bias in the blocks.  The faithful configuration gives warp_rt the
  same black back (:func:`with_rect_light_occluders`, a black quad 1 mm behind the
  light).  The glossy-metal scene has no dome: nothing lies behind its light.
* The point light (mirror_glass's ``treatAsPoint`` SphereLight) is warp_rt's POINT
  with ``radiance`` = radiant intensity [W/sr], Mitsuba's ``point`` with the same
  ``intensity``: the same model, compared on its own.  A roughness-0 metal is a
  near-delta GGX lobe in both renderers (warp_rt alpha 1e-4, Mitsuba 1e-3); NEE to
  a point light hits it with probability ~alpha^2, so the point light's highlight
  in the mirror sphere shows as rare ~1e4 fireflies in either renderer (Mitsuba's
  larger alpha makes it a small bright spot instead: one 8x8 block 4.2 sigma
  brighter than warp_rt in a direct-light render at 256 spp).
  The stage is therefore compared without its point light, and the point light
  alone with the mirror made glossy (roughness 0.25) in both renderers.
* Single-sided surfaces are black from behind in Mitsuba and shaded in warp_rt; no
  surface here is seen from behind (closed boxes, blocks and spheres; floors seen
  from above).
* The stage as authored (all three lights, no changes) is compared by its means only.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numpy as np
import pytest

pytest.importorskip("mitsuba")

from conftest import STAGES
from mitsuba_bridge import mitsuba_scene_dict, render_mitsuba
from scene_builders import PLANE, SPHERE, camera, make_scene, quad_prototype, translate

import warp_rt
from warp_rt.core.scene import Instances, Light, LightKind, Material, Scene

pytestmark = pytest.mark.mitsuba  # every test here compares with (or runs) Mitsuba 3

#: Per-channel image means must agree to 1 % (the issue's bound).
MEAN_RTOL = 0.01
#: Combined relative standard error of the mean-luminance difference must stay below
#: 0.3 %: a 1 % difference is then a 3.3-sigma event, so it shows.
MAX_MEAN_NOISE = 0.3 * MEAN_RTOL
#: Block side [pixels] for the block comparison.
BLOCK = 8
#: Largest |z| of a block: P(|z| > 4) = 6e-5 per block, ~0.3 % for 48 blocks.
BLOCK_Z_MAX = 4.0
#: Bound on the mean of z^2 over the blocks, in standard deviations of that mean
#: (sqrt(2 / blocks) for a chi-square with one degree of freedom per block).
CHI2_SIGMAS = 4.0
#: Relative float32 rounding of an accumulated pixel: the noise floor of blocks
#: that are exact in both renderers (the dome seen directly).
FLOAT_NOISE = 1.0e-5
#: Roughness given to mirror_glass's mirror sphere where a point light lights it (see
#: test_mirror_glass_point_light_alone_matches_mitsuba): glossy, alpha = 0.0625.
MIRROR_AS_GLOSSY = 0.25
#: Rec. 709 luminance weights (warp_rt's variance AOV; Mitsuba's XYZ ``Y`` channel).
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
#: Mitsuba's path integrator wrapped by ``moment``: channels RGBA, XYZ mean, XYZ second moment.
MOMENT_Y, MOMENT_Y2 = 5, 8


@dataclass
class Comparison:
    """One image pair with the noise each renderer reports.

    Attributes:
        warp: [H, W, 3] warp_rt's beauty (linear RGB).
        mitsuba: [H, W, 3] Mitsuba's.
        warp_var: [H, W] variance of warp_rt's pixel mean luminance (its ``variance`` AOV).
        mitsuba_var: [H, W] the same for Mitsuba (from its sample moments).
        warp_seconds: warp_rt's render time [s].
    """

    warp: np.ndarray
    mitsuba: np.ndarray
    warp_var: np.ndarray
    mitsuba_var: np.ndarray
    warp_seconds: float

    def mean_rel_diff(self) -> np.ndarray:
        """[3] (warp_rt mean - Mitsuba mean) / Mitsuba mean per channel."""
        m = self.mitsuba.mean((0, 1))
        return (self.warp.mean((0, 1)) - m) / m

    def mean_rel_noise(self) -> float:
        """Standard error of the mean-luminance difference, relative to the mean luminance."""
        n = self.warp_var.size
        se = math.sqrt(float(self.warp_var.sum() + self.mitsuba_var.sum())) / n
        return se / float((self.mitsuba @ LUMINANCE).mean())

    def block_z(self, block: int = BLOCK) -> np.ndarray:
        """[H / block, W / block] z scores of the block mean-luminance differences."""
        h, w = self.warp_var.shape
        assert h % block == 0 and w % block == 0, "image size must be a multiple of the block"

        def sums(a: np.ndarray) -> np.ndarray:
            return a.reshape(h // block, block, w // block, block).sum((1, 3))

        lw, lm = sums(self.warp @ LUMINANCE), sums(self.mitsuba @ LUMINANCE)
        var = sums(self.warp_var) + sums(self.mitsuba_var)
        floor = (FLOAT_NOISE * np.abs(lm).mean()) ** 2  # > 0 unless the image is black
        return (lw - lm) / np.sqrt(var + floor)

    def summary(self) -> str:
        z = self.block_z()
        return (f"means warp_rt {self.warp.mean((0, 1))} Mitsuba {self.mitsuba.mean((0, 1))} "
                f"rel diff {self.mean_rel_diff()} noise {self.mean_rel_noise():.2%}; "
                f"blocks max|z| {np.abs(z).max():.2f} mean z^2 {np.mean(z**2):.2f}; "
                f"warp_rt {self.warp_seconds:.2f} s")


def cross_validate(scene: Scene, width: int, height: int, spp: int, mitsuba_spp: int, sampler: str = "sobol",
                   max_depth: int = 8, seed: int = 0) -> Comparison:
    """Render ``scene`` through its first camera with both path tracers.

    Args:
        width, height: image size [pixels] (multiples of BLOCK).
        spp: warp_rt samples per pixel; mitsuba_spp: Mitsuba's.
        sampler: warp_rt's sampler ("sobol" or "independent").
        max_depth: path segments (both renderers' convention).
        seed: both renderers' seed.
    """
    cam = scene.cameras[0]
    film = warp_rt.render(scene, warp_rt.RenderSettings(
        width=width, height=height, camera=cam.path, spp=spp, integrator="path", max_depth=max_depth,
        sampler=sampler, seed=seed, aovs=("variance",)))
    assert film.metadata["samplesTaken"] == spp
    key = (id(scene), width, height, mitsuba_spp, max_depth, seed)
    if key not in _MITSUBA_CACHE:
        _MITSUBA_CACHE[key] = (scene, mitsuba_moments(scene, width, height, mitsuba_spp, max_depth, seed))
    image, mitsuba_var = _MITSUBA_CACHE[key][1]
    return Comparison(film.beauty[..., :3].astype(np.float64), image, film.aovs["variance"].astype(np.float64),
                      mitsuba_var, float(film.metadata["renderSeconds"]))


#: Mitsuba renders by (id(scene), size, spp, depth, seed); the scene is kept
#: with its image so that its id is not reused.  Shared by tests that differ only in
#: warp_rt's settings (e.g. its sampler).
_MITSUBA_CACHE: dict = {}


def mitsuba_moments(scene: Scene, width: int, height: int, spp: int, max_depth: int,
                    seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Mitsuba's image [H, W, 3] and the variance [H, W] of its pixel mean luminance.

    The ``moment`` integrator records each pixel's mean and mean square of the sample
    values (CIE XYZ; Y is the Rec. 709 luminance of linear RGB); with the box filter
    every sample lands in one pixel, so var(mean) = (E[Y^2] - E[Y]^2) / (spp - 1).
    """
    moment = {"type": "moment", "nested": {"type": "path", "max_depth": max_depth, "hide_emitters": False}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # e.g. a DistantLight angle: none of the scenes here has one
        d = mitsuba_scene_dict(scene, scene.cameras[0], width, height, spp, max_depth, scene.conform_policy,
                               integrator=moment)
    image = render_mitsuba(d, seed=seed).astype(np.float64)
    y, y2 = image[..., MOMENT_Y], image[..., MOMENT_Y2]
    return image[..., :3], np.maximum(y2 - y * y, 0.0) / (spp - 1)


def assert_agree(c: Comparison) -> None:
    """The module's two criteria (means within 1 %, blocks within the noise)."""
    print(c.summary())
    assert c.mean_rel_noise() < MAX_MEAN_NOISE, "too few samples for the 1 % test to mean anything"
    assert np.all(c.warp.mean((0, 1)) > 0.0)
    np.testing.assert_array_less(np.abs(c.mean_rel_diff()), MEAN_RTOL)
    z = c.block_z()
    assert np.abs(z).max() < BLOCK_Z_MAX, f"block z scores:\n{np.array2string(z, precision=1)}"
    assert np.mean(z**2) < 1.0 + CHI2_SIGMAS * math.sqrt(2.0 / z.size)


# ---------------------------------------------------------------------------
# Scenes
# ---------------------------------------------------------------------------

#: Black Lambert (Mitsuba ``diffuse`` with reflectance 0): the back of a light shape.
BLACK = Material(path="/cross_validation/black", diffuse_color=(0.0, 0.0, 0.0), use_specular_workflow=True,
                 specular_color=(0.0, 0.0, 0.0), roughness=1.0)
#: How far behind a RectLight its black occluder sits [scene units]: far beyond float
#: rounding at a few metres, so the light's own hit (in front) always wins, and far
#: below anything that could fit between them.
OCCLUDER_OFFSET = 1.0e-3


def with_rect_light_occluders(scene: Scene) -> Scene:
    """``scene`` plus a black quad just behind each RectLight, as Mitsuba renders light shapes.

    warp_rt's UsdLux lights are not geometry (rays pass through them); the bridge gives
    Mitsuba an opaque black rectangle with the emitter on its front.  A black quad
    1 mm behind the light (on its non-emitting side, local +Z) makes warp_rt's scene
    the same: the light is still seen and sampled from the front, and its back
    blocks what lies behind it.
    """
    rects = [light for light in scene.lights if light.kind == LightKind.RECT]
    materials = scene.materials + (BLACK,)
    mat = len(materials) - 1
    prototypes = list(scene.prototypes)
    inst = scene.instances
    rows_proto, rows_m = list(inst.prototype), list(inst.object_to_world)
    next_id = int(max([0, *scene.instance_paths])) + 1
    ids, paths = list(inst.instance_id), dict(scene.instance_paths)
    for light in rects:
        quad = quad_prototype(1.0, mat, path=f"{light.path}/occluder")
        prototypes.append(quad)
        rows_proto.append(len(prototypes) - 1)
        m = np.asarray(light.object_to_world, np.float64) @ translate(0.0, 0.0, OCCLUDER_OFFSET)
        rows_m.append(m @ np.diag([light.width, light.height, 1.0, 1.0]))
        ids.append(next_id)
        paths[next_id] = (quad.path, -1)
        next_id += 1
    instances = Instances(np.array(rows_proto, np.int32), np.array(rows_m, np.float64).reshape(-1, 4, 4),
                          np.array(ids, np.uint32), np.concatenate([inst.semantic_id,
                                                                    np.zeros(len(rects), np.uint32)]))
    return scene.replace(materials=materials, prototypes=tuple(prototypes), instances=instances,
                         instance_paths=paths)


def with_material(scene: Scene, path: str, **changes) -> Scene:
    """``scene`` with the material at prim ``path`` changed (dataclasses.replace)."""
    assert any(m.path == path for m in scene.materials), path
    return scene.replace(materials=tuple(dataclasses.replace(m, **changes) if m.path == path else m
                                         for m in scene.materials))


def only_lights(scene: Scene, *names: str) -> Scene:
    """``scene`` keeping the lights whose prim name (last path element) is in ``names``."""
    return scene.replace(lights=tuple(light for light in scene.lights if light.path.rsplit("/", 1)[-1] in names))


def lambert(rgb: tuple[float, float, float], path: str) -> Material:
    """A pure Lambert UsdPreviewSurface (specular workflow, no specular): Mitsuba ``diffuse``."""
    return Material(path=path, diffuse_color=rgb, use_specular_workflow=True, specular_color=(0.0, 0.0, 0.0),
                    roughness=1.0)


def rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    m = np.eye(4)
    m[1:3, 1:3] = [[c, -s], [s, c]]
    return m


#: Metal base colours (F0) of the glossy-metal scene: bright, as real metals are
#: (silver-like and gold-like), where UsdPreviewSurface's and principled's GGX agree best.
SILVER = (0.95, 0.93, 0.88)
GOLD = (1.0, 0.78, 0.34)


def glossy_metal_scene() -> Scene:
    """Two metal spheres (roughness 0.2 and 0.5) and a Lambert one on a Lambert floor, under a RectLight.

    Y up; the floor is a 12 x 12 PLANE at y = 0 facing up; the 1.2 x 0.8 RectLight at
    y = 3 faces down (radiance 15), out of view; no dome, so nothing lies behind the
    light (Mitsuba's light shape occludes nothing here).  Camera at (0, 1.6, 4.2).
    """
    materials = (lambert((0.5, 0.5, 0.5), "/floor"),
                 Material(path="/silver", diffuse_color=SILVER, metallic=1.0, roughness=0.2),
                 Material(path="/gold", diffuse_color=GOLD, metallic=1.0, roughness=0.5),
                 lambert((0.2, 0.4, 0.7), "/blue"))
    light = Light("/Panel", LightKind.RECT, translate(0.3, 3.0, 0.8) @ rot_x(-math.pi / 2), (15.0, 15.0, 15.0),
                  width=1.2, height=0.8)
    return make_scene(
        shapes=[(PLANE, rot_x(-math.pi / 2), (12.0, 12.0), 0),
                (SPHERE, translate(-0.75, 0.6, 0.0), (0.6,), 1),
                (SPHERE, translate(0.75, 0.6, 0.0), (0.6,), 2),
                (SPHERE, translate(0.0, 0.35, 1.2), (0.35,), 3)],
        materials=materials,
        lights=(light,),
        cameras=(camera((0.0, 1.6, 4.2), (0.0, 0.45, 0.0), focal=35.0),),
    )


# ---------------------------------------------------------------------------
# Tests
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cornell(warp_cpu):
    return warp_rt.load_stage(str(STAGES / "cornell_box.usda"))


@pytest.fixture(scope="module")
def mirror_glass(warp_cpu):
    return warp_rt.load_stage(str(STAGES / "mirror_glass.usda"))


@pytest.fixture(scope="module")
def glossy_metal(warp_cpu):
    return glossy_metal_scene()


@pytest.mark.parametrize("sampler", ["sobol", "independent"])
def test_cornell_box_matches_mitsuba(cornell, sampler):
    """Lambert walls and blocks, one emissive quad, max_depth 8: global illumination agrees."""
    assert_agree(cross_validate(cornell, 48, 48, 768, 1024, sampler))


@pytest.mark.parametrize("max_depth", [2, 3])
def test_cornell_box_max_depth_convention_matches_mitsuba(cornell, max_depth):
    """Direct light only (2) and one indirect bounce (3): segments are counted as Mitsuba counts them.

    An off-by-one would change the image mean by the next bounce's share (~25 % and ~15 %).
    """
    assert_agree(cross_validate(cornell, 48, 48, 1536, 1536, max_depth=max_depth))


def test_mirror_glass_matches_mitsuba_without_its_point_light(mirror_glass):
    """Mirror and glass spheres, gold GGX torus, Lambert floor and block; RectLight and dome.

    The faithful configuration: the point light is compared on its own (next test),
    and the RectLight gets a black back in warp_rt as in Mitsuba.
    """
    scene = with_rect_light_occluders(only_lights(mirror_glass, "Panel", "Sky"))
    assert_agree(cross_validate(scene, 64, 48, 512, 1024))


def test_mirror_glass_point_light_alone_matches_mitsuba(mirror_glass):
    """The SphereLight with treatAsPoint alone: radiant intensity [W/sr] in both renderers.

    The mirror sphere is made glossy (roughness MIRROR_AS_GLOSSY) for this test: a
    roughness-0 metal is a near-delta GGX lobe in both renderers (warp_rt alpha 1e-4,
    Mitsuba 1e-3) that NEE to a point light hits with probability ~alpha^2, so each
    shows the light's highlight as rare, huge fireflies.  Found here: with the Sobol
    sampler, seed 0, 64x48, pixel (x 16, y 21), sample 813 hits the mirror and its
    light sample falls inside the alpha = 1e-4 lobe: it contributes 10229 while the
    other 813 samples sum to 19.5.  Consistent (the highlight of a near-mirror) but
    never converged at practical spp; a remedy is to treat lobes below some alpha as
    deltas (no NEE through them), as warp_rt does for glass.
    """
    scene = with_material(only_lights(mirror_glass, "Bulb"), "/World/Looks/Mirror", roughness=MIRROR_AS_GLOSSY)
    assert_agree(cross_validate(scene, 64, 48, 512, 1024))


def test_mirror_glass_as_authored_means_within_one_percent(mirror_glass):
    """The unmodified stage: per-channel means within 1 %, blocks not compared.

    Two documented differences remain, both small: Mitsuba's black RectLight shape
    hides part of the dome from the floor (measured: -0.37 % R, -0.41 % G, -0.50 % B
    of the image mean at 64x48), and its principled mirror (alpha 0.001) shows the
    point light's highlight, which a true mirror cannot (a few blocks, ~+0.1 %).
    """
    c = cross_validate(mirror_glass, 64, 48, 512, 512)
    print(c.summary())
    assert c.mean_rel_noise() < MAX_MEAN_NOISE
    np.testing.assert_array_less(np.abs(c.mean_rel_diff()), MEAN_RTOL)


def test_glossy_metals_match_mitsuba(glossy_metal):
    """GGX metals at roughness 0.2 and 0.5 (bright F0) on a Lambert floor under a RectLight."""
    assert_agree(cross_validate(glossy_metal, 64, 48, 1024, 1024))


@pytest.mark.slow
def test_glossy_metals_match_mitsuba_closely(glossy_metal):
    """The same at 4x the samples and twice the resolution: noise on the mean ~0.1 %."""
    c = cross_validate(glossy_metal, 128, 96, 1024, 2048, sampler="independent", seed=1)
    assert_agree(c)
    assert c.mean_rel_noise() < 0.4 * MAX_MEAN_NOISE


@pytest.mark.slow
def test_cornell_box_matches_mitsuba_closely(cornell):
    c = cross_validate(cornell, 96, 96, 1024, 2048, sampler="independent", seed=1)
    assert_agree(c)
    assert c.mean_rel_noise() < 0.5 * MAX_MEAN_NOISE


def test_dome_light_alone_matches_mitsuba(mirror_glass):
    """mirror_glass lit by its DomeLight only: the floor under the objects must be shadowed.

    This found a bug (fixed in features.py): a DomeLight alone did not turn
    Features.shadows on, so the path tracer's dome NEE was never occluded; warp_rt was
    brighter by 2.3 % R, 1.9 % G, 1.8 % B, 8x8 blocks up to 94 sigma (64x48, 256 / 512
    spp, noise 0.03 %).  With the RectLight present the dome's share agreed, and the
    white furnace tests could not see it (a convex sphere never occludes itself).
    """
    assert_agree(cross_validate(only_lights(mirror_glass, "Sky"), 64, 48, 256, 512))


@pytest.mark.slow
@pytest.mark.parametrize("lights", [("Panel",), ("Sky",), ("Panel", "Sky")])
def test_mirror_glass_each_light_matches_mitsuba_closely(mirror_glass, lights):
    scene = with_rect_light_occluders(only_lights(mirror_glass, *lights))
    assert_agree(cross_validate(scene, 128, 96, 1024, 2048, sampler="independent", seed=1))
