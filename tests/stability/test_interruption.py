"""Issue 19, interruption: SIGINT and SIGTERM sent to a real ``warp-rt render`` process.

Each case starts the command as a subprocess with ``--log-progress``, waits until it
reports finished work (so the signal lands mid-render, kernels loaded), sends the
signal and checks: exit code 128 + signal, within the issue's 2 s, exactly one line
on stderr after the progress lines, and no output file or temporary left behind.
``--keep-partial`` must instead leave a valid EXR whose sample count is in [1, spp]
and whose beauty equals an uninterrupted render of that many samples (the passes are
1, 2, 4, ... samples, so a partial image of n samples is the same sum).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import warp_rt
from warp_rt.output.exr import read_exr, read_exr_header

ROOT = Path(__file__).resolve().parents[2]
STAGE = str(ROOT / "stages" / "cornell_box.usda")
#: Samples asked for: far more than finish before the signal.
SPP = 100000
#: The issue's bound on the time from the signal to the end of the process [s].
EXIT_WITHIN_S = 2.0
LINE = re.compile(r"warp-rt: (interrupted|terminated) after (\d+) of (\d+) samples(.*)")


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=str(ROOT))


class _Lines:
    """Unbuffered line reader of a subprocess pipe (a buffered one would hide lines from the wait loop)."""

    def __init__(self, pipe):
        self.fd, self.buf = pipe.fileno(), b""

    def line(self) -> str | None:
        while b"\n" not in self.buf:
            chunk = os.read(self.fd, 4096)
            if not chunk:
                return None
            self.buf += chunk
        line, _, self.buf = self.buf.partition(b"\n")
        return line.decode()

    def rest(self) -> list[str]:
        out = []
        while (line := self.line()) is not None:
            out.append(line)
        if self.buf:
            out.append(self.buf.decode())
        return out


def _interrupt_render(tmp_path: Path, signum: int, *extra: str) -> tuple[int, float, list[str]]:
    """Start a path render, signal it after its first finished pass; (exit code, seconds to exit, stderr lines after)."""
    cmd = [sys.executable, "-m", "warp_rt.cli", "render", STAGE, "-o", str(tmp_path / "out.exr"), "--width", "96",
           "--height", "64", "--integrator", "path", "--spp", str(SPP), "--aov", "distance_to_camera", "--log-progress", *extra]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, env=_env())
    reader = _Lines(proc.stderr)
    try:
        while True:
            line = reader.line()
            assert line is not None, "the render ended before reporting progress"
            if line.startswith("warp-rt: compil"):  # a cold kernel cache announces its compile first
                continue
            m = re.match(r"warp-rt: progress: (\d+) of", line)
            assert m, f"unexpected stderr line before the signal: {line!r}"
            if int(m.group(1)) > 0:
                break
        start = time.perf_counter()
        proc.send_signal(signum)
        rest = reader.rest()
        proc.wait(timeout=30)
        elapsed = time.perf_counter() - start
    finally:
        if proc.poll() is None:
            proc.kill()
    after = [line for line in rest if not line.startswith("warp-rt: progress:")]
    return proc.returncode, elapsed, after


@pytest.mark.subprocess
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_mid_render_exits_cleanly_without_output(tmp_path, signum):
    code, elapsed, lines = _interrupt_render(tmp_path, signum)
    assert code == 128 + signum, "\n".join(lines)
    assert elapsed < EXIT_WITHIN_S, f"took {elapsed:.2f} s to exit"
    assert len(lines) == 1, lines
    m = LINE.fullmatch(lines[0])
    assert m, lines[0]
    assert m.group(1) == ("interrupted" if signum == signal.SIGINT else "terminated")
    assert 1 <= int(m.group(2)) < SPP and int(m.group(3)) == SPP
    assert m.group(4) == " (no output written)"
    assert list(tmp_path.iterdir()) == []  # no EXR, no sidecar, no temporary


@pytest.mark.subprocess
def test_keep_partial_writes_the_finished_samples(tmp_path):
    code, elapsed, lines = _interrupt_render(tmp_path, signal.SIGTERM, "--keep-partial", "--float")
    assert code == 143 and elapsed < EXIT_WITHIN_S, (code, elapsed, lines)
    assert len(lines) == 1 and LINE.fullmatch(lines[0]), lines
    out = tmp_path / "out.exr"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.exr"]  # no temporaries
    header = read_exr_header(out)
    n = int(header["samplesTaken"])
    assert 1 <= n <= SPP and header["partial"] == 1
    assert f"wrote {out} ({n} spp)" in lines[0]
    # the passes hold 1, 2, 4, ... samples: n is a sum of whole passes, 2^k - 1
    assert (n + 1) & n == 0
    partial = read_exr(out)
    full = warp_rt.render(warp_rt.load_stage(STAGE), warp_rt.RenderSettings(
        width=96, height=64, integrator="path", spp=n, aovs=("distance_to_camera",)))
    for i, c in enumerate("RGBA"):
        np.testing.assert_array_equal(partial[c], full.beauty[..., i])
    np.testing.assert_array_equal(partial["distance_to_camera.Z"], full.aovs["distance_to_camera"])


@pytest.mark.subprocess
def test_watchdog_ends_a_process_stuck_in_native_code(tmp_path):
    """The main thread blocked in C (here libc ``system("sleep 5")``, which retries its wait on EINTR, like a
    kernel compile or launch) never runs Python's handler: the watcher thread must end the process after the
    grace period with the same line and code, and remove the pending atomic temporary."""
    script = textwrap.dedent(f"""
        import ctypes, sys
        from warp_rt.output.atomic import atomic_write
        from warp_rt.rendering.interrupt import report_progress, signals_as_interrupts
        with signals_as_interrupts(), atomic_write({str(tmp_path / "x.exr")!r}) as tmp:
            report_progress(3, 10, "samples")
            system = ctypes.CDLL(None).system
            sys.stdout.flush()
            system(b"echo ready; exec sleep 5 </dev/null >/dev/null 2>&1")  # 'ready' comes from inside system()
        print("not reached", flush=True)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env())
    try:
        assert proc.stdout.readline().strip() == b"ready"
        start = time.perf_counter()
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
        elapsed = time.perf_counter() - start
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err.decode()
    assert elapsed < EXIT_WITHIN_S
    assert err.decode().splitlines() == ["warp-rt: terminated after 3 of 10 samples (no output written)"]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("integrator", ["raycast", "whitted"])
