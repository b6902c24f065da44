"""The options every tools/ script takes (--repeats, --quick, --json OUT) and the end of a run."""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .timing import Timing, load_line, machine


def common_options(repeats: int = 5, *, repeat_aliases: Sequence[str] = (),
                   json_aliases: Sequence[str] = ()) -> argparse.ArgumentParser:
    """The options every script takes: ``--repeats N``, ``--quick``, ``--json OUT`` (an argparse parent)."""
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("harness options (every tools/ script)")
    g.add_argument("--repeats", *repeat_aliases, dest="repeats", type=_positive, default=None,
                   help=f"timed runs per variant; medians quoted (default {repeats}; 1 with --quick)")
    p.set_defaults(_default_repeats=repeats)
    g.add_argument("--quick", action="store_true", help="tiny sizes, one repeat: a smoke test, not a benchmark")
    g.add_argument("--json", *json_aliases, dest="json", metavar="OUT", default=None,
                   help="also write the numbers as JSON to OUT")
    return p


class _Parser(argparse.ArgumentParser):
    """Fills ``--repeats`` after parsing: as given, else 1 with ``--quick``, else the script's default."""

    def parse_known_args(self, args=None, namespace=None):
        ns, rest = super().parse_known_args(args, namespace)
        if hasattr(ns, "_default_repeats"):
            default = ns.__dict__.pop("_default_repeats")
            if ns.repeats is None:
                ns.repeats = 1 if ns.quick else default
        return ns, rest


def arg_parser(doc: str | None, repeats: int = 5, *, repeat_aliases: Sequence[str] = (),
               json_aliases: Sequence[str] = ()) -> argparse.ArgumentParser:
    """An ArgumentParser described by the script's docstring (first paragraph) with :func:`common_options`."""
    text = (doc or "").strip()
    return _Parser(
        description=text.split("\n\n")[0], epilog="\n\n".join(text.split("\n\n")[1:]) or None,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        parents=[common_options(repeats, repeat_aliases=repeat_aliases, json_aliases=json_aliases)])


def _positive(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text}")
    return value


def apply_quick(args: argparse.Namespace, **small: Any) -> argparse.Namespace:
    """With ``--quick``: the ``small`` values (``apply_quick(args, width=16, height=12)``); the parser has
    already made ``--repeats`` 1 unless it was given."""
    if getattr(args, "quick", False):
        for name, value in small.items():
            setattr(args, name, value)
    return args


def write_json(path: str | os.PathLike, data: Any) -> None:
    """``data`` (with the machine's description added) as indented JSON, written atomically."""
    from warp_rt.output.atomic import atomic_write

    payload = {"machine": machine(), **data} if isinstance(data, dict) and "machine" not in data else data
    with atomic_write(path) as tmp:
        Path(tmp).write_text(json.dumps(payload, indent=2, default=_jsonable))


def _jsonable(value: Any) -> Any:
    if isinstance(value, Timing):
        return value.as_dict()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (np.ndarray, tuple, set)):
        return list(value.tolist() if isinstance(value, np.ndarray) else value)
    return str(value)


def finish(args: argparse.Namespace, data: Any) -> int:
    """End of a script: the load line, ``--json`` written if asked; returns 0 (the exit code)."""
    print(load_line() + " at the end")
    if getattr(args, "json", None):
        write_json(args.json, data)
        print(f"wrote {args.json}")
    return 0
