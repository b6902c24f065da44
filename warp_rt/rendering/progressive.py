"""Progressive sampling for the path integrator: passes of growing size, stopped early by time or error.

Each pass adds samples ``[start, start + count)`` to per-pixel sums; because every
sample's random numbers depend only on its index, splitting the same number of
samples into passes differently gives the same image.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: Samples in the first pass; each later pass doubles, so a render of N spp costs
#: about log2(N) launches and a time budget is overshot by at most one pass' share.
FIRST_PASS_SPP = 1


@dataclass
class ProgressiveResult:
    samples: int  # samples per pixel actually taken
    seconds: float  # wall time of the passes
    relative_error: float  # estimated relative RMS error of the image (see relative_error)
    passes: int


def luminance(rgb: np.ndarray) -> np.ndarray:
    return 0.2126 * rgb[..., 0] + 0.7152 * rgb[..., 1] + 0.0722 * rgb[..., 2]


def mean_variance(sums: np.ndarray, squares: np.ndarray, n: int) -> np.ndarray:
    """[H, W] variance of each pixel's mean luminance from running sums (0 when n < 2)."""
    if n < 2:
        return np.zeros(squares.shape, np.float32)
    mean = luminance(sums[..., :3]) / n
    var = np.maximum(squares / n - mean * mean, 0.0) * (n / (n - 1.0))
    return (var / n).astype(np.float32)


def relative_error(sums: np.ndarray, squares: np.ndarray, n: int) -> float:
    """sqrt(mean pixel variance of the mean) / mean pixel luminance: the image's relative RMS noise."""
    if n < 2:
        return float("inf")
    mean = float(luminance(sums[..., :3]).mean()) / n
    if mean <= 0.0:
        return 0.0
    return float(np.sqrt(mean_variance(sums, squares, n).mean())) / mean


def run_passes(
    launch: Callable[[int, int], None],
    read: Callable[[], tuple[np.ndarray, np.ndarray]],
    max_spp: int,
    time_budget: float | None = None,
    target_error: float | None = None,
    on_pass: Callable[[int, float], None] | None = None,
) -> ProgressiveResult:
    """Launch passes until ``max_spp``, the time budget, or the target error is reached.

    Args:
        launch: (sample_start, sample_count) -> renders that many more samples per pixel.
        read: -> (sums [H, W, 4], squared-luminance sums [H, W]) on the host.
        on_pass: (samples done, estimated error) after each pass, for progress bars.
    """
    start = time.perf_counter()
    done, count, passes = 0, FIRST_PASS_SPP, 0
    err = float("inf")
    last_rate = None  # seconds per sample per pixel of the last pass
    while done < max_spp:
        count = min(count, max_spp - done)
        if time_budget is not None and last_rate is not None:
            remaining = time_budget - (time.perf_counter() - start)
            count = min(count, int(remaining / last_rate))
            if count <= 0:
                break
        t0 = time.perf_counter()
        launch(done, count)
        last_rate = (time.perf_counter() - t0) / count
        done += count
        passes += 1
        if target_error is not None or on_pass is not None:
            sums, squares = read()
            err = relative_error(sums, squares, done)
        if on_pass is not None:
            on_pass(done, err)
        if target_error is not None and err <= target_error:
            break
        if time_budget is not None and time.perf_counter() - start >= time_budget:
            break
        count *= 2
    if target_error is None and on_pass is None:
        sums, squares = read()
        err = relative_error(sums, squares, done)
    return ProgressiveResult(done, time.perf_counter() - start, err, passes)


class PassSnapshots:
    """Host copies of the running sums after each finished pass, for ``--keep-partial``.

    An interrupted pass leaves some rows with more samples than others; the image kept
    is the one of the last finished pass, whose every pixel has the same sample count.
    Costs one host copy of the sums per pass (about log2(spp) copies of [H, W, 4] + [H, W]).
    """

    def __init__(self, read: Callable[[], tuple[np.ndarray, np.ndarray]]):
        self._read = read
        self.samples = 0
        self.sums: np.ndarray | None = None  # [H, W, 4] float32 sums of the finished samples
        self.squares: np.ndarray | None = None  # [H, W] float32 squared-luminance sums

    def take(self, samples: int) -> None:
        sums, squares = self._read()
        self.sums, self.squares, self.samples = np.array(sums, copy=True), np.array(squares, copy=True), samples
