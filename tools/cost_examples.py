"""Run the cost study on every example stage and print the README's summary table.

    python tools/cost_examples.py --out cost_examples [--plot-stage mirror_glass] [--docs docs]

Writes each stage's full study (as ``warp-rt cost`` does) under OUT/<stage>/, copies the
error-against-time plot of ``--plot-stage`` to DOCS/cost_<stage>.png, and prints one
Markdown table: for a fixed set of configurations, the median wall time [ms] and the
relative RMSE against each stage's reference.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import harness

#: (label in the summary, knob, value) of the rows shown.
SUMMARY = (
    ("raycast, 1 spp", "integrator x max_depth", "raycast"),
    ("whitted, defaults", "integrator x max_depth", "whitted depth 8"),
    ("whitted, 1 shadow sample", "shadow_samples", "1"),
    ("whitted, 16 shadow samples", "shadow_samples", "16"),
    ("whitted, 1 glossy sample", "glossy_samples", "1"),
    ("whitted, 16 glossy samples", "glossy_samples", "16"),
    ("path 4 spp", "spp x sampler", "4 sobol"),
    ("path 16 spp (base)", "spp x sampler", "16 sobol"),
    ("path 64 spp", "spp x sampler", "64 sobol"),
    ("path 256 spp", "spp x sampler", "256 sobol"),
    ("path 16 spp, independent sampler", "spp x sampler", "16 independent"),
    ("path 256 spp, independent sampler", "spp x sampler", "256 independent"),
    ("path, max depth 2", "integrator x max_depth", "path depth 2"),
    ("path, max depth 3", "integrator x max_depth", "path depth 3"),
    ("path, no Russian roulette", "russian_roulette", "off"),
    ("path, Schlick Fresnel", "fresnel", "schlick path"),
    ("path, shapes tessellated, level 0", "tessellation", "level 0"),
    ("path, shapes tessellated, level 2", "tessellation", "level 2"),
    ("path, --no-shadows", "effects off", "--no-shadows path"),
    ("path, --no-refraction", "effects off", "--no-refraction path"),
)


def main(argv: list[str] | None = None) -> int:
    parser = harness.arg_parser(__doc__, repeats=3)
    parser.add_argument("--out", default="cost_examples")
    parser.add_argument("--plot-stage", default="mirror_glass")
    parser.add_argument("--docs", default=str(harness.DOCS))
    parser.add_argument("--stages", nargs="*", default=["cornell_box", "primitives", "mirror_glass", "instancing"])
    args = harness.apply_quick(parser.parse_args(argv), stages=["primitives"], plot_stage="")
    import warp_rt
    from warp_rt.cost import study, write_outputs
    from warp_rt.cost.equal_time import equal_time_renders

    print(harness.load_line(), file=sys.stderr)
    tables = {}
    for name in args.stages:
        def one(name=name):
            scene = warp_rt.load_stage(str(harness.STAGES / f"{name}.usda"))
            table = study(scene, repeats=args.repeats, progress=sys.stderr.isatty())
            return table, write_outputs(table, Path(args.out) / name, equal_time=equal_time_renders(table, scene))

        seconds, (table, written) = harness.once(one)
        tables[name] = table
        print(f"{name}: {len(table)} configurations in {seconds:.0f} s "
              f"(reference {table.reference['wall_s']:.1f} s, own error {table.reference['rel_error']:.3g})",
              file=sys.stderr)
        if name == args.plot_stage:
            Path(args.docs).mkdir(parents=True, exist_ok=True)
            shutil.copyfile(written["plot"], Path(args.docs) / f"cost_{name}.png")
    header = "| configuration | " + " | ".join(f"{n} ms / rel" for n in tables) + " |"
    print(header)
    print("|" + "---|" * (1 + len(tables)))
    for label, knob, value in SUMMARY:
        cells = []
        for table in tables.values():
            try:
                r = table.find(knob, value)
                cells.append(f"{1e3 * r.wall_s:.3g} / {r.rel_rmse:.3g}")
            except KeyError:
                cells.append("-")
        print(f"| {label} | " + " | ".join(cells) + " |")
    sizes = ", ".join(f"{n} {t.width}x{t.height}" for n, t in tables.items())
    print(f"\nSizes: {sizes} px; references: path, {next(iter(tables.values())).reference['spp']} spp.")
    return harness.finish(args, {"summary": {n: {label: _row(t, knob, value) for label, knob, value in SUMMARY}
                                             for n, t in tables.items()}})


def _row(table, knob: str, value: str) -> dict | None:
    try:
        r = table.find(knob, value)
    except KeyError:
        return None
    return {"wall_s": r.wall_s, "rel_rmse": r.rel_rmse}


if __name__ == "__main__":
    raise SystemExit(main())
