"""benchmarks/studies/update_budget.py: variants of the TD update budget against the committed
grid."""

from __future__ import annotations

import argparse
import dataclasses
import sys

import pytest
from experiments_testlib import fake_run, load_benchmark

from vias.train.config import RunConfig


@pytest.fixture
def module(monkeypatch):
    return load_benchmark("studies/update_budget", monkeypatch)


def test_only_settings_that_change_a_methods_results_are_named(module):
    default = RunConfig(task="prepare-food", method="tdqn")
    assert module.settings_apart_from_defaults(default) == set()
    fewer = dataclasses.replace(default, agent=dataclasses.replace(default.agent, update_every=8))
    assert module.settings_apart_from_defaults(fewer) == {"agent.update_every"}
    # VIS's settings cannot change a TDQN run, but they do change a TDQN+VIAS one
    shaping = dataclasses.replace(default.shaping, vis_observations=1500)
    assert module.settings_apart_from_defaults(
        dataclasses.replace(default, shaping=shaping)) == set()
    vias = RunConfig(task="prepare-food", method="tdqn-vias", critic="minilm", shaping=shaping)
    assert module.settings_apart_from_defaults(vias) == {"shaping.vis_observations"}


def test_the_grid_baseline_is_the_finished_runs_of_the_method_and_their_settings(
        module, tiny, tmp_path):
    for seed, level in ((0, 0.2), (1, 0.6)):
        fake_run(tiny, tmp_path / f"tdqn{seed}", [(0, 0.0), (120, level), (240, level)],
                 seed=seed)
    fake_run(tiny, tmp_path / "tdqn2", [(0, 0.0), (120, 1.0)], seed=2, finished=False)
    fake_run(tiny, tmp_path / "rs0", [(0, 0.0), (240, 1.0)], method="tdqn-rs")
    fake_run(tiny, tmp_path / "long0", [(0, 0.0), (480, 1.0)], seed=3, steps=480)
    by_task, differing = module.grid_outcomes(tmp_path, "tdqn", None, 240)
    assert set(by_task) == {"setup-table"} and set(by_task["setup-table"]) == {0, 1}
    seed1 = by_task["setup-table"][1]
    assert seed1.auc == pytest.approx((0.6 / 2 + 0.6) / 2) and seed1.final == 0.6
    assert seed1.cpu is None  # the grid's CPU seconds are not compared
    assert "agent.batch_size" in differing  # the tiny runs are not today's defaults


def test_the_report_gives_each_variants_auc_less_the_grids(module, capsys):
    grid = {"setup-table": {s: module.Outcome(0.4, 0.8, None, None) for s in range(4)}}
    fewer = {"setup-table": {0: module.Outcome(0.5, 0.9, 200.0, 100.0),
                             1: module.Outcome(0.5, 0.7, 180.0, 90.0)}}
    module.report(grid, {"every8": fewer}, ("setup-table", "turn-on-tv"))
    out = capsys.readouterr().out
    assert "grid       n=4  AUC 0.400  final 0.80" in out
    assert "every8     n=2  AUC 0.500  final 0.80  AUC - grid +0.100 [+0.100,+0.100]" in out
    assert "CPU   190.0 (   95.0)" in out
    assert "turn-on-tv    the grid holds no finished run" in out


def test_finished_runs_are_kept_and_each_variant_gets_its_flags(module, monkeypatch, tmp_path):
    calls = []

    def run_in_child(src, out, train_args):
        calls.append((out, train_args))
        return sys.modules["grid_speed"].RunCost(cpu=1.0, result={},
                                                 metrics=[{"success_rate": "0.5"}])

    monkeypatch.setattr(module, "run_in_child", run_in_child)
    done = tmp_path / "every8" / "setup-table-0" / "run"
    done.mkdir(parents=True)
    (done / "result.json").write_text("{}")
    args = argparse.Namespace(out=str(tmp_path), method="tdqn", critic="none", steps=100,
                              eval_every=50, eval_episodes=2, workers=2)
    module.run_variants(args, {"every8": ["--update-every", "8"], "default": []},
                        ("setup-table",), [0, 1])
    folders = sorted(str(out.relative_to(tmp_path)) for out, _ in calls)
    assert folders == ["default/setup-table-0", "default/setup-table-1", "every8/setup-table-1"]
    flags = dict((str(out.relative_to(tmp_path)), a) for out, a in calls)
    assert flags["every8/setup-table-1"][-2:] == ["--update-every", "8"]
    assert "--critic" not in flags["default/setup-table-0"]  # "none": a method without one
    assert flags["default/setup-table-1"][flags["default/setup-table-1"].index("--seed") + 1] \
        == "1"


@pytest.mark.parametrize("text", ["every8", "=--update-every 8", "a b=--batch-size 8",
                                  "a/b=--update-every 2"])
def test_a_variant_without_a_plain_name_is_refused_with_the_form_it_needs(module, text):
    with pytest.raises(SystemExit, match="expected NAME=FLAGS"):
        module.parse_variant(text)
    assert module.parse_variant("default=") == ("default", [])


def test_report_only_starts_no_run(module, monkeypatch, tmp_path, tiny, capsys):
    fake_run(tiny, tmp_path / "grid" / "tdqn0", [(0, 0.0), (240, 0.5)])
    monkeypatch.setattr(module, "run_in_child", lambda *a: pytest.fail("a run was started"))
    monkeypatch.setattr(sys, "argv", [
        "update_budget.py", "--out", str(tmp_path / "out"), "--grid", str(tmp_path / "grid"),
        "--variant", "every8=--update-every 8", "--tasks", "setup-table", "--steps", "240",
        "--report-only"])
    module.main()
    out = capsys.readouterr().out
    assert "grid       n=1  AUC 0.250  final 0.50" in out and "runs to make" not in out
