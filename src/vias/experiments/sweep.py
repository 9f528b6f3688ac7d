"""Run a sweep: every run of a grid that has not finished, one run per worker process.

    summary = run_sweep(SweepSpec.create(tasks="setup-table", methods="tdqn,tdqn-vias",
                                         seeds="0-2", steps=5000), "runs/", workers=2)

Each run is ``vias.train.loop.train`` into its own folder (see ``vias.experiments.grid``),
so a rerun skips finished runs (``result.json``), resumes interrupted ones from their
checkpoint and starts the rest. A failing run is reported with its error and does not
stop the others. A run that another process is training (its folder's lock is held: a
second sweep over the same folder, a `vias train`, a retried job) is skipped and reported
as running elsewhere, so two sweeps over one folder share its runs, each trained once. The
sweep's root gets:

- ``sweep.json``: the resolved grid, the command that runs it, the expected run folders
  (every sweep run into that root is kept, so the report knows what is missing);
- ``sweep-log.jsonl``: one line per finished or failed run (time, run, outcome, error).

Backends: ``local`` (default), a ``concurrent.futures.ProcessPoolExecutor`` with the
``spawn`` start method and one fresh process per run (a crash or a leak stays in its
run); ``ray``, the same work as Ray tasks (``pip install 'vias[ray]'``) on a local Ray
instance or on the cluster at ``address`` (the output folder must then be on a file
system that every node sees). Workers use one torch thread each.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vias.experiments.grid import RunSpec, SweepSpec, expand_parts

if TYPE_CHECKING:
    from vias.train.folder import RunFolder

SWEEP_FILE = "sweep.json"
LOG_FILE = "sweep-log.jsonl"
CRASH_RETRIES = 2  # a run whose worker process dies is tried again this many times
BACKENDS = ("local", "ray")
PARENT_POLL_SECONDS = 1.0  # how often a local worker checks that its sweep still runs
VIS_SHARE_FOLDER = "vis-share"  # VIS pre-trainings shared by the runs of a sweep


# -- the work of one process ------------------------------------------------------------
def init_worker() -> None:
    """Set up a worker process: one torch thread (the sweep's parallelism is processes)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("MKL_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)


def init_local_worker(sweep_pid: int) -> None:
    """A local pool's worker: ``init_worker``, and exit when the sweep process is gone.

    A sweep killed outright (SIGKILL, or SIGTERM before Python can react) cannot stop its
    workers; without this they would train on, and a restarted sweep would start a second
    process on the same run folder. The run resumes from its last checkpoint instead.
    """
    init_worker()

    def watch() -> None:
        while os.getppid() == sweep_pid:
            time.sleep(PARENT_POLL_SECONDS)
        os._exit(1)

    threading.Thread(target=watch, name="vias-parent-watch", daemon=True).start()


def execute_run(config: dict[str, Any], folder: str) -> dict[str, Any]:
    """Train (or resume) one run into ``folder``; never raises: the outcome is a dict
    (status ``done``, ``failed``, ``elsewhere`` when another process holds the folder, or
    ``finished`` when another process finished it since the sweep looked)."""
    started = time.perf_counter()
    try:
        init_worker()
        from vias.train.config import RunConfig
        from vias.train.folder import RunBusy, RunFolder
        from vias.train.loop import train

        run_folder = RunFolder(folder)
        try:
            with run_folder.hold():  # train holds it too; finished is read under the lock
                if run_folder.finished:
                    return {"status": "finished", "seconds": time.perf_counter() - started}
                result = train(RunConfig.from_dict(config), folder, quiet=True)
        except RunBusy as busy:
            return {"status": "elsewhere", "pid": busy.pid, "error": str(busy),
                    "seconds": time.perf_counter() - started}
        final = result.metrics[-1] if result.metrics else {}
        return {
            "status": "done",
            "resumed_from": result.resumed_from,
            "step": _number(final.get("step")),
            "success_rate": _number(final.get("success_rate")),
            "seconds": time.perf_counter() - started,
        }
    except Exception as error:
        return {
            "status": "failed",
            "error": f"{type(error).__name__}: {error}",
            "traceback": traceback.format_exc(limit=8),
            "seconds": time.perf_counter() - started,
        }


def _number(value: Any) -> float | None:
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


# -- progress ---------------------------------------------------------------------------
@dataclass
class SweepStatus:
    total: int
    skipped: int = 0
    done: int = 0
    failed: int = 0
    running: int = 0
    pending: int = 0
    elsewhere: int = 0
    eta_seconds: float | None = None

    def line(self) -> str:
        eta = "?" if self.eta_seconds is None else format_duration(self.eta_seconds)
        finished = self.skipped + self.done
        elsewhere = f"{self.elsewhere} running elsewhere, " if self.elsewhere else ""
        return (f"{finished}/{self.total} done ({self.skipped} skipped), {self.running} running, "
                f"{elsewhere}{self.failed} failed, ETA {eta}")


@dataclass
class SweepEvent:
    kind: str  # "skip", "start", "done", "fail", "retry", "elsewhere"
    run: RunSpec
    status: SweepStatus
    outcome: dict[str, Any] = field(default_factory=dict)

    def line(self) -> str:
        outcome = self.outcome
        if self.kind == "done":
            what = "resumed+done" if outcome.get("resumed_from") is not None else "done"
            success = outcome.get("success_rate")
            detail = f"success {success:.2f}, " if success is not None else ""
            detail += format_duration(outcome.get("seconds") or 0.0)
        elif self.kind == "fail":
            what, detail = "FAILED", outcome.get("error", "")
        elif self.kind == "retry":
            what, detail = "crashed", f"{outcome.get('error', '')}; trying again"
        elif self.kind == "skip":
            what, detail = "finished", "skipped"
        elif self.kind == "elsewhere":
            pid = outcome.get("pid")
            what = "elsewhere"
            detail = "running elsewhere" + (f" (pid {pid})" if pid is not None else "")
            detail += ", skipped"
        else:
            what, detail = "start", "resuming" if outcome.get("resume") else ""
        detail = f"  {detail}" if detail else ""
        return f"[{self.status.line()}] {what:<12} {self.run.path}{detail}"


def format_duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"


@dataclass
class SweepSummary:
    root: Path
    total: int
    skipped: list[str] = field(default_factory=list)
    done: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)  # run path -> error
    elsewhere: dict[str, int | None] = field(default_factory=dict)  # run path -> holder pid
    outcomes: dict[str, dict[str, Any]] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """Nothing failed (runs that another process trains are not this sweep's failures)."""
        return not self.failed

    def line(self) -> str:
        elsewhere = (f"{len(self.elsewhere)} running elsewhere (skipped), "
                     if self.elsewhere else "")
        return (f"sweep {self.root}: {len(self.done)} run(s) done now, {len(self.skipped)} "
                f"already finished, {elsewhere}{len(self.failed)} failed, of {self.total}, "
                f"in {format_duration(self.seconds)}")


