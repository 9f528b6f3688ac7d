"""Run folders that cannot be read are named, with what is wrong, and never counted."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from experiments_testlib import fake_run
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vias.cli import main
from vias.experiments.analysis import RunDamaged, read_run, scan_runs
from vias.experiments.curve import CurveError, curve_points, load_curve
from vias.experiments.grid import SweepSpec
from vias.experiments.report import write_report
from vias.experiments.sweep import record_sweep
from vias.train.folder import RunFolder

GOOD = [(0, 0.0), (100, 0.5), (200, 0.8)]


def _grid(root: Path, tiny, seeds: str = "0-1") -> list[Path]:
    spec = SweepSpec.create(tasks="setup-table", methods="tdqn", seeds=seeds, steps=200)
    record_sweep(root, spec, spec.expand(), spec.command(root))
    return [root / run.path for run in spec.expand()]


def _garbage(folder: Path) -> None:
    (folder / "metrics.csv").write_bytes(b"\x00garbage\x00,,\n\xff\xfe")
    (folder / "result.json").write_text("garbage{")


def test_the_issue_case_one_good_run_and_one_damaged(tmp_path, tiny, capsys):
    """Seeds 2, n=1 and exit 0 in silence before; now the damaged run is named and out."""
    good, bad = _grid(tmp_path, tiny)
    fake_run(tiny, good, GOOD, steps=200)
    fake_run(tiny, bad, GOOD, steps=200, seed=1)
    _garbage(bad)

    result = write_report(tmp_path, tmp_path / "report")

    (section,) = result.summary["sections"]
    (group,) = section["groups"]
    assert group["seeds"] == [0]  # the damaged run is in no seed count
    assert section["damaged"] == [{"path": "setup-table/tdqn/none/seed1",
                                   "problem": "metrics.csv is not text"}]
    assert section["missing"] == ["setup-table/tdqn/none/seed1: cannot be read: metrics.csv "
                                  "is not text"]
    markdown = result.markdown.read_text()
    assert "| 1 |" in markdown and "(n=1)" in markdown and "(n=2)" not in markdown
    assert "Seeds with every run finished: 0 (of 0-1)" in markdown
    assert "setup-table/tdqn/none/seed1: cannot be read: metrics.csv is not text" in markdown
    assert "1 cannot be read (left out, listed under Missing runs)" in markdown

    assert main(["report", str(tmp_path), "--out", str(tmp_path / "r2"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert f"cannot read {bad}: metrics.csv is not text; left out of the report" in out


def test_no_readable_run_is_an_error_of_one_line(tmp_path, tiny, capsys):
    (bad,) = _grid(tmp_path, tiny, seeds="0")
    fake_run(tiny, bad, GOOD, steps=200)
    (bad / "config.json").write_text("[1, 2]")

    assert main(["report", str(tmp_path), "--out", str(tmp_path / "report")]) == 2

    captured = capsys.readouterr()
    assert f"cannot read {bad}: config.json is not a JSON object" in captured.out
    (line,) = captured.err.strip().splitlines()
    assert line.startswith(f"vias report: error: none of the 1 run folder(s) under {tmp_path} "
                           "can be read")
    assert "config.json is not a JSON object" in (tmp_path / "report/report.md").read_text()


def test_a_folder_without_runs_is_an_error(tmp_path, capsys):
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "report")]) == 2
    assert "no run folder (with a config.json)" in capsys.readouterr().err


def _write(name: str, data: bytes):
    def damage(folder: Path) -> None:
        (folder / name).write_bytes(data)
    return damage


def _rows(text: str):
    return _write("metrics.csv", text.encode())


@pytest.mark.parametrize(("damage", "problem"), [
    (_write("config.json", b'{"task": '), "config.json is not valid JSON"),
    (_write("config.json", b'{"task": "setup-table", "colour": "red"}'),
     "config.json is not a vias run config"),
    (_write("config.json", b'{"task": "setup-table", "seed": "zero"}'),
     "config.json is not a vias run config (seed of the wrong type)"),
    (_write("metrics.csv", b""), "metrics.csv is empty"),
    (_write("metrics.csv", b"\x80\x81\x82"), "metrics.csv is not text"),
    (_rows("garbage\nmore garbage\n"), "metrics.csv has no step and no success_rate column"),
    (_rows("step,success_rate\n0,0.0\n100,x\n"), "metrics.csv line 3 is not an evaluation row"),
    (_rows("step,success_rate\n0,0.0\n100\n"), "metrics.csv line 3 is not an evaluation row"),
    (_rows("step,success_rate\n0,0.0\n100,0.5,extra\n"), "metrics.csv line 3 is not an"),
    (_rows("step,success_rate\n100,0.0\n0,0.5\n"), "metrics.csv line 3: step 0"),
    (_rows("step,success_rate\n0,1.5\n"), "metrics.csv line 2: step 0, success rate 1.5"),
    (_write("result.json", b"garbage{"), "result.json is not valid JSON"),
    (_write("result.json", b"[]"), "result.json is not a JSON object"),
    (_rows("step,success_rate\n"), "result.json says it finished, but metrics.csv holds no"),
])
def test_what_is_wrong_is_named(damage, problem, tmp_path, tiny):
    folder = tmp_path / "run"
    fake_run(tiny, folder, GOOD, steps=200)
    damage(folder)
    with pytest.raises(RunDamaged) as caught:
        read_run(folder, tmp_path)
    assert str(caught.value).startswith(problem)
    scan = scan_runs(tmp_path)
    assert not scan.runs and [d.relpath for d in scan.damaged] == ["run"]


def test_a_run_not_started_yet_is_not_damaged(tmp_path, tiny):
    RunFolder(tmp_path / "run").prepare(tiny())  # config.json only
    scan = scan_runs(tmp_path)
    assert not scan.damaged and len(scan.runs) == 1 and not scan.runs[0].finished


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(st.sampled_from(["config.json", "metrics.csv", "result.json"]), st.binary(max_size=300))
def test_any_bytes_are_read_or_named_never_a_crash(tmp_path_factory, tiny, name, data):
    root = tmp_path_factory.mktemp("bytes")
    fake_run(tiny, root / "run", GOOD, steps=200)
    (root / "run" / name).write_bytes(data)
    try:
        run = read_run(root / "run", root)
    except RunDamaged as error:
        assert str(error) and "\n" not in str(error)
    else:  # what was read is what a report can use
        assert list(run.steps) == sorted(set(run.steps))
        assert all(0.0 <= value <= 1.0 for value in run.success)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=12))
def test_what_a_run_writes_is_read_back(tmp_path_factory, tiny, rates):
    root = tmp_path_factory.mktemp("written")
    curve = [(100 * k, rate) for k, rate in enumerate(rates)]
    fake_run(tiny, root / "run", curve, steps=100 * len(rates))
    run = read_run(root / "run", root)
    assert list(run.steps) == [step for step, _ in curve]
    assert run.success == pytest.approx([float(f"{rate:.6g}") for _, rate in curve])


def test_the_curve_names_the_runs_it_cannot_read(tmp_path, tiny):
    fake_run(tiny, tmp_path / "setup-table/tdqn/none/seed0", GOOD, steps=200)
    bad = tmp_path / "setup-table/tdqn-vias/oracle/seed0"
    fake_run(tiny, bad, GOOD, steps=200, method="tdqn-vias")
    _garbage(bad)
    points, notes = curve_points(tmp_path)
    assert not points
    assert notes == ["setup-table/tdqn-vias/oracle/seed0: cannot be read (metrics.csv is not "
                     "text); left out"]
    with pytest.raises(CurveError, match=r"1 run folder\(s\) there cannot be read: "
                                         r"setup-table/tdqn-vias/oracle/seed0"):
        load_curve(tmp_path)


def test_summary_json_lists_damage_for_programs(tmp_path, tiny):
    fake_run(tiny, tmp_path / "a", GOOD, steps=200)
    fake_run(tiny, tmp_path / "b", GOOD, steps=200, seed=1)
    (tmp_path / "b" / "result.json").write_text("[]")
    result = write_report(tmp_path, tmp_path / "report")  # no sweep.json: still listed
    summary = json.loads(result.summary_path.read_text())
    assert summary["sections"][0]["damaged"] == [{"path": "b",
                                                  "problem": "result.json is not a JSON object"}]
    assert summary["sections"][0]["missing"] == ["b: cannot be read: result.json is not a "
                                                 "JSON object"]
    assert result.readable == 1
