"""The shipped configs of the committed grids expand to exactly the runs their results hold."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vias.experiments.grid import expand_parts, load_sweep_parts
from vias.experiments.reproduce import COMMITTED_GRID_SETTINGS, full_plan
from vias.train.config import RunConfig

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"
COMMITTED = {"paper-grid": RESULTS / "paper" / "data", "heldout": RESULTS / "heldout" / "data"}


def settings(config: RunConfig) -> dict:
    """The fields of a run that make its figures: what the grid says, not the code's
    defaults of the day."""
    return {"task": config.task, "method": config.method, "seed": config.seed,
            "critic": config.critic if config.uses_critic else None, "steps": config.steps,
            "batch_size": config.agent.batch_size, "eval_every": config.eval_every,
            "eval_episodes": config.eval_episodes, "protocol": config.protocol}


def committed_runs(data: Path) -> dict[str, dict]:
    runs = {}
    for path in sorted(data.glob("*/*/*/seed*/config.json")):
        config = RunConfig.from_dict(json.loads(path.read_text()))
        runs[path.parent.relative_to(data).as_posix()] = settings(config)
    return runs


@pytest.mark.parametrize("name", sorted(COMMITTED))
def test_a_shipped_config_is_its_committed_grid_run_for_run(name):
    committed = committed_runs(COMMITTED[name])
    assert committed, f"no committed runs under {COMMITTED[name]}"
    planned = {run.path: settings(run.config)
               for run in expand_parts(load_sweep_parts(name))}
    assert sorted(planned) == sorted(committed)
    assert planned == committed


def test_reproduce_at_the_committed_settings_is_the_paper_grid():
    """`vias reproduce --set batch_size=64 --set critic_trust=consistency --set
    vis_prior=network` and `vias sweep --config paper-grid` run the same runs with the same
    config (the folder layout aside: paper-grid names its folder), and those configs are the
    committed runs' own."""
    grid = {run.path: run.config.identity() for run in expand_parts(load_sweep_parts(
        "paper-grid"))}
    plan = {run.path: run.config.identity()
            for run in full_plan(overrides=COMMITTED_GRID_SETTINGS).runs()}
    assert plan == grid
    for run in expand_parts(load_sweep_parts("paper-grid")):
        saved = COMMITTED["paper-grid"] / run.path / "config.json"
        committed = RunConfig.from_dict(json.loads(saved.read_text()))
        for name, value in COMMITTED_GRID_SETTINGS.items():
            where = committed.agent if hasattr(committed.agent, name) else committed.shaping
            assert getattr(where, name) == value, (run.path, name)
    today = full_plan().runs()
    assert {run.config.agent.batch_size for run in today} == {RunConfig().agent.batch_size}
