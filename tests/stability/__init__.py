"""Numerical stability suite (issue 6): hard cases stay stable, bad input is answered clearly.

One file per case family: self-intersection and bias, watertightness, quadrics,
refraction, degenerate geometry, inputs at their limits, invariants, bad input,
and the fuzzer's regressions.  Every render goes through ``helpers.render``, which
checks the invariants of case 7 (finite outputs, the same image for 1 and 2 threads).
"""
