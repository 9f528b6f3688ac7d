"""benchmarks/studies/grid_left.py: what is left of a grid, costed from its finished runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from experiments_testlib import load_benchmark


def _main():
    return load_benchmark("studies/grid_left").main


def _finish(root: Path, run: str, acting: float, td_updates: float) -> None:
    folder = root / run
    folder.mkdir(parents=True)
    cpu = {"acting": acting, "td_updates": td_updates}
    (folder / "result.json").write_text(json.dumps({"cpu_seconds": cpu}))


def test_a_shipped_configs_grid_is_counted_and_costed(tmp_path, capsys):
    _finish(tmp_path, "setup-table/tdqn/none/seed0", 100.0, 260.0)
    _finish(tmp_path, "prepare-food/tdqn/none/seed0", 80.0, 280.0)
    assert _main()([str(tmp_path), "--config", "heldout", "--seeds", "0-1"]) == 0
    out = capsys.readouterr().out
    assert "2 of 18 runs of the grid finished (seeds 0-1)" in out
    assert "tdqn                2          360               270" in out
    # 4 TDQN runs left at the median 360 s; 12 TDQN+VIAS runs with nothing to cost them from
    assert "left: 16 runs, about 0.4 CPU hours, 0.2 hours on 2 cores" in out
    assert "no finished run to estimate 12 of them from" in out
    # 720 CPU s finished, 4 x 360 left: 2,160 s = 0.6 CPU hours, 0.3 on 2 cores
    assert "the whole grid: 0.2 CPU hours finished + 0.4 left = 0.6 CPU hours, 0.3 hours" in out


def test_the_reproduce_grid_is_the_default_and_a_wrong_config_is_named(tmp_path, capsys):
    assert _main()([str(tmp_path)]) == 0
    assert "0 of 360 runs of the grid finished" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        _main()([str(tmp_path), "--config", "no-such-grid"])
    assert "sweep config 'no-such-grid' not found" in capsys.readouterr().err
