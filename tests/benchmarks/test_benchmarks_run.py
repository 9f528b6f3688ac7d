"""Every maintained script of benchmarks/ runs: its --help, and a small real call where one is
cheap (the committed grids under docs/results/ are their input)."""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BENCHMARKS = ROOT / "benchmarks"
PAPER = ROOT / "docs" / "results" / "paper"
HELDOUT = ROOT / "docs" / "results" / "heldout"
MAINTAINED = (
    "env_speed", "agent_speed", "grid_speed", "update_speed", "critic_speed", "textworld_speed",
    "learning_check", "same_bits", "paper_tables", "seed_aucs", "critic_quality_table",
    "heldout_cost", "grid_acceptance", "vias_ablation", "critic_levels", "halves_acceptance",
)


def run_script(name: str, *args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    """``python benchmarks/<name>.py ARGS`` as a user runs it, vias from this checkout's src."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(BENCHMARKS)])
    return subprocess.run([sys.executable, str(BENCHMARKS / f"{name}.py"), *args], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=300)


def test_the_top_level_holds_exactly_the_maintained_scripts():
    assert sorted(p.stem for p in BENCHMARKS.glob("*.py")) == sorted(MAINTAINED)


@pytest.mark.parametrize("name", MAINTAINED)
def test_each_maintained_script_says_what_it_measures_and_how_to_run_it(name):
    doc = ast.get_docstring(ast.parse((BENCHMARKS / f"{name}.py").read_text()))
    assert doc, f"{name}.py has no module docstring"
    assert f"python benchmarks/{name}.py" in doc, f"{name}.py's docstring has no usage line"


@pytest.mark.parametrize("name", MAINTAINED)
def test_each_maintained_script_answers_help(name):
    done = run_script(name, "--help")
    assert done.returncode == 0, done.stderr
    assert "usage:" in done.stdout


def test_paper_tables_arranges_the_committed_grid():
    done = run_script("paper_tables", str(PAPER / "summary.json"))
    assert done.returncode == 0, done.stderr
    assert "| TDQN |" in done.stdout and "TDQN+VIAS" in done.stdout


def test_seed_aucs_reads_every_seed_of_a_committed_cell():
    cell = PAPER / "data" / "prepare-food" / "tdqn-vias" / "oracle-0.1"
    done = run_script("seed_aucs", "TDQN=docs/results/paper/data/prepare-food/tdqn/none/seed*",
                      f"pf={cell}/seed*")
    assert done.returncode == 0, done.stderr
    header = done.stdout.splitlines()[0]
    assert "seed 0" in header and "seed 9" in header
    assert "minus TDQN, paired" in header


def test_grid_acceptance_checks_the_committed_grid():
    done = run_script("grid_acceptance", str(PAPER / "data"), "--seeds", "0-1")
    assert done.returncode == 0, done.stderr
    assert "| prepare-food | oracle:0.1 | 0,1 |" in done.stdout


def test_halves_acceptance_fails_the_committed_grids_vias_and_passes_it_against_itself():
    """The committed grid (the consistency trust) read as the halves' runs: its VIAS with
    minilm trails VAS on Prepare Food by 0.16, a failed check; its oracle cells are the
    grid's own, no lower; it has no TDQN+VIS with random, so that row has no seed."""
    done = run_script("halves_acceptance", str(PAPER / "data"), "--seeds", "0-2")
    assert done.returncode == 0, done.stderr
    rows = {tuple(cell.strip() for cell in line.split("|")[1:3]): line
            for line in done.stdout.splitlines() if line.startswith("| ")}
    assert "FAIL halves" in rows[("prepare-food", "minilm")]
    assert "(VAS)" in rows[("prepare-food", "minilm")]
    assert "| 0 |" in rows[("prepare-food", "random")]
    assert "+0.000 | 0.033 | pass |" in rows[("turn-on-tv", "oracle:0.1")]


def test_heldout_cost_sets_the_two_committed_grids_side_by_side():
    done = run_script("heldout_cost", str(PAPER / "data"), str(HELDOUT / "data"),
                      "--seeds", "0-1")
    assert done.returncode == 0, done.stderr
    assert "| setup-table | TDQN | 0,1 |" in done.stdout


def test_critic_quality_table_reads_the_committed_grid():
    done = run_script("critic_quality_table", str(PAPER / "data"), "--seeds", "0-1")
    assert done.returncode == 0, done.stderr
    assert "| prepare-food | oracle:0.1 |" in done.stdout


def import_vias_ablation():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        import vias_ablation
    finally:
        sys.path.remove(str(BENCHMARKS))
    return vias_ablation


def test_vias_ablation_reports_an_empty_folder_with_the_committed_arms_only(tmp_path):
    done = run_script("vias_ablation", "--report-only", str(tmp_path))
    assert done.returncode == 0, done.stderr
    rows = {line.split(" | ")[0].strip("| "): line for line in done.stdout.splitlines()
            if line.startswith("| ") and " | tdqn" in line}
    assert rows["vias*"].endswith("[3] |")  # the paper grid's runs, 3 seeds of every task
    assert rows["trust-off"].endswith("|  |  |  |")  # nothing run yet
    assert "read from the committed grids" in done.stdout


def test_vias_ablation_reads_only_committed_runs_that_are_the_arms_own(tmp_path, monkeypatch):
    """The committed cells it reads are the runs the arm's sweep would make, config for
    config; a copy whose config differs stops the ablation rather than stand in."""
    ablation = import_vias_ablation()
    tasks = ["setup-table", "prepare-food", "turn-on-tv"]
    for arm in ablation.COMMITTED:
        runs = ablation.committed_runs(arm, tasks, [0, 1, 2], 20000)
        assert len(runs) == 9, arm
        assert {run.config.method for run in runs} == {ablation.ARMS[arm][0]}
    source = PAPER / "data" / "prepare-food" / "tdqn-vis" / "minilm" / "seed0"
    copy = tmp_path / "prepare-food" / "tdqn-vis" / "minilm" / "seed0"
    shutil.copytree(source, copy)
    config = json.loads((copy / "config.json").read_text())
    config["agent"]["batch_size"] = 32
    (copy / "config.json").write_text(json.dumps(config))
    monkeypatch.setitem(ablation.COMMITTED, "vis", tmp_path)
    with pytest.raises(SystemExit, match="not arm 'vis'"):
        ablation.committed_runs("vis", ["prepare-food"], [0], 20000)
    assert ablation.committed_runs("vis", ["prepare-food"], [1], 20000) == []  # not in it


def test_vias_ablation_quick_runs_the_arms_on_the_main_jobs_settings():
    vias_ablation = import_vias_ablation()
    from vias.experiments.reproduce import QUICK_OVERRIDES

    command = vias_ablation.sweep_command("trust-whole", 1, "setup-table", 3000, Path("out"), 1,
                                          vias_ablation.QUICK_SETTINGS)
    settings = [command[i + 1] for i, word in enumerate(command) if word == "--set"]
    for key, value in QUICK_OVERRIDES.items():
        assert f"{key}={value}" in settings
    assert settings[-1] == "critic_trust=constant"  # the arm's change comes after the settings
    assert "critic_trust=consistency" not in settings  # it replaces the base's setting
    assert "vis_prior=network" in settings  # and keeps the base's others
    assert command[command.index("--steps") + 1] == "3000"
