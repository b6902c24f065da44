import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

ASSETS = ROOT.parent / "shared" / "usd_assets"
STAGES = ROOT / "stages"


@pytest.fixture(scope="session")
def warp_cpu():
    """Warp initialised once per session (kernels compile once and are cached)."""
    import warp as wp

    wp.config.quiet = True
    wp.init()
    return wp
