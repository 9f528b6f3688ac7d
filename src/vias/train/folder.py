"""The folder of one run: config.json, metrics.csv, TensorBoard events, checkpoints,
result.json.

``result.json`` is written last, when a run has finished; its presence is what makes a
rerun into the same folder a no-op. ``checkpoint.pt`` is the latest checkpoint and
``checkpoint.prev.pt`` the one before: when the latest cannot be read, a run resumes from
the previous one (with a warning), so a damaged file costs one checkpoint's steps.

One writer per folder: a run holds an OS lock (``flock``) on ``run.lock`` while it trains
(:meth:`RunFolder.hold`), with its pid written in the file. The kernel drops the lock when
the process ends, however it ends, so a killed run leaves no stale lock; a second process
gets :class:`RunBusy`, naming the folder and the holder's pid.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

try:
    import fcntl
except ImportError:  # Windows: no flock, so no lock (a run folder has one writer by trust)
    fcntl = None  # type: ignore[assignment]

from vias.train import checkpoint as ckpt
from vias.train.checkpoint import CHECKPOINT_NAME, PREVIOUS_NAME, write_text_atomic
from vias.train.config import RunConfig

METRIC_COLUMNS = (
    "step",
    "success_rate",
    "mean_return",
    "mean_length",
    "episodes",
    "optimal_length",
    "wall_time",
    "cpu_seconds",
    "train_episodes",
    "train_success_rate",
    "loss",
    "td_loss",
    "vas_loss",
    "init_loss",
    "mean_q",
    "critic_weight",
    "vas_weight",
    "critic_agreement",
    "critic_queries",
    "critic_hits",
    "critic_failures",
    "critic_tokens",
    "critic_cost_usd",
    "critic_requests",
    "critic_unasked",
    "critic_over_budget",
    "critic_budget_left",
)
# Columns that may differ between two runs of one config: the clocks, and how many critic
# answers came from the cache (a resumed run finds the answers its first attempt stored) and
# so what was requested and paid for.
NONDETERMINISTIC_COLUMNS = ("wall_time", "cpu_seconds", "critic_hits", "critic_requests",
                            "critic_tokens", "critic_cost_usd")


LOCK_NAME = "run.lock"
# A lock held for less than this is a probe (``holder``) or a process that is exiting (a
# killed worker closes its files a moment after its sweep is gone), not a run.
LOCK_WAIT_SECONDS = 1.0


class RunFolderError(ValueError):
    """A run folder that cannot be used for this config."""


class RunBusy(RunFolderError):
    """A run folder that another process is training."""

    def __init__(self, path: Path, pid: int | None, host: str | None):
        self.path, self.pid, self.host = path, pid, host
        who = "pid unknown" if pid is None else f"pid {pid}"
        if host and host != socket.gethostname():
            who += f" on {host}"
        super().__init__(
            f"{path} is being trained by another process ({who}); wait for it to end or "
            "stop it, then rerun: the run resumes from its last checkpoint"
        )


# The locks this process holds, by resolved folder: holding is re-entrant within a process
# (a sweep worker holds its folder around ``train``, which holds it too), since a second
# flock of the same file from the same process would conflict with the first.
_HELD: dict[str, list] = {}  # folder -> [file descriptor, depth]
_HELD_GUARD = threading.Lock()


class RunFolder:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.config_path = self.path / "config.json"
        self.metrics_path = self.path / "metrics.csv"
        self.checkpoint_path = self.path / CHECKPOINT_NAME
        self.previous_checkpoint_path = self.path / PREVIOUS_NAME
        self.result_path = self.path / "result.json"
        self.events_path = self.path / "events"
        self.lock_path = self.path / LOCK_NAME
        self._latest_damaged = False

    @contextlib.contextmanager
    def hold(self) -> Iterator[None]:
        """Hold this folder's lock while the block runs (creating the folder);
        :class:`RunBusy` when another process holds it."""
        self._check_place()
        self.path.mkdir(parents=True, exist_ok=True)
        key = str(self.path.resolve())
        with _HELD_GUARD:
            held = _HELD.get(key)
            if held is not None:
                held[1] += 1
            else:
                _HELD[key] = [self._lock(), 1]
        try:
            yield
        finally:
            with _HELD_GUARD:
                held = _HELD[key]
                held[1] -= 1
                if held[1] == 0:
                    del _HELD[key]
                    _unlock(held[0])

    def holder(self) -> tuple[int | None, str | None] | None:
        """(pid, host) of the process training this folder, None when nobody is: a probe
        that takes the lock and drops it at once (or waits out a holder that is exiting)."""
        if fcntl is None or not self.lock_path.is_file():
            return None
        if str(self.path.resolve()) in _HELD:
            return os.getpid(), socket.gethostname()
        try:
            descriptor = os.open(self.lock_path, os.O_RDWR)
        except OSError:
            return None
        try:
            if not _try_lock(descriptor):
                return _read_holder(descriptor)
            fcntl.flock(descriptor, fcntl.LOCK_UN)
            return None
        finally:
            os.close(descriptor)

    def _lock(self) -> int:
        """The descriptor of the lock file, locked by this process."""
        descriptor = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        if fcntl is None:
            return descriptor
        if not _try_lock(descriptor):
            pid, host = _read_holder(descriptor)
            os.close(descriptor)
            raise RunBusy(self.path, pid, host)
        with contextlib.suppress(OSError):  # a full disk: the lock holds without the pid
            os.ftruncate(descriptor, 0)
            os.pwrite(descriptor, f"{os.getpid()} {socket.gethostname()}\n".encode(), 0)
        return descriptor

    def _check_place(self) -> None:
        """Refuse a file, or a folder of something else, before anything is written there."""
        if self.path.exists() and not self.path.is_dir():
            raise RunFolderError(f"{self.path} exists and is not a folder; use another --out")
        if (self.path.is_dir() and not self.config_path.is_file()
                and any(not _ours(p.name) for p in self.path.iterdir())):
            raise RunFolderError(
                f"{self.path} is not empty and holds no vias run (no config.json); "
                "use another --out"
            )

    @property
    def finished(self) -> bool:
        return self.result_path.is_file()

    @property
    def has_checkpoint(self) -> bool:
        """Whether a checkpoint (the latest or the previous one) is there to resume from."""
        return self.checkpoint_path.is_file() or self.previous_checkpoint_path.is_file()

    def save_checkpoint(self, payload: dict[str, Any]) -> None:
        """The new latest checkpoint; the current latest becomes the previous one, unless
        it could not be read (then the previous one, which could, is kept)."""
        ckpt.save_rotating(payload, self.checkpoint_path, self.previous_checkpoint_path,
                           keep_latest=not self._latest_damaged)
        self._latest_damaged = False

    def load_checkpoint(self, warn: Callable[[str], None] | None = None) -> dict[str, Any]:
        """The latest checkpoint that can be read; ``warn`` (default: stderr) gets one line
        when that is the previous one. :class:`CheckpointError` when none can be read."""
        warn = warn or _warn
        try:
            return ckpt.read(self.checkpoint_path)
        except ckpt.CheckpointError as error:
            latest_problem = str(error)
        try:
            saved = ckpt.read(self.previous_checkpoint_path)
        except ckpt.CheckpointError as error:
            if not self.checkpoint_path.exists() and not self.previous_checkpoint_path.exists():
                raise ckpt.CheckpointError(f"{self.path} holds no checkpoint") from None
            raise ckpt.CheckpointError(
                f"no checkpoint of {self.path} can be read: {latest_problem}, and {error}; "
                f"delete {self.path} (or use another --out) to start this run over"
            ) from None
        self._latest_damaged = True
        warn(f"warning: {latest_problem}; resuming from {self.previous_checkpoint_path} "
             f"(step {saved['step']}) instead")
        return saved

    def prepare(self, config: RunConfig) -> None:
        """Create the folder, or check that the run it holds has the same config."""
        self._check_place()
        if self.config_path.is_file():
            saved = self.saved_config()
            differences = _differences(saved.identity(), config.identity())
            if differences:
                listed = "; ".join(f"{k}: {a!r} there, {b!r} now" for k, a, b in differences)
                raise RunFolderError(
                    f"{self.path} holds a run with a different config ({listed}); "
                    "use another --out, or delete that folder to start over"
                )
            return
        self.path.mkdir(parents=True, exist_ok=True)
        write_text_atomic(self.config_path, config.to_json())

    def saved_config(self) -> RunConfig:
        """The config in config.json; :class:`RunFolderError` when it cannot be read."""
        try:
            return RunConfig.from_dict(json.loads(self.config_path.read_text(encoding="utf-8")))
        except (ValueError, TypeError, KeyError, AttributeError) as error:
            raise RunFolderError(
                f"{self.config_path} cannot be read ({error}); delete {self.path} (or use "
                "another --out) to start the run over"
            ) from None

    def write_metrics(self, rows: list[dict[str, Any]]) -> None:
        buffer = io.StringIO()
        writer = csv.DictWriter(
            buffer, fieldnames=METRIC_COLUMNS, extrasaction="ignore", lineterminator="\n"
        )
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _format(row.get(k)) for k in METRIC_COLUMNS})
        write_text_atomic(self.metrics_path, buffer.getvalue())

    def read_metrics(self) -> list[dict[str, str]]:
        if not self.metrics_path.is_file():
            return []
        with open(self.metrics_path, newline="") as handle:
            return list(csv.DictReader(handle))

    def write_json(self, path: Path, data: dict[str, Any]) -> None:
        write_text_atomic(path, json.dumps(data, indent=2, sort_keys=True, default=str))


def _ours(name: str) -> bool:
    """The lock file, or a temporary file of an atomic write (``.NAME.tmp-PID``)."""
    return name == LOCK_NAME or (name.startswith(".") and ".tmp-" in name)


def _try_lock(descriptor: int) -> bool:
    """Take the lock of ``descriptor``, waiting out a brief holder: whether it was taken."""
    deadline = time.monotonic() + LOCK_WAIT_SECONDS
    while True:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.05)


def _unlock(descriptor: int) -> None:
    with contextlib.suppress(OSError):
        os.ftruncate(descriptor, 0)  # before the unlock: the next holder writes its own pid
    if fcntl is not None:
        fcntl.flock(descriptor, fcntl.LOCK_UN)
    os.close(descriptor)


def _read_holder(descriptor: int) -> tuple[int | None, str | None]:
    """The pid and host a locked lock file names (the holder writes them just after it
    takes the lock, so an empty file is read again for a moment)."""
    for _ in range(10):
        words = os.pread(descriptor, 200, 0).decode("utf-8", "replace").split()
        if words:
            pid = int(words[0]) if words[0].isdigit() else None
            return pid, words[1] if len(words) > 1 else None
        time.sleep(0.02)
    return None, None


def _warn(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _format(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.6g}"
    return value


def _differences(saved: dict, current: dict, prefix: str = "") -> list[tuple[str, Any, Any]]:
    found = []
    for key in sorted(set(saved) | set(current)):
        a, b = saved.get(key), current.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            found += _differences(a, b, f"{prefix}{key}.")
        elif a != b:
            found.append((prefix + key, a, b))
    return found
