import os
import sys
from pathlib import Path

import pytest

from warp_rt.rendering.features import ALL_EFFECTS_ENV

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

ASSETS = ROOT.parent / "shared" / "usd_assets"
STAGES = ROOT / "stages"
#: The root layers of the shared real assets the importer, renderer and info are tested on (README there).
ASSET_STAGES = (
    "teapot/Teapot.usd",
    "mcusd/McUsd.usda",
    "primitives/all_primitives.usda",
    "subdiv_pyramids/Creases_SpinningPyramids.usda",
    "texcoord/TextureCoordinateTest.usda",
    "native_metallic/nativeMetallic.usda",
    "normals_usdz/NormalsTextureBiasAndScale.usdz",
    "embree_primitives/primitives.usda",
)

#: ``WARP_RT_TEST_DEVICE=cuda pytest`` runs every render of the suite on that device (tools/gpu_check.sh):
#: RenderSettings' default device is ``$WARP_RT_DEVICE``.  Unit tests of single device functions keep
#: launching their own small kernels on the CPU.
TEST_DEVICE = os.environ.get("WARP_RT_TEST_DEVICE", "").strip()
if TEST_DEVICE:
    os.environ["WARP_RT_DEVICE"] = TEST_DEVICE

#: Every render of the suite (subprocesses inherit it) compiles the general kernel of its Features (every
#: effect and AOV on: warp_rt.rendering.features.general_kernel_features): one kernel per integrator and
#: non-effect switch instead of one per stage and AOV set; tests/rendering/test_feature_kernels.py holds it to the
#: specialised kernels' images.  A test whose subject is the specialisation is marked ``specialised_kernels``;
#: ``WARP_RT_ALL_EFFECTS_KERNEL=0 pytest`` runs the whole suite with the specialised kernels.
os.environ.setdefault(ALL_EFFECTS_ENV, "1")


def pytest_configure(config):
    if os.environ.get("WARP_RT_TEST_KERNEL_COUNTS"):
        import kernel_counts

        kernel_counts.install()


def pytest_unconfigure(config):
    directory = os.environ.get("WARP_RT_TEST_KERNEL_COUNTS")
    if directory:  # each xdist worker, and the controller (which renders nothing)
        import kernel_counts

        kernel_counts.write(directory, os.environ.get("PYTEST_XDIST_WORKER", "main"))


@pytest.fixture(autouse=True)
def _specialised_kernels(request, monkeypatch):
    """Tests marked ``specialised_kernels`` render with the kernel their own Features select."""
    if request.node.get_closest_marker("specialised_kernels") is not None:
        monkeypatch.delenv(ALL_EFFECTS_ENV, raising=False)


def require_asset(path) -> Path:
    """A real asset from ../shared/usd_assets: skipped when absent on a workstation, a FAILURE when the
    ``CI`` environment variable is set (CI must have the assets, so those tests never vanish silently)."""
    path = Path(path)
    if not path.exists():
        message = f"{path} not present (real assets live in ../shared/usd_assets)"
        if os.environ.get("CI"):
            pytest.fail(message + "; CI is set, so the real-asset tests must run")
        pytest.skip(message)
    return path


@pytest.fixture(scope="session")
def warp_cpu():
    """Warp initialised once per session (kernels compile once and are cached)."""
    import warp as wp

    wp.config.quiet = True
    wp.init()
    return wp
