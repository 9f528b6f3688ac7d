"""Sweeps on worker processes: skip finished runs, resume interrupted ones, survive failures."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from experiments_testlib import tiny_overrides

from vias.cli import main
from vias.experiments.grid import SweepSpec
from vias.experiments.sweep import (
    LOG_FILE,
    SWEEP_FILE,
    _Scheduler,
    expected_runs,
    read_log,
    read_sweep_record,
    run_sweep,
)
from vias.train.config import RunConfig
from vias.train.folder import NONDETERMINISTIC_COLUMNS, RunFolder
from vias.train.loop import train


def test_failing_runs_do_not_stop_the_others(tmp_path, tiny):
    broken = tmp_path / "broken-scene.json"
    broken.write_text("{ this is not a scene")
    spec = SweepSpec.create(
        tasks="setup-table", methods="tdqn", seeds="0", steps=80,
        overrides=tiny_overrides(tiny, eval_every=40),
        vary={"scene": ["auto", str(broken), str(tmp_path / "missing.json")]},
    )
    events = []
    summary = run_sweep(spec, tmp_path / "runs", workers=2, progress=events.append)
    good, bad, missing = (run.path for run in spec.expand())
    assert summary.done == [good]
    assert set(summary.failed) == {bad, missing}
    assert "scene file not found" in summary.failed[missing]  # refused before any process
    assert summary.failed[bad]  # failed inside its worker, with the error reported
    assert RunFolder(tmp_path / "runs" / good).finished
    assert not RunFolder(tmp_path / "runs" / bad).finished
    log = read_log(tmp_path / "runs")
    assert log[bad]["status"] == "failed" and log[bad]["error"]
    assert log[good]["status"] == "done"
    kinds = [e.kind for e in events]
    assert kinds.count("fail") == 2 and kinds.count("done") == 1
    final = events[-1].status
    assert final.done + final.failed + final.skipped == final.total == 3
    assert final.running == 0 and final.pending == 0


def _metrics(folder: Path) -> list[dict[str, str]]:
    return [{k: v for k, v in row.items() if k not in NONDETERMINISTIC_COLUMNS}
            for row in RunFolder(folder).read_metrics()]


def test_interrupted_sweep_resumes_and_finished_runs_are_skipped(tmp_path, tiny):
    out = tmp_path / "runs"
    overrides = tiny_overrides(tiny, eval_every=80, checkpoint_every=80)
    spec = SweepSpec.create(tasks="setup-table", methods="tdqn", seeds="0", steps=800,
                            overrides=overrides)
    (run,) = spec.expand()
    folder = out / run.path
    command = [sys.executable, "-m", "vias", "sweep", "--tasks", "setup-table", "--methods",
               "tdqn", "--seeds", "0", "--steps", "800", "--workers", "1", "--out", str(out)]
    for name, value in overrides.items():
        command += ["--set", f"{name}={value}"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(RunFolder(folder).read_metrics()) < 3:  # evaluated at 0, 80, 160
            assert process.poll() is None, "the sweep ended before it could be interrupted"
            assert time.monotonic() < deadline, "the sweep made no progress"
            time.sleep(0.2)
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the sweep and its worker, mid-run
        process.wait()
    deadline = time.monotonic() + 60
    while RunFolder(folder).holder() is not None:  # the worker holds the run until it is gone
        assert time.monotonic() < deadline, "a killed worker kept its run folder"
        time.sleep(0.1)
    assert not RunFolder(folder).finished
    assert RunFolder(folder).checkpoint_path.is_file()  # at every moment of a save

    events = []
    summary = run_sweep(spec, out, workers=1, progress=events.append)
    assert summary.done == [run.path]
    resumed_from = summary.outcomes[run.path]["resumed_from"]
    assert resumed_from is not None and resumed_from >= 80
    assert any(e.kind == "start" and e.outcome.get("resume") for e in events)
    # nothing lost: the same metrics as a run that was never interrupted
    reference = tmp_path / "reference"
    train(RunConfig.from_dict(run.config.to_dict()), reference, quiet=True)
    assert _metrics(folder) == _metrics(reference)

    result_time = RunFolder(folder).result_path.stat().st_mtime_ns
    again = run_sweep(spec, out, workers=1)
    assert again.skipped == [run.path] and not again.done and not again.failed
    assert RunFolder(folder).result_path.stat().st_mtime_ns == result_time


def _children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="needs /proc (Linux)")
@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGKILL])
def test_a_killed_sweep_leaves_no_worker_training(tmp_path, tiny, stop):
    """Only the sweep process is signalled, not its group: its workers must stop anyway."""
    out = tmp_path / "runs"
    overrides = tiny_overrides(tiny, eval_every=80, checkpoint_every=80)
    command = [sys.executable, "-m", "vias", "sweep", "--tasks", "setup-table", "--methods",
               "tdqn", "--seeds", "0-1", "--steps", "100000", "--workers", "2", "--out",
               str(out)]
    for name, value in overrides.items():
        command += ["--set", f"{name}={value}"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                               start_new_session=True)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 120
        metrics = [out / "setup-table/tdqn/none" / f"seed{n}" / "metrics.csv" for n in (0, 1)]
        while not all(m.is_file() for m in metrics):  # both workers are training
            assert process.poll() is None, process.stderr.read().decode()
            assert time.monotonic() < deadline, "the sweep made no progress"
            time.sleep(0.2)
        workers = [pid for pid in _children(process.pid) if _alive(pid)]
        assert workers, "no worker process found"
        process.send_signal(stop)
        code = process.wait(timeout=60)
        assert code == (130 if stop == signal.SIGTERM else -signal.SIGKILL)
        deadline = time.monotonic() + 30
        while any(_alive(pid) for pid in workers):
            assert time.monotonic() < deadline, "a worker outlived its sweep"
            time.sleep(0.2)
    finally:
        for pid in [process.pid, *workers]:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGKILL)


def test_sweep_json_records_every_grid(tmp_path):
    out = tmp_path / "runs"
    first = SweepSpec.create(tasks="setup-table", methods="tdqn,tdqn-vias", critics="oracle",
                             seeds="0-1", steps=50)
    second = SweepSpec.create(tasks="turn-on-tv", methods="tdqn", seeds="0", steps=50)
    from vias.experiments.sweep import record_sweep

    record_sweep(out, first, first.expand(), first.command(out))
    record_sweep(out, first, first.expand(), first.command(out))  # the same grid again
    record_sweep(out, second, second.expand(), "custom command")
    record = read_sweep_record(out)
    assert len(record["sweeps"]) == 2
    assert record["sweeps"][0]["grid"] == first.to_dict()
    assert record["sweeps"][0]["command"].startswith("vias sweep --tasks setup-table")
    assert record["sweeps"][1]["command"] == "custom command"
    paths = {run["path"] for run in expected_runs(out)}
    assert paths == {r.path for r in first.expand()} | {r.path for r in second.expand()}


def test_cli_sweep_reports_and_skips(tmp_path, capsys, tiny):
    out = tmp_path / "runs"
    flags = ["sweep", "--tasks", "setup-table", "--methods", "tdqn", "--seeds", "0",
             "--steps", "40", "--out", str(out), "--workers", "1"]
    for name, value in tiny_overrides(tiny, eval_every=40).items():
        flags += ["--set", f"{name}={value}"]
    assert main([*flags, "--dry-run"]) == 0
    assert "new       setup-table/tdqn/none/seed0" in capsys.readouterr().out
    assert main(flags) == 0
    printed = capsys.readouterr().out
    assert "done" in printed and "setup-table/tdqn/none/seed0" in printed
    assert (out / SWEEP_FILE).is_file() and (out / LOG_FILE).is_file()
    record = json.loads((out / SWEEP_FILE).read_text())
    assert record["sweeps"][0]["runs"][0]["path"] == "setup-table/tdqn/none/seed0"
    assert main([*flags, "--quiet"]) == 0
    assert "1 already finished" in capsys.readouterr().out
    # a changed default or --set: the dry run names the runs the sweep would fail, and why
    assert main([*flags, "--set", "gamma=0.5", "--dry-run"]) == 0
    printed = capsys.readouterr().out
    assert "clash     setup-table/tdqn/none/seed0" in printed
    assert "agent.gamma: 0.9 there, 0.5 now" in printed
    assert "0 finished, 0 to resume, 0 to start, 1 with another config" in printed


def test_cli_sweep_usage_errors(tmp_path, capsys):
    assert main(["sweep", "--methods", "nope", "--out", str(tmp_path)]) == 2
    assert "unknown method" in capsys.readouterr().err
    assert main(["sweep", "--tasks", "all"]) == 2
    assert "--out is required" in capsys.readouterr().err
    assert main(["sweep", "--set", "novalue", "--out", str(tmp_path)]) == 2
    assert main(["sweep", "--list-configs"]) == 0
    assert "critic-quality" in capsys.readouterr().out


def test_ray_backend(tmp_path, tiny):
    ray = pytest.importorskip("ray")
    spec = SweepSpec.create(tasks="setup-table", methods="tdqn,tdqn-vias", critics="oracle",
                            seeds="0", steps=40, overrides=tiny_overrides(tiny, eval_every=40))
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        summary = run_sweep(spec, tmp_path / "runs", backend="ray")
        assert sorted(summary.done) == sorted(r.path for r in spec.expand())
        assert not summary.failed
        for run in spec.expand():
            assert RunFolder(tmp_path / "runs" / run.path).finished
        again = run_sweep(spec, tmp_path / "runs", backend="ray")
        assert len(again.skipped) == 2 and not again.done
    finally:
        ray.shutdown()


def test_a_run_taken_or_finished_after_the_triage_is_not_started(tmp_path):
    spec = SweepSpec.create(tasks="setup-table", methods="tdqn", seeds="0-2", steps=100)
    taken, finished, free = spec.expand()
    events = []
    scheduler = _Scheduler(tmp_path, [taken, finished, free], events.append)
    scheduler.triage()
    assert [run.path for run in scheduler.queue] == [taken.path, finished.path, free.path]

    folder = RunFolder(scheduler.folder(finished))  # another sweep finishes one run ...
    folder.path.mkdir(parents=True)
    folder.result_path.write_text("{}")
    with RunFolder(scheduler.folder(taken)).hold():  # ... and holds another
        assert scheduler.next_run() is free
    assert [(event.kind, event.run.path) for event in events[-3:]] == [
        ("elsewhere", taken.path), ("skip", finished.path), ("start", free.path)]
    assert events[-1].status.running == 1 and events[-1].status.pending == 0
    assert scheduler.summary.elsewhere == {taken.path: os.getpid()}
    assert scheduler.summary.skipped == [finished.path]
    assert scheduler.next_run() is None


def test_a_run_left_to_another_sweep_counts_as_finished_once_it_is(tmp_path):
    spec = SweepSpec.create(tasks="setup-table", methods="tdqn", seeds="0-1", steps=100)
    taken, mine = spec.expand()
    events = []
    scheduler = _Scheduler(tmp_path, [taken, mine], events.append)
    with RunFolder(scheduler.folder(taken)).hold():
        scheduler.triage()
        assert scheduler.next_run() is mine
    assert events[-1].status.elsewhere == 1 and events[-1].status.skipped == 0

    RunFolder(scheduler.folder(taken)).result_path.write_text("{}")  # the other sweep ends it
    scheduler.finish(mine, {"status": "done", "seconds": 1.0})
    status = events[-1].status
    assert (status.elsewhere, status.skipped, status.done) == (0, 1, 1)
    assert status.line().startswith("2/2 done (1 skipped)")
    assert scheduler.summary.elsewhere == {} and scheduler.summary.skipped == [taken.path]


def test_several_parts_run_as_one_job_with_one_count(tmp_path, tiny):
    overrides = tiny_overrides(tiny, eval_every=40)
    learners = SweepSpec.create(tasks="setup-table", methods="tdqn", seeds="0-1", steps=40,
                                overrides=overrides)
    references = SweepSpec.create(tasks="setup-table", methods="llm-greedy", critics="oracle",
                                  seeds="0-1", steps=40, overrides=overrides)
    events = []
    summary = run_sweep([learners, references], tmp_path, workers=1, progress=events.append)
    assert summary.ok and len(summary.done) == summary.total == 4
    assert {event.status.total for event in events} == {4}  # one count over both parts
    finished = [event.status.done for event in events if event.kind == "done"]
    assert finished == [1, 2, 3, 4]
    started = [event.run.seed for event in events if event.kind == "start"]
    assert started == [0, 0, 1, 1]  # seed-major across the parts
    record = read_sweep_record(tmp_path)
    assert [sweep["grid"] for sweep in record["sweeps"]] == [learners.to_dict(),
                                                            references.to_dict()]
    assert {run["path"] for run in expected_runs(tmp_path)} == set(summary.done)


def test_cli_dry_run_of_a_file_of_parts(tmp_path, capsys):
    (tmp_path / "parts.toml").write_text(
        'tasks = "setup-table"\nseeds = "0-1"\nsteps = 100\n'
        '[[part]]\nmethods = ["tdqn"]\n'
        '[[part]]\nmethods = ["tdqn-vias"]\ncritics = ["oracle:0.1"]\n')
    out = tmp_path / "runs"
    assert main(["sweep", "--config", str(tmp_path / "parts.toml"), "--dry-run",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "4 run(s) under" in printed and "4 to start" in printed
    assert printed.count("\nvias sweep ") == 2  # each part's own command
    assert "new       setup-table/tdqn-vias/oracle-0.1/seed1" in printed
    assert not out.exists()
