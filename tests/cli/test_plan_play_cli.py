"""`vias plan` and `vias play` (the planner's policy) from the command line."""

import json

import vias.cli.plan as plan_cli
from vias.cli import main
from vias.home import get_task
from vias.home.planner import PlanBudgetExceeded, plan


def test_plan_prints_the_optimal_plan_with_program_lines(capsys):
    assert main(["plan", "--task", "prepare-food", "--seed", "3"]) == 0
    printed = capsys.readouterr().out
    instance = get_task("prepare-food").sample(3)
    steps = plan(instance)
    assert f"Optimal plan, {len(steps)} steps:" in printed
    for action in steps:
        assert instance.world.action_script(action) in printed
    assert instance.goal_text in printed


def test_plan_json_is_one_object(capsys):
    assert main(["plan", "--task", "turn-on-tv", "--seed", "1", "--split", "test", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    instance = get_task("turn-on-tv").sample(1, "test")
    assert result["solvable"] and result["length"] == instance.optimal_length
    assert len(result["plan"]) == len(result["script"]) == result["length"]
    assert result["goal"] == instance.goal_text


def test_plan_says_when_the_search_budget_ran_out(capsys, monkeypatch):
    def exhausted(instance):
        raise PlanBudgetExceeded("setup-table: no plan found within 10 expanded states")

    monkeypatch.setattr(plan_cli, "plan", exhausted)
    assert main(["plan", "--task", "setup-table"]) == 2
    captured = capsys.readouterr()
    assert "within 10 expanded states" in captured.err
    assert "No plan reaches the goal" not in captured.out


def test_plan_rejects_an_unknown_task(capsys):
    assert main(["plan", "--task", "make-coffee"]) == 2
    assert "make-coffee" in capsys.readouterr().err


def test_play_with_the_planner_policy_succeeds_in_the_optimal_number_of_steps(capsys):
    assert main(["play", "--task", "setup-table", "--seed", "2", "--policy", "planner"]) == 0
    printed = capsys.readouterr().out
    optimal = get_task("setup-table").sample(2).optimal_length
    assert f"Optimal length: {optimal}" in printed
    assert printed.count("\n> ") == optimal
