"""benchmarks/heldout_cost.py: the held-out grid beside the paper-protocol grid."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from experiments_testlib import load_benchmark


@dataclass
class Curve:
    steps: np.ndarray
    success: np.ndarray
    rows: list[dict[str, str]]


def flat(level: float, train_success: str = "0.1", episodes_between: int = 40) -> Curve:
    rows = [{"train_success_rate": "", "train_episodes": "0"},
            {"train_success_rate": train_success, "train_episodes": str(episodes_between)}]
    return Curve(np.array([0.0, 1000.0, 2000.0]), np.full(3, level), rows)


def test_the_cost_of_generalising_is_the_held_out_auc_less_the_papers():
    module = load_benchmark("heldout_cost")
    paper = {("setup-table", "tdqn", None): {0: flat(0.4), 1: flat(0.6), 2: flat(0.5)},
             ("setup-table", "tdqn-vias", "minilm"): {0: flat(0.8), 1: flat(0.9)}}
    heldout = {("setup-table", "tdqn", None): {0: flat(0.1), 1: flat(0.3)},
               ("setup-table", "tdqn-vias", "minilm"): {0: flat(0.7), 1: flat(0.7), 2: flat(0.7)}}
    rows = module.cost_rows(paper, heldout, seeds=[0, 1, 2])
    assert [(r["method"], r["seeds"]) for r in rows] == [("tdqn", [0, 1]),
                                                          ("tdqn-vias", [0, 1])]
    tdqn, vias = rows
    assert tdqn["paper_auc"] == pytest.approx(0.5) and tdqn["heldout_auc"] == pytest.approx(0.2)
    mean, low, high = tdqn["difference"]
    assert mean == pytest.approx(-0.3) and low <= mean <= high and high < 0
    assert vias["heldout_final"] == pytest.approx(0.7)
    assert vias["difference"][0] == pytest.approx(-0.15)
    assert (tdqn["paper_reached"], tdqn["heldout_reached"]) == (2, 2)


def test_a_seed_whose_training_never_saw_a_success_is_counted_as_not_reaching_the_goal():
    module = load_benchmark("heldout_cost")
    paper = {("prepare-food", "tdqn", None): {0: flat(0.5), 1: flat(0.2, train_success="0")}}
    heldout = {("prepare-food", "tdqn", None): {0: flat(0.0, train_success="0"),
                                                1: flat(0.0, train_success="0")}}
    (row,) = module.cost_rows(paper, heldout, seeds=[0, 1])
    assert (row["paper_reached"], row["heldout_reached"]) == (1, 0)
    assert (row["paper_unread"], row["heldout_unread"]) == (0, 0)


def test_a_seed_with_more_episodes_between_evaluations_than_a_window_is_unread(capsys):
    module = load_benchmark("heldout_cost")
    unread = flat(0.0, train_success="0", episodes_between=150)  # episodes no window saw
    paper = {("setup-table", "tdqn", None): {0: flat(0.5), 1: unread}}
    heldout = {("setup-table", "tdqn", None): {0: flat(0.4), 1: flat(0.0, train_success="0")}}
    (row,) = module.cost_rows(paper, heldout, seeds=[0, 1])
    assert (row["paper_reached"], row["paper_unread"]) == (1, 1)
    assert (row["heldout_reached"], row["heldout_unread"]) == (1, 0)
    module.print_tables(paper, heldout, [0, 1], 20000)
    assert "| 1 (1 unread) / 1 |" in capsys.readouterr().out


def test_a_seed_outside_the_asked_ones_is_left_out():
    module = load_benchmark("heldout_cost")
    paper = {("turn-on-tv", "tdqn", None): {0: flat(0.2), 5: flat(0.9)}}
    heldout = {("turn-on-tv", "tdqn", None): {0: flat(0.1), 5: flat(0.0)}}
    (row,) = module.cost_rows(paper, heldout, seeds=[0])
    assert row["seeds"] == [0] and row["paper_auc"] == pytest.approx(0.2)


def test_the_gain_over_tdqn_is_paired_by_seed_under_each_protocol(capsys):
    module = load_benchmark("heldout_cost")
    paper = {("prepare-food", "tdqn", None): {0: flat(0.1), 1: flat(0.3)},
             ("prepare-food", "tdqn-vias", "oracle:0.05"): {0: flat(0.9), 1: flat(1.0)}}
    heldout = {("prepare-food", "tdqn", None): {0: flat(0.0)},
               ("prepare-food", "tdqn-vias", "oracle:0.05"): {0: flat(0.5), 1: flat(0.6)}}
    seeds, gain = module.gain_over_tdqn(heldout, "prepare-food", "oracle:0.05", [0, 1])
    assert seeds == [0] and gain[0] == pytest.approx(0.5)
    module.print_tables(paper, heldout, [0, 1], 20000)
    out = capsys.readouterr().out
    gains = "| 2 | +0.75 [+0.70, +0.80] | 1 | +0.50 [+0.50, +0.50] |"
    assert f"| prepare-food | oracle:0.05 {gains}" in out
    assert "| prepare-food | TDQN+VIAS, oracle:0.05 | 0,1 | 0.95 | 0.55 |" in out
    assert out.count("| 2 / 2 |") == 1 and "| 1 / 1 |" in out


def test_a_folder_of_the_wrong_protocol_is_refused(tmp_path):
    module = load_benchmark("heldout_cost")
    with pytest.raises(SystemExit, match="is not a folder of runs"):
        module.main([str(tmp_path / "missing"), str(tmp_path)])
    with pytest.raises(SystemExit, match="no finished 20000-step run"):
        module.main([str(tmp_path), str(tmp_path)])


def _copy_run(source: Path, folder: Path, protocol: str) -> None:
    folder.mkdir(parents=True)
    for name in ("metrics.csv", "result.json"):
        (folder / name).write_text((source / name).read_text())
    config = json.loads((source / "config.json").read_text())
    config["protocol"] = protocol
    (folder / "config.json").write_text(json.dumps(config))


def test_the_two_grids_are_read_and_each_must_hold_its_own_protocol(tmp_path, capsys):
    module = load_benchmark("heldout_cost")
    root = Path(__file__).resolve().parents[2]
    kept = root / "docs/results/paper/data/setup-table/tdqn/none/seed0"
    if not kept.is_dir():
        pytest.skip("the paper grid's light copy is not in this checkout")
    _copy_run(kept, tmp_path / "paper/setup-table/tdqn/none/seed0", "paper")
    _copy_run(kept, tmp_path / "heldout/setup-table/tdqn/none/seed0", "heldout")
    paper, heldout = str(tmp_path / "paper"), str(tmp_path / "heldout")
    assert module.main([paper, heldout, "--seeds", "0"]) == 0
    assert "| setup-table | TDQN | 0 |" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="ran under the paper protocol, not heldout"):
        module.main([paper, paper])
