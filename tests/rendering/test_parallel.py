"""Row chunks of the CPU thread pool (warp_rt.rendering.parallel): they cover the image once, a pass of many
samples per pixel gets chunks of fewer rows (the tail one thread waits for stays short), and no chunking changes a
pixel."""

from __future__ import annotations

import numpy as np
import pytest

import warp_rt
from warp_rt.rendering import parallel
from warp_rt.rendering.parallel import (MAX_ROWS_PER_CHUNK, MAX_SAMPLES_PER_CHUNK, MAX_SAMPLES_PER_CHUNK_ONE_THREAD,
                                        row_chunks)

STAGE = "stages/cornell_box.usda"


@pytest.mark.parametrize("height", [1, 7, 96, 256, 1000])
@pytest.mark.parametrize("threads", [1, 2, 16])
@pytest.mark.parametrize("row_samples", [0, 1, 256, 256 * 32, 10**6])
def test_chunks_cover_every_row_once(height, threads, row_samples):
    chunks = row_chunks(height, threads, row_samples)
    rows = np.concatenate([np.arange(r0, r0 + n) for r0, n in chunks])
    assert np.array_equal(rows, np.arange(height))
    assert all(n >= 1 for _, n in chunks)
    largest = max(n for _, n in chunks)
    assert largest <= max(1, min(MAX_ROWS_PER_CHUNK, height // (4 * threads)))
    if row_samples > 0:  # at most MAX_SAMPLES_PER_CHUNK pixel samples a chunk (one thread: its own bound), one row
        cap = MAX_SAMPLES_PER_CHUNK_ONE_THREAD if threads == 1 else MAX_SAMPLES_PER_CHUNK  # at least
        assert largest <= max(1, cap // row_samples)


def test_chunk_rows_shrink_with_the_samples_of_a_pass():
    """The README render (256 x 256, 2 threads): 16-row chunks for its 1-spp pass, one row per chunk at 32 spp."""
    assert row_chunks(256, 2, 256 * 1)[0][1] == 16
    assert row_chunks(256, 2, 256 * 8)[0][1] == 4
    assert row_chunks(256, 2, 256 * 32)[0][1] == 1
    assert row_chunks(256, 2)[0][1] == 16  # samples unknown: as before
    # one thread: no thread waits on another's chunk, so 8x the samples (fewer launches; progress stays fine-grained)
    assert row_chunks(1024, 1, 512 * 4)[0][1] == 16  # the 1024 x 1024 raycast render's tile rows: 32 launches
    assert row_chunks(1024, 2, 512 * 4)[0][1] == 4  # two threads: 128
    assert row_chunks(256, 1, 256 * 32)[0][1] == 8


def test_the_image_does_not_depend_on_the_chunks(monkeypatch):
    """A path render with chunks of one row and with chunks of 4 rows, on 2 threads: the same beauty, variance and
    AOVs bit for bit (each pixel's samples are a pure function of its index and the seed)."""
    scene = warp_rt.load_stage(STAGE)
    settings = warp_rt.RenderSettings(width=40, height=32, integrator="path", spp=6, threads=2, progress=False)
    films = []
    for limit in (1, 10**9):
        monkeypatch.setattr(parallel, "MAX_SAMPLES_PER_CHUNK", limit)
        films.append(warp_rt.render(scene, settings))
    a, b = films
    assert np.array_equal(a.beauty, b.beauty)
    assert a.aovs.keys() == b.aovs.keys()
    for k in a.aovs:
        assert np.array_equal(a.aovs[k], b.aovs[k], equal_nan=True), k
    assert float(a.beauty[..., :3].mean()) > 0.05
