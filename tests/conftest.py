import os
import sys
from pathlib import Path

import pytest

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
