"""One writer per run folder: a run holds an flock on run.lock while it trains.

The processes that hold a folder in these tests are stopped (SIGSTOP) once they hold it, so
that the other process meets a held lock however slow this machine is.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from kill_testlib import RESUME_ENV, stop_mid_training, train_command
from vias.train.folder import LOCK_NAME, NONDETERMINISTIC_COLUMNS, RunBusy, RunFolder
from vias.train.loop import train

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="flock is POSIX")

HOLD = ("import sys; from vias.train.folder import RunFolder; "
        "hold = RunFolder(sys.argv[1]).hold(); hold.__enter__(); print('held', flush=True); "
        "sys.stdin.read()")


def comparable(out: Path) -> list[dict[str, str]]:
    rows = RunFolder(out).read_metrics()
    return [{k: v for k, v in row.items() if k not in NONDETERMINISTIC_COLUMNS} for row in rows]


@contextlib.contextmanager
def held_by_another_process(folder: Path):
    """A process (not this one) holding ``folder``'s lock; yields its pid."""
    process = subprocess.Popen([sys.executable, "-c", HOLD, str(folder)], env=RESUME_ENV,
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline().strip() == "held"
        yield process.pid
    finally:
        process.kill()
        process.wait()


def _end(*processes: subprocess.Popen) -> None:
    for process in processes:
        with contextlib.suppress(ProcessLookupError):
            process.send_signal(signal.SIGKILL)
        process.wait()


def test_the_lock_is_reentrant_in_a_process_and_names_its_holder(tmp_path):
    folder = RunFolder(tmp_path / "run")
    assert folder.holder() is None
    with folder.hold():
        with folder.hold():  # a sweep worker holds it around train, which holds it too
            assert folder.holder()[0] == os.getpid()
        assert folder.lock_path.read_text().split()[0] == str(os.getpid())
    assert folder.holder() is None
    assert folder.lock_path.read_text() == ""  # the next holder writes its own pid
    with folder.hold():  # and it can be taken again
        pass


def test_a_folder_held_elsewhere_is_refused_with_the_holders_pid(tmp_path, tiny):
    out = tmp_path / "run"
    with held_by_another_process(out) as pid:
        assert RunFolder(out).holder()[0] == pid
        with pytest.raises(RunBusy) as caught:
            train(tiny(steps=80), out, quiet=True)
        assert caught.value.pid == pid
        message = str(caught.value)
        assert str(out) in message and f"pid {pid}" in message and "\n" not in message
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]  # nothing written
    train(tiny(steps=80), out, quiet=True)  # the holder is gone: its lock went with it
    assert RunFolder(out).finished


def test_a_lock_file_alone_is_not_a_foreign_folder(tmp_path, tiny):
    out = tmp_path / "run"
    out.mkdir()
    (out / LOCK_NAME).write_text("12345 somewhere\n")  # left by a killed run
    train(tiny(steps=80), out, quiet=True)
    assert RunFolder(out).finished


def test_a_second_train_is_refused_and_a_killed_holder_resumes(tmp_path, tiny):
    """train/train, then kill -9 of the holder: no stale lock, and the rerun resumes to the
    metrics of a run never interrupted."""
    config = tiny(steps=400, checkpoint_every=60, eval_every=100)
    reference = tmp_path / "reference"
    train(config, reference, quiet=True)
    out = tmp_path / "run"
    holder = stop_mid_training(train_command(out, config), out)
    try:
        checkpoint = (out / "checkpoint.pt").stat().st_mtime_ns
        second = subprocess.run(train_command(out, config), env=RESUME_ENV,
                                capture_output=True, text=True, timeout=120)
        assert second.returncode == 2, second.stderr
        assert second.stderr.strip() == (
            f"vias train: error: {out} is being trained by another process (pid "
            f"{holder.pid}); wait for it to end or stop it, then rerun: the run resumes "
            "from its last checkpoint")
        assert (out / "checkpoint.pt").stat().st_mtime_ns == checkpoint
    finally:
        _end(holder)  # kill -9
    assert (out / LOCK_NAME).read_text().split()[0] == str(holder.pid)  # what it left
    assert RunFolder(out).holder() is None  # but the kernel dropped its lock
    again = subprocess.run(train_command(out, config), env=RESUME_ENV, capture_output=True,
                           text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert comparable(out) == comparable(reference)