def merge_summaries(root: Path, summaries: Sequence[SweepSummary], seconds: float
                    ) -> SweepSummary:
    """One summary of several sweeps into the same root (a plan run part by part)."""
    merged = SweepSummary(Path(root), sum(s.total for s in summaries), seconds=seconds)
    for summary in summaries:
        merged.skipped += summary.skipped
        merged.done += summary.done
        merged.failed.update(summary.failed)
        merged.elsewhere.update(summary.elsewhere)
        merged.outcomes.update(summary.outcomes)
    return merged


Progress = Callable[[SweepEvent], None]


# -- the sweep ----------------------------------------------------------------------------
def sweep_root(spec: SweepSpec, out: str | Path) -> Path:
    return Path(out) / spec.name if spec.name else Path(out)


def run_sweep(
    spec: SweepSpec | Sequence[SweepSpec],
    out: str | Path,
    *,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    progress: Progress | None = None,
    command: str | None = None,
    config_file: str | None = None,
    runs: Sequence[RunSpec] | None = None,
) -> SweepSummary:
    """Run every unfinished run of ``spec`` (or the given subset ``runs``) under ``out``.

    ``spec`` may be several sweeps into one folder (a file's ``[[part]]`` tables, a plan of
    ``vias reproduce``): they run as one job, seed-major across the parts, with one count
    and one ETA, and each is recorded in ``sweep.json``."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}: use {' or '.join(BACKENDS)}")
    started = time.perf_counter()
    parts = [spec] if isinstance(spec, SweepSpec) else list(spec)
    root = sweep_root(parts[0], out)
    runs = list(expand_parts(parts) if runs is None else runs)
    chosen = {run.path for run in runs}
    root.mkdir(parents=True, exist_ok=True)
    for part in parts:  # the report knows every run of the job from the start
        part_runs = [run for run in part.expand() if run.path in chosen]
        record_sweep(root, part, part_runs, command or part.command(out), config_file)
    scheduler = _Scheduler(root, runs, progress)
    scheduler.triage()
    if scheduler.queue:
        if backend == "ray":
            _run_ray(scheduler, workers, address)
        else:
            _run_local(scheduler, workers)
    summary = scheduler.summary
    summary.seconds = time.perf_counter() - started
    return summary


class _Scheduler:
    """What is left to do, the counters, and the events (shared by the backends)."""

    def __init__(self, root: Path, runs: list[RunSpec], progress: Progress | None):
        self.root = root
        self.runs = runs
        self.progress = progress
        self.queue: deque[RunSpec] = deque()
        self.crashes: dict[str, int] = {}
        self.summary = SweepSummary(root, len(runs))
        self.status = SweepStatus(total=len(runs))
        self.run_seconds: list[float] = []
        self.workers = 1

    def folder(self, run: RunSpec) -> Path:
        return self.root / run.path

    def triage(self) -> None:
        """Skip finished runs; fail at once those whose config is invalid or clashes."""
        from vias.train.folder import RunFolder, RunFolderError

        for run in self.runs:
            folder = RunFolder(self.folder(run))
            if run.config.vis_share is None:  # VIS and VIAS of one seed pre-train once
                run.config.vis_share = str((self.root / VIS_SHARE_FOLDER).resolve())
            try:
                run.config.validate()
                if folder.config_path.is_file():
                    folder.prepare(run.config)  # only checks that the saved config matches
            except (RunFolderError, ValueError, TypeError) as error:
                self.fail(run, {"status": "failed", "error": f"{type(error).__name__}: {error}"})
                continue
            if not self._done_or_held(run, folder):
                self.queue.append(run)
        self.status.pending = len(self.queue)

    def _done_or_held(self, run: RunSpec, folder: RunFolder) -> bool:
        """Whether ``run`` is finished (skipped) or another process trains it (elsewhere)."""
        if folder.finished:
            self.skip(run)
        elif (holder := folder.holder()) is not None:
            self.elsewhere(run, {"status": "elsewhere", "pid": holder[0]})
        else:
            return False
        return True

    def skip(self, run: RunSpec) -> None:
        self.summary.skipped.append(run.path)
        self.status.skipped += 1
        self.emit("skip", run, {})

    def elsewhere(self, run: RunSpec, outcome: dict[str, Any]) -> None:
        """Another process trains ``run``: leave it to that process."""
        self.summary.elsewhere[run.path] = outcome.get("pid")
        self.status.elsewhere += 1
        self.emit("elsewhere", run, outcome)

    def finished_elsewhere(self) -> None:
        """Runs left to another process that it has finished since count as finished here
        (skipped), so the progress line counts every finished run of the folder."""
        from vias.train.folder import RunFolder

        for path in list(self.summary.elsewhere):
            if RunFolder(self.root / path).finished:
                del self.summary.elsewhere[path]
                self.summary.skipped.append(path)
                self.status.elsewhere -= 1
                self.status.skipped += 1

    def next_run(self) -> RunSpec | None:
        """The next queued run to start, looked at again: a run that another process has
        finished or holds since the triage is skipped here rather than started."""
        from vias.train.folder import RunFolder

        self.finished_elsewhere()
        while self.queue:
            run = self.queue.popleft()
            folder = RunFolder(self.folder(run))
            self.status.pending -= 1
            if not self._done_or_held(run, folder):
                self.start(run, resume=folder.has_checkpoint)
                return run
        return None

    # -- events -------------------------------------------------------------------------
    def start(self, run: RunSpec, resume: bool) -> None:
        self.status.running += 1
        self.emit("start", run, {"resume": resume})

    def finish(self, run: RunSpec, outcome: dict[str, Any]) -> None:
        self.status.running -= 1
        self.finished_elsewhere()
        if outcome.get("status") == "elsewhere":
            self.elsewhere(run, outcome)
        elif outcome.get("status") == "finished":  # by another process, since the triage
            self.skip(run)
        elif outcome.get("status") == "done":
            self.summary.done.append(run.path)
            self.summary.outcomes[run.path] = outcome
            self.status.done += 1
            self.run_seconds.append(float(outcome.get("seconds") or 0.0))
            self._update_eta()
            self.log(run, outcome)
            self.emit("done", run, outcome)
        else:
            self.fail(run, outcome)

    def crashed(self, run: RunSpec, error: str) -> None:
        """The worker process of ``run`` died: try again later, or give up."""
        count = self.crashes[run.path] = self.crashes.get(run.path, 0) + 1
        if count > CRASH_RETRIES:
            self.finish(run, {"status": "failed", "error": f"worker process died ({error})"})
            return
        self.status.running -= 1
        self.status.pending += 1
        self.queue.append(run)
        self.emit("retry", run, {"error": f"worker process died ({error})"})

    def fail(self, run: RunSpec, outcome: dict[str, Any]) -> None:
        if run.path in self.summary.failed:
            return
        self.summary.failed[run.path] = outcome.get("error", "failed")
        self.summary.outcomes[run.path] = outcome
        self.status.failed += 1
        self._update_eta()
        self.log(run, outcome)
        self.emit("fail", run, outcome)

    def _update_eta(self) -> None:
        left = self.status.pending + self.status.running
        if not self.run_seconds:
            self.status.eta_seconds = None if left else 0.0
            return
        mean = sum(self.run_seconds) / len(self.run_seconds)
        parallel = max(1, min(self.workers, left)) if left else 1
        self.status.eta_seconds = mean * (self.status.pending + 0.5 * self.status.running) / (
            parallel
        )

    def emit(self, kind: str, run: RunSpec, outcome: dict[str, Any]) -> None:
        if self.progress is not None:
            status = SweepStatus(**vars(self.status))
            self.progress(SweepEvent(kind, run, status, dict(outcome)))

    def log(self, run: RunSpec, outcome: dict[str, Any]) -> None:
        entry = {
            "time": _now(),
            "run": run.path,
            "status": outcome.get("status"),
            "error": outcome.get("error"),
            "success_rate": outcome.get("success_rate"),
            "resumed_from": outcome.get("resumed_from"),
            "seconds": outcome.get("seconds"),
        }
        if outcome.get("traceback"):
            entry["traceback"] = outcome["traceback"]
        with open(self.root / LOG_FILE, "a", encoding="utf-8") as handle:
            handle.write(json.dumps(entry, default=str) + "\n")


def _run_local(scheduler: _Scheduler, workers: int | None) -> None:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    workers = max(1, workers or os.cpu_count() or 1)
    scheduler.workers = workers
    context = multiprocessing.get_context("spawn")
    while scheduler.queue:
        broken = False
        pool = ProcessPoolExecutor(
            max_workers=min(workers, len(scheduler.queue)),
            mp_context=context,
            initializer=init_local_worker,
            initargs=(os.getpid(),),
            max_tasks_per_child=1,
        )
        in_flight: dict[Any, RunSpec] = {}
        try:
            while (scheduler.queue or in_flight) and not broken:
                while len(in_flight) < workers and (run := scheduler.next_run()):
                    future = pool.submit(
                        execute_run, run.config.to_dict(), str(scheduler.folder(run))
                    )
                    in_flight[future] = run
                if not in_flight:  # what was left had been finished or taken elsewhere
                    break
                finished, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                for future in finished:
                    run = in_flight.pop(future)
                    try:
                        outcome = future.result()
                    except BrokenProcessPool as error:
                        broken = True
                        scheduler.crashed(run, str(error) or "broken process pool")
                    except Exception as error:
                        scheduler.finish(run, {"status": "failed",
                                               "error": f"{type(error).__name__}: {error}"})
                    else:
                        scheduler.finish(run, outcome)
            if broken:  # the other runs of the broken pool died with it
                for future, run in list(in_flight.items()):
                    try:
                        outcome = future.result()
                    except Exception as error:
                        scheduler.crashed(run, str(error) or "broken process pool")
                    else:
                        scheduler.finish(run, outcome)
                in_flight.clear()
        except BaseException:  # interrupted: stop the workers too (runs resume later)
            workers_now = list(getattr(pool, "_processes", {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for process in workers_now:
                process.terminate()
            raise
        pool.shutdown(wait=True)


def import_ray():
    try:
        import ray
    except ImportError:
        raise RuntimeError(
            "the ray backend needs Ray: pip install 'vias[ray]' (or pip install ray)"
        ) from None
    return ray


def _run_ray(scheduler: _Scheduler, workers: int | None, address: str | None) -> None:
    ray = import_ray()
    started_here = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False,
                     log_to_driver=False)
        started_here = True
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1)) or 1
        workers = max(1, workers or cpus)
        scheduler.workers = workers
        remote = ray.remote(num_cpus=1, max_retries=0)(execute_run)
        in_flight: dict[Any, RunSpec] = {}
        while scheduler.queue or in_flight:
            while len(in_flight) < workers and (run := scheduler.next_run()):
                ref = remote.remote(run.config.to_dict(), str(scheduler.folder(run).resolve()))
                in_flight[ref] = run
            if not in_flight:
                break
            ready, _ = ray.wait(list(in_flight), num_returns=1)
            for ref in ready:
                run = in_flight.pop(ref)
                try:
                    outcome = ray.get(ref)
                except ray.exceptions.WorkerCrashedError as error:
                    scheduler.crashed(run, type(error).__name__)
                except ray.exceptions.RayError as error:
                    scheduler.finish(run, {"status": "failed",
                                           "error": f"{type(error).__name__}: {error}"})
                else:
                    scheduler.finish(run, outcome)
    finally:
        if started_here:
            ray.shutdown()


# -- sweep.json -----------------------------------------------------------------------------
def _now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def read_sweep_record(root: str | Path) -> dict[str, Any] | None:
    path = Path(root) / SWEEP_FILE
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("sweeps"), list) else None


def record_sweep(
    root: str | Path,
    spec: SweepSpec,
    runs: Sequence[RunSpec],
    command: str,
    config_file: str | None = None,
) -> None:
    """Add this sweep to ``root/sweep.json`` (a sweep already there is updated, not repeated)."""
    from vias import __version__
    from vias.train.checkpoint import write_text_atomic

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    record = read_sweep_record(root) or {"format": 1, "sweeps": []}
    entry = {
        "grid": spec.to_dict(),
        "command": command,
        "config_file": config_file,
        "runs": [run.describe() for run in runs],
        "vias": __version__,
        "updated": _now(),
    }
    for index, old in enumerate(record["sweeps"]):
        if old.get("grid") == entry["grid"]:
            entry["created"] = old.get("created", entry["updated"])
            record["sweeps"][index] = entry
            break
    else:
        entry["created"] = entry["updated"]
        record["sweeps"].append(entry)
    write_text_atomic(root / SWEEP_FILE, json.dumps(record, indent=2, default=str) + "\n")


def expected_runs(root: str | Path) -> list[dict[str, Any]]:
    """The runs that the sweeps recorded in ``root/sweep.json`` expect (deduplicated)."""
    record = read_sweep_record(root)
    if record is None:
        return []
    seen: dict[str, dict[str, Any]] = {}
    for sweep in record["sweeps"]:
        for run in sweep.get("runs", []):
            if isinstance(run, dict) and "path" in run:
                seen.setdefault(run["path"], run)
    return list(seen.values())


def read_log(root: str | Path) -> dict[str, dict[str, Any]]:
    """The last logged outcome of each run of ``root/sweep-log.jsonl``."""
    path = Path(root) / LOG_FILE
    last: dict[str, dict[str, Any]] = {}
    if not path.is_file():
        return last
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(entry, dict) and "run" in entry:
            last[entry["run"]] = entry
    return last


__all__ = [
    "BACKENDS",
    "LOG_FILE",
    "SWEEP_FILE",
    "SweepEvent",
    "SweepStatus",
    "SweepSummary",
    "execute_run",
    "expected_runs",
    "format_duration",
    "import_ray",
    "init_worker",
    "merge_summaries",
    "read_log",
    "read_sweep_record",
    "record_sweep",
    "run_sweep",
    "sweep_root",
]
