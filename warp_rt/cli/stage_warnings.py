"""The one warning summary a command prints for a loaded stage (what was skipped or approximated)."""

from __future__ import annotations

import sys


def print_stage_warnings(scene) -> None:
    lines = scene.warnings.summary()
    if lines:
        print(f"warp-rt: warning: {scene.source}: skipped or approximated:", file=sys.stderr)
        for line in lines:
            print(f"  {line}", file=sys.stderr)
