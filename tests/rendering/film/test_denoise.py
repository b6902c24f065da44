"""--denoise: Open Image Denoise on the path tracer's beauty, guided by the shell's albedo/normal guides.

Cornell box at 64x64: the denoised 16-spp image is closer to a converged reference
(path, 256 spp, another seed) than the noisy 64-spp one by relative MSE (the error
measure of the cost study and the Mitsuba comparisons), and the noisy beauty of a
denoised render is bit-identical to the same render without --denoise.
"""


import numpy as np
import pytest

pytest.importorskip("pyoidn")

from warp_rt import RenderSettings, load_stage, render  # noqa: E402
from warp_rt.core.errors import SettingsError  # noqa: E402
from warp_rt.output.exr import write_exr  # noqa: E402
from paths import REPO

STAGE = REPO / "stages" / "cornell_box.usda"


def rel_mse(img: np.ndarray, ref: np.ndarray) -> float:
    """Relative MSE as in the cost study: mean((x - ref)^2 / (ref^2 + 1e-2))."""
    return float(np.mean((img - ref) ** 2 / (ref**2 + 1e-2)))


@pytest.fixture(scope="module")
def renders():
    scene = load_stage(str(STAGE))
    base = RenderSettings(width=64, height=64, integrator="path", aovs=())
    ref = render(scene, base.replace(spp=256, seed=7)).beauty[..., :3]
    noisy64 = render(scene, base.replace(spp=64)).beauty
    noisy16 = render(scene, base.replace(spp=16)).beauty
    denoised = render(scene, base.replace(spp=16, denoise=True))
    return ref, noisy64, noisy16, denoised


def test_denoised_16spp_beats_noisy_64spp(renders):
    ref, noisy64, noisy16, denoised = renders
    d16 = denoised.aovs["denoised"]
    assert d16.shape == (64, 64, 3) and np.isfinite(d16).all()
    e_d16, e_n64, e_n16 = rel_mse(d16, ref), rel_mse(noisy64[..., :3], ref), rel_mse(noisy16[..., :3], ref)
    assert e_d16 < e_n64 < e_n16, (e_d16, e_n64, e_n16)
    # unbiased mean kept within a few per cent (the denoiser moves energy, it does not create it)
    assert abs(d16.mean() / ref.mean() - 1.0) < 0.03


def test_noisy_layer_unchanged_and_guides(renders):
    ref, noisy64, noisy16, denoised = renders
    np.testing.assert_array_equal(denoised.beauty, noisy16)
    albedo, normal = denoised.aovs["denoise_albedo"], denoised.aovs["denoise_normal"]
    hit = noisy16[..., 3] > 0
    assert (albedo >= 0).all() and (albedo <= 1).all()
    lengths = np.linalg.norm(normal, axis=-1)
    assert (lengths[hit] <= 1.0 + 1e-5).all() and np.median(lengths[hit]) > 0.999  # unit inside faces


def test_denoise_must_be_bool():
    with pytest.raises(SettingsError, match="--denoise"):
        RenderSettings(denoise="yes").validate()


def test_denoised_layer_in_exr(renders, tmp_path):
    import OpenEXR

    _, _, _, denoised = renders
    path = tmp_path / "d.exr"
    write_exr(denoised, str(path), half=False)
    with OpenEXR.File(str(path), separate_channels=True) as f:
        ch = f.channels()
        assert {"denoised.R", "denoised.G", "denoised.B", "R", "G", "B"} <= set(ch)
        np.testing.assert_allclose(ch["denoised.G"].pixels, denoised.aovs["denoised"][..., 1], rtol=0, atol=0)


def test_cost_knob_points_and_command_line():
    from warp_rt.cost import command_line
    from warp_rt.cost.knobs import sweep_points

    points = sweep_points(load_stage(str(STAGE)), {"denoise": (4, 16)}, 16)
    assert [(p.value, p.baseline, p.settings.get("denoise", False)) for p in points] == [
        ("16 spp noisy", True, False), ("4 spp denoised", False, True), ("16 spp denoised", False, True)]
    cmd = command_line("s.usda", {"integrator": "path", "spp": 16, "denoise": True})
    assert cmd.endswith("--integrator path --spp 16 --denoise")
    assert "--denoise" not in command_line("s.usda", {"integrator": "path", "denoise": False})
