"""benchmarks/grid_speed.py, part 1: which options reach which code's run."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest
from experiments_testlib import load_benchmark


def _args(**changes) -> argparse.Namespace:
    values = dict(task="prepare-food", method="tdqn-vias", critic="oracle:0.05", steps=3000,
                  baseline="8fec61a", skip_baseline=False, parallel=False, repeats=1,
                  this_args="")
    values.update(changes)
    return argparse.Namespace(**values)


def _fake_runs(module, monkeypatch, tmp_path, base_result: dict):
    calls = []

    def run_in_child(src, out, train_args):
        calls.append((src, list(train_args)))
        is_base = src == tmp_path / "base-src"
        result = base_result if is_base else {"cpu_seconds": dict.fromkeys(module.PHASES, 1.0)}
        return module.RunCost(cpu=20.0 if is_base else 10.0, result=result,
                              metrics=[{"success_rate": "0.9"}])

    monkeypatch.setattr(module, "run_in_child", run_in_child)
    monkeypatch.setattr(module, "export_commit", lambda commit, into: tmp_path / "base-src")
    return calls


def test_this_args_reach_this_codes_run_alone(monkeypatch, tmp_path, capsys):
    module = load_benchmark("grid_speed")
    calls = _fake_runs(module, monkeypatch, tmp_path,
                       {"cpu_seconds": dict.fromkeys(module.PHASES, 2.0)})
    module.headline(_args(this_args="--vis-rounds 3 --no-vis-trust"), tmp_path)
    (ours, mine), (theirs, base) = calls
    assert ours == module.ROOT / "src" and theirs == tmp_path / "base-src"
    assert mine[-3:] == ["--vis-rounds", "3", "--no-vis-trust"]
    assert "--vis-rounds" not in base and base == mine[:-3]
    out = capsys.readouterr().out
    assert "this code also with: --vis-rounds 3 --no-vis-trust" in out
    assert "x2.00" in out and "x 2.00" in out  # the run's ratio, then each phase's


def test_a_baseline_without_a_phase_split_prints_this_codes_alone(monkeypatch, tmp_path,
                                                                  capsys):
    module = load_benchmark("grid_speed")
    _fake_runs(module, monkeypatch, tmp_path, base_result={"steps": 3000})  # as 8fec61a writes
    module.headline(_args(), tmp_path)
    out = capsys.readouterr().out
    assert "x2.00" in out and "td_updates" in out and "x 2.00" not in out


_FAKE_CLI = '''
import json, pathlib, sys

def main(argv):
    out = pathlib.Path(argv[argv.index("--out") + 1])
    out.mkdir(parents=True)
    (out / "result.json").write_text(json.dumps({"code": "fake", "argv": argv}))
    (out / "metrics.csv").write_text("step,success_rate\\n0,0.5\\n")
    return 0
'''


def test_a_run_in_a_child_runs_the_code_of_src_given_as_a_relative_path(tmp_path, monkeypatch):
    # the child runs in its own folder: a relative src once fell back to the installed vias,
    # so a learning check's baseline ran this code
    module = load_benchmark("grid_speed")
    package = tmp_path / "code" / "src" / "vias"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "cli.py").write_text(_FAKE_CLI)
    monkeypatch.chdir(tmp_path)
    cost = module.run_in_child(Path("code/src"), Path("runs/one"), ["--task", "x"])
    assert cost.result["code"] == "fake" and cost.metrics == [{"step": "0", "success_rate": "0.5"}]
    assert cost.result["argv"][:3] == ["train", "--task", "x"]


def test_a_src_without_vias_is_refused_before_any_run(tmp_path):
    module = load_benchmark("grid_speed")
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit, match="holds no vias package"):
        module.run_in_child(tmp_path / "empty", tmp_path / "run", [])
    assert not (tmp_path / "run").exists()


def test_the_grid_split_puts_vis_before_step_0_and_the_rest_by_the_runs_phases(
        monkeypatch, tmp_path, capsys):
    module = load_benchmark("grid_speed")

    def run_in_child(src, out, train_args):  # 10 s up to step 0, then 1 ms a step
        phases = {**dict.fromkeys(module.PHASES, 0.0), "td_updates": 3.0, "acting": 0.5,
                  "critic": 1.0, "vis_updates": 6.0, "vis_collection": 1.0}
        # half of the critic's queries (and so of its time) before step 0, as VIS asks them
        return module.RunCost(cpu=12.0, result={"cpu_seconds": phases},
                              metrics=[{"step": "0", "cpu_seconds": "10", "critic_queries": "5"},
                                       {"step": "2000", "cpu_seconds": "12",
                                        "critic_queries": "10"}])

    monkeypatch.setattr(module, "run_in_child", run_in_child)
    module.grid(argparse.Namespace(task="prepare-food", grid_steps=2000), tmp_path)
    out = capsys.readouterr().out
    # per task and seed: 9 runs of 20 s after step 0, 10 s before it (7 of them VIS's)
    # but the VIS shared once
    rows = {line.split()[0]: line.split() for line in out.splitlines()[-10:]}
    assert rows["vis_updates"][1:] == ["0.4", "CPU", "h", "18.5", "%"]  # 8 x 6 s of 260, x 30
    assert rows["vis_collection"][1:] == ["0.1", "CPU", "h", "3.1", "%"]
    assert rows["other"][3:] == ["0.2", "CPU", "h", "9.2", "%"]  # 80 - 48 - 8 s
    assert rows["td_updates"][1:] == ["1.1", "CPU", "h", "51.9", "%"]  # 3/4 of 180 s
    assert rows["acting"][1:] == ["0.2", "CPU", "h", "8.7", "%"]
    assert rows["critic"][1:] == ["0.2", "CPU", "h", "8.7", "%"]  # its queries after step 0
    assert rows["environment"][1:3] == ["0.0", "CPU"]
