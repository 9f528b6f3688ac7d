"""`vias plan` and `vias play` (the planner's policy) from the command line."""

import json

import vias.cli.plan as plan_cli
from vias.cli import main
from vias.home import get_task
from vias.home.planner import PlanBudgetExceeded, plan


def test_plan_prints_the_optimal_plan_with_program_lines(capsys):
    assert main(["plan", "--task", "prepare-food", "--seed", "3"]) == 0
    printed = capsys.readouterr().out
    instance = get_task("prepare-food").sample(3, protocol="paper")  # the CLI's default
    steps = plan(instance)
    assert f"Optimal plan, {len(steps)} steps:" in printed
    for action in steps:
        assert instance.world.action_script(action) in printed
    assert instance.goal_text in printed


def test_plan_json_is_one_object(capsys):
    assert main(["plan", "--task", "turn-on-tv", "--seed", "1", "--split", "test", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    instance = get_task("turn-on-tv").sample(1, "test", protocol="paper")
    assert result["protocol"] == "paper"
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
    optimal = get_task("setup-table").sample(2, "test", protocol="paper").optimal_length
    assert f"Optimal length: {optimal}" in printed
    assert printed.count("\n> ") == optimal


def test_plan_plays_the_protocol_and_home_it_is_given(capsys):
    assert main(["plan", "--task", "setup-table", "--seed", "4", "--protocol", "heldout",
                 "--json"]) == 0
    heldout = json.loads(capsys.readouterr().out)
    assert heldout["goal"] == get_task("setup-table").sample(4).goal_text
    assert main(["plan", "--task", "setup-table", "--seed", "4", "--home-seed", "2",
                 "--json"]) == 0
    other_home = json.loads(capsys.readouterr().out)
    instance = get_task("setup-table").sample(4, protocol="paper", home_seed=2)
    assert other_home["script"] == [instance.world.action_script(a) for a in plan(instance)]


def test_tasks_prints_a_row_per_task_and_protocol(capsys):
    assert main(["tasks", "--episodes", "5", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [(r["task"], r["protocol"]) for r in rows] == [
        (t, p) for t in ("setup-table", "prepare-food", "turn-on-tv") for p in ("paper", "heldout")]
    assert all(r["episodes"] == 5 and 0 <= r["random_success"] <= 1 for r in rows)
    assert main(["tasks", "--task", "turn-on-tv", "--protocol", "paper", "--episodes", "3"]) == 0
    table = capsys.readouterr().out
    assert "| Turn on TV | paper |" in table and "heldout" not in table
    assert main(["tasks", "--episodes", "0"]) == 2
    assert "--episodes must be >= 1" in capsys.readouterr().err
