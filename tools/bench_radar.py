#!/usr/bin/env python
"""What the radar costs: time per frame and detections per second of both presets on
stages/radar_street.usda, and what each fidelity knob (ray-tube spacing, bounce depth, chirps per
frame) costs in time and in RCS error.

    python tools/bench_radar.py [--repeats 3] [--threads N] [--quick]

Part 1: each preset on the street at t = 1 s (median of --repeats after a warm-up that compiles the
kernel): seconds per frame, of which ray tracing (SBR) and signal chain, detections, detections/s.

Part 2: the knobs of the ARS 408 preset: per setting the seconds per frame on the street, the ratio
to the preset's own setting, and the RCS error of a triangular trihedral (a = 0.1 m) 15 m away in the
far field (the preset narrowed to a 6 x 6 deg field; the detection's rcs_dbsm minus the closed form
4 pi a^4 / (3 lambda^2) [dB], no noise).  Coarser tubes and fewer bounces are faster and less exact;
more chirps cost signal time only.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

import harness

STAGE = harness.STAGES / "radar_street.usda"


def timed_frame(scene, sensor, settings, repeats: int):
    """(median seconds, median SBR seconds, result) of scan_frame."""
    from warp_rt.sensors.radar import sbr, scan_frame

    original = sbr.trace_tubes
    spent, traced = [], []

    def wrapped(*a, **k):
        t = time.perf_counter()
        out = original(*a, **k)
        spent.append(time.perf_counter() - t)
        return out

    def frame():
        spent.clear()
        out = scan_frame(scene, sensor, settings)
        traced.append(sum(spent))
        return out

    sbr.trace_tubes = wrapped
    try:
        timing = harness.time_it(frame, repeats, warmup=1)  # the warm-up compiles
    finally:
        sbr.trace_tubes = original
    return timing.median, float(np.median(traced[1:])), timing.result


def trihedral_stage(folder: str) -> str:
    from pxr import Gf, Sdf, Usd, UsdGeom

    path = str(Path(folder) / "trihedral.usda")
    st = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(st, "Z")
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    UsdGeom.Xform.Define(st, "/World/Radar")
    x = UsdGeom.Xform.Define(st, "/World/Target")
    x.AddTranslateOp().Set(Gf.Vec3d(15.0, 0, 0))
    x.AddOrientOp().Set(Gf.Quatf(Gf.Rotation(Gf.Vec3d(1, 1, 1).GetNormalized(), Gf.Vec3d(-1, 0, 0)).GetQuat()))
    m = UsdGeom.Mesh.Define(st, "/World/Target/Tri")
    m.CreatePointsAttr([(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.1)])
    m.CreateFaceVertexCountsAttr([3, 3, 3])
    m.CreateFaceVertexIndicesAttr([0, 1, 2, 0, 2, 3, 0, 3, 1])
    m.CreateSubdivisionSchemeAttr("none")
    m.CreateDoubleSidedAttr(True)
    UsdGeom.PrimvarsAPI(m).CreatePrimvar("warp_rt:radarPermittivity", Sdf.ValueTypeNames.Float).Set(math.inf)
    st.Save()
    return path


def main(argv: list[str] | None = None) -> int:
    parser = harness.arg_parser(__doc__, repeats=3)  # --quick: fewer knob settings
    parser.add_argument("--threads", type=int, default=None)
    args = parser.parse_args(argv)
    print(harness.load_line())

    import warp_rt
    from warp_rt.sensors.radar import RadarSettings, load_preset, scan

    print(f"== presets on {STAGE.name} at t = 24 (1 s), median of {args.repeats}, threads {args.threads or 'all'}")
    street = warp_rt.load_stage(str(STAGE), time=24.0, default_light=False)
    for name in ("continental_ars408", "ti_awr1843"):
        spec = load_preset(name)
        settings = RadarSettings(preset=name, time=24.0, threads=args.threads)
        sec, traced, res = timed_frame(street, "/World/Radar", settings, args.repeats)
        tubes = round(spec.azimuth_fov_deg / spec.tube_spacing_deg) * round(spec.elevation_fov_deg / spec.tube_spacing_deg)
        print(f"{name:20s} {sec:7.3f} s/frame (SBR {traced:.3f} s, {tubes} tubes x {spec.max_bounces} bounces; signal "
              f"{sec - traced:.3f} s, cube {spec.virtual_antennas}x{spec.loops_per_frame}x{spec.adc_samples}), "
              f"{len(res.detections)} detections, {len(res.detections) / sec:.1f} detections/s, "
              f"{len(res.echoes.path_m)} merged echoes")

    with tempfile.TemporaryDirectory() as tmp:
        target = warp_rt.load_stage(trihedral_stage(tmp), default_light=False)
        full = load_preset("continental_ars408")
        narrow = full.replace(azimuth_fov_deg=6.0, elevation_fov_deg=6.0)
        closed = 10 * math.log10(4 * math.pi * 0.1 ** 4 / (3 * full.wavelength_m ** 2))
        print(f"\n== knobs of continental_ars408: time per frame on the street; RCS error on a trihedral "
              f"(a = 0.1 m, 15 m, closed form {closed:.2f} dBsm)")
        knobs = {
            "tube_spacing_deg": [0.2, 0.1, 0.05, 0.025] if not args.quick else [0.1, 0.05],
            "max_bounces": [1, 2, 3],
            "loops_per_frame": [128, 256, 512] if not args.quick else [256, 512],
        }
        for knob, values in knobs.items():
            rows = []
            for v in values:
                sec, traced, _ = timed_frame(street, "/World/Radar", RadarSettings(
                    spec=full.replace(**{knob: v}), time=24.0, threads=args.threads), args.repeats)
                d = scan(target, "/World/Radar", RadarSettings(spec=narrow.replace(**{knob: v}), noise=False,
                                                               threads=args.threads))
                err = d["rcs_dbsm"][np.argmax(d["snr_db"])] - closed if len(d) else float("nan")
                rows.append((v, sec, traced, err))
            ref = next((sec for v, sec, _, _ in rows if v == getattr(full, knob)), rows[-1][1])
            for v, sec, traced, err in rows:
                print(f"{knob:17s} {v!s:>6s}: {sec:7.3f} s/frame (SBR {traced:.3f} s), x{sec / ref:5.2f} of the "
                      f"preset's {getattr(full, knob)}, RCS error {err:+6.2f} dB")
    return harness.finish(args, {"threads": args.threads})


if __name__ == "__main__":
    raise SystemExit(main())
