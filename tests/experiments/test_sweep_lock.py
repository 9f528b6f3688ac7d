"""Sweeps and the lock of each run folder: a run that another process trains is left to it.

The processes that hold a folder here are stopped (SIGSTOP) once they hold it, so that the
other process meets a held lock however slow this machine is.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from experiments_testlib import tiny_overrides

from kill_testlib import RESUME_ENV, stop_mid_training, train_command
from vias.cli import main
from vias.experiments.grid import SweepSpec
from vias.experiments.sweep import LOG_FILE, run_sweep
from vias.train.folder import LOCK_NAME

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="flock is POSIX")


def _end(*processes: subprocess.Popen) -> None:
    for process in processes:
        with contextlib.suppress(ProcessLookupError):
            process.send_signal(signal.SIGKILL)
        process.wait()


def test_a_sweep_skips_a_run_trained_elsewhere_and_resumes_it_later(tmp_path, tiny, capsys):
    """train/sweep: the sweep trains what nobody trains and names the rest."""
    overrides = tiny_overrides(tiny, checkpoint_every=60, eval_every=100)
    spec = SweepSpec.create(tasks="setup-table", methods="tdqn", seeds="0-1", steps=400,
                            overrides=overrides)
    held, free = spec.expand()
    root = tmp_path / "runs"
    out = root / held.path
    holder = stop_mid_training(train_command(out, tiny(steps=400, checkpoint_every=60,
                                                       eval_every=100)), out)
    try:
        checkpoint = (out / "checkpoint.pt").stat().st_mtime_ns
        flags = ["sweep", "--tasks", "setup-table", "--methods", "tdqn", "--seeds", "0-1",
                 "--steps", "400", "--out", str(root), "--dry-run"]
        for name, value in overrides.items():
            flags += ["--set", f"{name}={value}"]
        assert main(flags) == 0
        listed = capsys.readouterr().out
        assert f"elsewhere {held.path}  (running elsewhere, pid {holder.pid})" in listed
        assert "2 run(s) under" in listed and "1 running elsewhere, 0 to resume, 1 to start" \
            in listed
        events = []
        summary = run_sweep(spec, root, workers=1, progress=events.append)
        assert summary.done == [free.path] and not summary.failed
        assert summary.elsewhere == {held.path: holder.pid}
        assert "1 running elsewhere (skipped)" in summary.line()
        assert summary.ok
        (event,) = [e for e in events if e.kind == "elsewhere"]
        assert f"running elsewhere (pid {holder.pid})" in event.line()
        assert (out / "checkpoint.pt").stat().st_mtime_ns == checkpoint  # not touched
    finally:
        _end(holder)
    again = run_sweep(spec, root, workers=1)
    assert again.done == [held.path] and again.skipped == [free.path]
    assert again.outcomes[held.path]["resumed_from"] is not None


def _lock_pid(lock: Path) -> int | None:
    words = lock.read_text().split() if lock.is_file() else []
    return int(words[0]) if words else None


def test_two_sweeps_over_one_folder_train_each_run_once(tmp_path, tiny):
    """sweep/sweep and sweep/train: the second sweep trains only the run that the first is
    not training, the first then finds it finished, and `vias train` on the run the first
    sweep trains is refused with its worker's pid."""
    root = tmp_path / "runs"
    overrides = tiny_overrides(tiny, checkpoint_every=60, eval_every=100)
    spec = SweepSpec.create(tasks="setup-table", methods="tdqn", seeds="0-1", steps=400,
                            overrides=overrides)
    first_run, second_run = spec.expand()
    command = [sys.executable, "-m", "vias", "sweep", "--tasks", "setup-table", "--methods",
               "tdqn", "--seeds", "0-1", "--steps", "400", "--workers", "1", "--out", str(root)]
    for name, value in overrides.items():
        command += ["--set", f"{name}={value}"]
    first = subprocess.Popen(command, env=RESUME_ENV, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    worker = None
    try:
        lock = root / first_run.path / LOCK_NAME
        checkpoints = root / first_run.path / "checkpoint.prev.pt"
        deadline = time.monotonic() + 120
        while _lock_pid(lock) is None or not checkpoints.is_file():  # training, past step 0
            assert first.poll() is None, first.stderr.read()
            assert time.monotonic() < deadline, "the first sweep did not start its run"
            time.sleep(0.05)
        worker = _lock_pid(lock)
        os.kill(worker, signal.SIGSTOP)

        second = run_sweep(spec, root, workers=1)
        assert second.elsewhere == {first_run.path: worker}
        assert second.done == [second_run.path]

        refused = subprocess.run(
            [sys.executable, "-m", "vias", "train", "--out", str(root / first_run.path),
             "--resume", "--quiet"], env=RESUME_ENV, capture_output=True, text=True,
            timeout=120)
        assert refused.returncode == 2
        assert f"(pid {worker})" in refused.stderr and len(refused.stderr.splitlines()) == 1

        os.kill(worker, signal.SIGCONT)
        out, err = first.communicate(timeout=300)
        assert first.returncode == 0, err
        assert "1 run(s) done now, 1 already finished" in out
    finally:
        if worker is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(worker, signal.SIGKILL)
        _end(first)
    log = [json.loads(line) for line in (root / LOG_FILE).read_text().splitlines()]
    trained = Counter(entry["run"] for entry in log if entry["status"] == "done")
    assert trained == {first_run.path: 1, second_run.path: 1}  # each run trained once
