"""benchmarks/update_speed.py: which code a child measured, and the fastest of the rounds."""

from __future__ import annotations

import subprocess
import sys
import types
from pathlib import Path

import pytest
from experiments_testlib import load_benchmark


def _child_printing(source: Path, rows: dict[str, float]):
    def run(command, env, **kwargs):
        lines = [f"source\t{source}"] + [f"{row}\t{value}" for row, value in rows.items()]
        return subprocess.CompletedProcess(command, 0, stdout="\n".join(lines) + "\n")
    return run


def test_a_child_that_imported_vias_from_elsewhere_is_refused(monkeypatch, tmp_path):
    module = load_benchmark("update_speed")
    src = tmp_path / "base" / "src"
    monkeypatch.setattr(module.subprocess, "run",
                        _child_printing(tmp_path / "site" / "vias" / "__init__.py", {"a": 1.0}))
    with pytest.raises(SystemExit, match="not from"):
        module.run_child(src, [])
    monkeypatch.setattr(module.subprocess, "run",
                        _child_printing(src / "vias" / "__init__.py", {"a": 1.5}))
    assert module.run_child(src, []) == {"a": 1.5}


def test_rounds_keep_each_calls_fastest_figure_per_code(monkeypatch, tmp_path, capsys):
    module = load_benchmark("update_speed")
    base = tmp_path / "base-src"
    monkeypatch.setitem(sys.modules, "grid_speed", types.SimpleNamespace(
        ROOT=tmp_path / "this", export_commit=lambda commit, into: base))
    figures = iter([{"VIS": 30.0, "TD": 20.0}, {"VIS": 40.0, "TD": 44.0},   # round 1
                    {"VIS": 25.0, "TD": 22.0}, {"VIS": 50.0, "TD": 33.0}])  # round 2
    monkeypatch.setattr(module, "run_child", lambda src, extra: next(figures))
    monkeypatch.setattr(sys, "argv", ["update_speed.py", "--baseline", "abc", "--rounds", "2"])
    module.main()
    out = capsys.readouterr().out
    assert "the fastest of 2 rounds" in out
    vis, td = (line for line in out.splitlines() if line.strip().startswith(("VIS", "TD")))
    assert vis.split()[1:] == ["25.00", "40.00", "x", "1.60"]
    assert td.split()[1:] == ["20.00", "33.00", "x", "1.65"]
