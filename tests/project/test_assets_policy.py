"""The real-asset tests may skip on a workstation without ../shared/usd_assets, never in CI."""

import pytest

from conftest import require_asset
from paths import TESTS


def test_missing_asset_fails_when_ci_is_set(monkeypatch, tmp_path):
    monkeypatch.setenv("CI", "1")
    with pytest.raises(pytest.fail.Exception, match="CI is set"):
        require_asset(tmp_path / "absent.usda")


def test_missing_asset_skips_without_ci(monkeypatch, tmp_path):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception):
        require_asset(tmp_path / "absent.usda")
    present = tmp_path / "here.usda"
    present.write_text("#usda 1.0\n")
    assert require_asset(present) == present


def test_no_test_skips_a_missing_asset_by_itself():
    """Every real-asset test goes through require_asset: no ``if ... exists(): ... skip`` (nor a test that
    silently does nothing) of its own, which would vanish from CI without a failure."""
    import re

    here = TESTS
    own_check = re.compile(r"if (not )?[\w\.\[\]\"/ ]*\.(exists|is_file)\(\)[^\n]*:\n(\s+[^\n]*\n){0,3}?\s+pytest\.skip"
                           r"|if [\w\.]*\.exists\(\):\n")
    offenders = []
    for path in sorted(here.rglob("test_*.py")):
        text = path.read_text()
        if "usd_assets" not in text and "ASSETS" not in text:
            continue
        offenders += [f"{path.relative_to(here)}: {m.group(0).splitlines()[0].strip()}" for m in own_check.finditer(text)]
    assert offenders == []
