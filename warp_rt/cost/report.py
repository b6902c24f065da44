"""Write a cost study to a folder: table.csv, table.md, error_vs_time.png, equal_time.png, results.json."""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..output.atomic import atomic_write
from ..core.errors import SettingsError
from .table import CostTable

#: File names inside the output folder.
FILES = {
    "csv": "table.csv",
    "markdown": "table.md",
    "plot": "error_vs_time.png",
    "strip": "equal_time.png",
    "json": "results.json",
}


def _write_text(path: Path, text: str) -> None:
    with atomic_write(os.fspath(path)) as tmp:
        Path(tmp).write_text(text)


def write_outputs(
    table: CostTable, out_dir: str | os.PathLike, equal_time=None, advice=(), scene=None
) -> dict[str, str]:
    """Write every output of a study into ``out_dir`` (created if missing).

    Args:
        table: the study.
        out_dir: folder to write into.
        equal_time: (seconds, [EqualTimeRender]) from equal_time_renders, or None (rendered here
            when ``scene`` is given, else no strip).
        advice: Advice objects to record in results.json.
        scene: the scene of the study (only needed to render the equal-time strip here).

    Returns:
        kind -> path of each file written.

    Raises:
        SettingsError: the folder cannot be created.
    """
    from .plots import plot_equal_time_strip, plot_error_vs_time

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SettingsError(f"--out {out}: cannot create the folder ({err.strerror})") from None
    written = {}
    _write_text(out / FILES["csv"], table.to_csv())
    written["csv"] = str(out / FILES["csv"])
    _write_text(out / FILES["markdown"], table.to_markdown())
    written["markdown"] = str(out / FILES["markdown"])
    plot_error_vs_time(table, out / FILES["plot"])
    written["plot"] = str(out / FILES["plot"])
    if equal_time is None and scene is not None:
        from .equal_time import equal_time_renders

        equal_time = equal_time_renders(table, scene)
    results = table.to_json()
    if equal_time is not None:
        seconds, renders = equal_time
        plot_equal_time_strip(table, seconds, renders, out / FILES["strip"])
        written["strip"] = str(out / FILES["strip"])
        results["equal_time"] = {"seconds": seconds, "renders": [r.as_dict() for r in renders]}
    results["advice"] = [{"reason": a.reason, "command": a.command, "settings": a.settings,
                          "row": a.index, "wall_s": a.wall_s} for a in advice if a is not None]
    _write_text(out / FILES["json"], json.dumps(results, indent=1, sort_keys=False, allow_nan=False) + "\n")
    written["json"] = str(out / FILES["json"])
    return written