def test_keep_partial_works_for_every_integrator(monkeypatch, integrator):
    """Every integrator renders in passes (the camera-kernel shell): interrupted after the passes of 1 + 2
    samples, ``Interrupted.partial`` is the Film a 3-spp render gives, bit for bit."""
    from warp_rt.rendering import interrupt

    def interrupt_after_three(done, total, unit):
        if done >= 3:
            raise KeyboardInterrupt

    scene = warp_rt.load_stage(STAGE)
    settings = dict(width=32, height=24, integrator=integrator)
    full = warp_rt.render(scene, warp_rt.RenderSettings(spp=3, **settings))
    monkeypatch.setattr(interrupt, "report_progress", interrupt_after_three)
    with pytest.raises(interrupt.Interrupted) as info:
        warp_rt.render(scene, warp_rt.RenderSettings(spp=64, keep_partial=True, **settings))
    partial = info.value.partial
    assert partial is not None and partial.metadata["samplesTaken"] == 3 and partial.metadata["partial"] == 1
    np.testing.assert_array_equal(partial.beauty, full.beauty)


@pytest.mark.subprocess
def test_sigterm_to_a_dataset_job_keeps_finished_items_and_a_consistent_manifest(tmp_path):
    import json

    from datasets_helpers import JOB_TOML, write_job

    from warp_rt.datasets.manifest import complete

    job = write_job(str(tmp_path), JOB_TOML.replace("seeds = [0, 1]", "seeds = [0, 1, 2, 3, 4, 5, 6, 7]"))  # 32 items
    out = tmp_path / "out"
    manifest = out / "manifest.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "warp_rt.cli", "dataset", job, "--out", str(out), "--workers", "1"],
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, env=_env())
    try:
        deadline = time.monotonic() + 300
        while not (manifest.exists() and manifest.read_text().count("\n") >= 1):
            assert proc.poll() is None and time.monotonic() < deadline, "the job ended before its first item"
            time.sleep(0.1)
        proc.send_signal(signal.SIGTERM)
        err = proc.stderr.read().decode()
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143
    lines = err.strip().splitlines()
    assert len(lines) == 1, lines
    m = re.fullmatch(r"warp-rt: terminated after (\d+) of 32 items: finished items and manifest.jsonl kept in (.*) "
                     r"\(--resume continues\)", lines[0])
    assert m and m.group(2) == str(out), lines[0]
    records = [json.loads(line) for line in manifest.read_text().splitlines()]  # every line whole
    assert len(records) >= 1 and all(r["status"] == "done" and complete(r, str(out)) for r in records)
    assert not [p for p in out.rglob("*.tmp")]


def _stderr_lines(capsys) -> list[str]:
    """What the command wrote to stderr, less the compile notices a cold kernel cache prints first (CI's is cold)."""
    return [line for line in capsys.readouterr().err.splitlines() if not line.startswith("warp-rt: compil")]


def test_a_signal_a_library_turns_into_another_error_still_interrupts(tmp_path, monkeypatch, capsys):
    """numpy turns an exception raised inside its ctypes-to-dtype conversion (``wp.array`` of the scene
    struct, made at every pass) into ``ValueError: cannot create an OBJECT array``; a SIGTERM landing there
    was a traceback and exit code 1.  Here the second pass's launch receives the signal inside such a
    conversion: the command still ends as terminated (143, one line, no output) and --keep-partial keeps the
    first pass; an error of its own, with no signal, still propagates."""
    from warp_rt.cli import commands as cli
    from warp_rt.rendering.integrators import shell

    real = shell.launch_samples

    def launch_swallowing_a_signal(*args, **kw):
        if args[9] > 0:  # start: the second pass
            try:
                os.kill(os.getpid(), signal.SIGTERM)  # the handler raises Interrupted right here
                time.sleep(1.0)
            except BaseException as exc:
                raise ValueError("cannot create an OBJECT array from memory buffer") from exc
        return real(*args, **kw)

    monkeypatch.setattr(shell, "launch_samples", launch_swallowing_a_signal)
    out = tmp_path / "out.exr"
    argv = ["render", STAGE, "-o", str(out), "--width", "16", "--height", "12", "--integrator", "path",
            "--spp", "8", "--float"]
    assert cli.main(argv) == 143
    assert _stderr_lines(capsys) == ["warp-rt: terminated after 1 of 8 samples (no output written)"]
    assert not out.exists()
    assert cli.main([*argv, "--keep-partial"]) == 143
    assert _stderr_lines(capsys) == [f"warp-rt: terminated after 1 of 8 samples: wrote {out} (1 spp)"]
    assert read_exr_header(out)["samplesTaken"] == 1

    def launch_failing(*args, **kw):
        raise ValueError("an error of its own")

    monkeypatch.setattr(shell, "launch_samples", launch_failing)
    with pytest.raises(ValueError, match="of its own"):
        cli.main(argv)
