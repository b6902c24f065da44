"""``warp-rt dataset JOB.toml --out DIR [--backend local|ray] [--workers N] [--ray-address ADDR] [--resume]``."""

from __future__ import annotations

import sys


def add_parser(sub, positive_int) -> None:
    d = sub.add_parser("dataset", help="render a dataset job (stages x cameras x randomizations) with annotations")
    d.add_argument("job", help="TOML job file")
    d.add_argument("--out", required=True, help="output folder (manifest.jsonl, item files, preview.png)")
    d.add_argument("--backend", default="local", choices=["local", "ray"], help="local process pool (default) or Ray")
    d.add_argument("--workers", type=positive_int, default=None,
                   help="worker processes / Ray actors (default: one per core / the cluster's CPUs)")
    d.add_argument("--ray-address", default=None, help="Ray cluster address (default: start a local Ray)")
    d.add_argument("--resume", action="store_true", help="keep the items the manifest holds complete; redo the rest")
    d.add_argument("--retries", type=int, default=2, help="attempts after the first for a failing item (default 2)")


def cmd_dataset(args) -> int:
    from ..core.startup import end_startup
    from ..datasets.job import load_job
    from ..datasets.run import run_job

    job = load_job(args.job)
    end_startup()  # the job's items may render in worker processes: this one's start-up is over
    result = run_job(job, args.out, backend=args.backend, workers=args.workers, resume=args.resume,
                     ray_address=args.ray_address, retries=args.retries, progress=sys.stderr.isatty())
    failed = f", {len(result.failed)} failed (see manifest.jsonl)" if result.failed else ""
    print(f"{args.out}: {result.total} items: {result.rendered} rendered, {result.skipped} kept{failed}")
    return 1 if result.failed else 0
