"""The repository's folders, for tests anywhere in the tree (imported by bare name: conftest puts tests/ on sys.path)."""

from pathlib import Path

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
#: Real USD scenes written by others, beside the clone (their README lists them).
ASSETS = REPO.parent / "shared" / "usd_assets"
STAGES = REPO / "stages"
TOOLS = REPO / "tools"
#: Small inputs the tests read (MaterialX documents, ...).
DATA = TESTS / "data"
