"""Critic options and budgets of a sweep: the [critic] table, the flags, the dry run."""

import pytest

from vias.cli import main
from vias.experiments.grid import SweepError, SweepSpec, load_sweep_file
from vias.experiments.reproduce import quick_plan

TOML = """
tasks = "setup-table"
methods = ["tdqn", "tdqn-vias"]
critics = ["openai:my-model"]
seeds = "0-1"
steps = 100
[overrides]
critic_budget = 40
[critic]
base_url = "http://127.0.0.1:9/v1"
mode = "yesno"
temperature = 0
"""


def test_the_critic_table_reaches_every_run_that_asks_a_critic(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text(TOML)
    spec = load_sweep_file(path)
    runs = {run.method: run.config for run in spec.expand()}
    assert runs["tdqn-vias"].critic_options == {"base_url": "http://127.0.0.1:9/v1",
                                                "mode": "yesno", "temperature": 0.0}
    assert runs["tdqn-vias"].critic_budget == 40
    assert runs["tdqn"].critic_options == {}
    again = SweepSpec.from_dict(spec.to_dict())
    assert [r.config.to_dict() for r in again.expand()] == [
        r.config.to_dict() for r in spec.expand()]


def test_yaml_works_alike(tmp_path):
    path = tmp_path / "sweep.yaml"
    path.write_text("tasks: setup-table\nmethods: [tdqn-vas]\ncritics: [minilm]\n"
                    "seeds: 0\ncritic:\n  tau: 0.2\n")
    assert load_sweep_file(path).expand()[0].config.critic_options == {"tau": 0.2}


def test_an_option_that_a_critic_of_the_grid_does_not_know_is_an_error():
    with pytest.raises(SweepError, match=r"\[critic\] table: unknown critic option 'mode' for "
                                         r"minilm; valid keys: tau"):
        SweepSpec.create(tasks="setup-table", methods="tdqn-vias",
                         critics="openai:m,minilm", seeds=0, critic={"mode": "yesno"})


def test_sweep_flags_and_dry_run_sum_the_queries(tmp_path, capsys):
    code = main(["sweep", "--out", str(tmp_path / "runs"), "--tasks", "setup-table",
                 "--methods", "tdqn,tdqn-vas", "--critics", "openai:my-model", "--seeds",
                 "0-1", "--steps", "100", "--set", "query_every=4",
                 "--critic-option", "base_url=http://127.0.0.1:9/v1",
                 "--critic-option", "price_input=1", "--critic-option", "price_output=1",
                 "--critic-budget", "10", "--dry-run"])
    printed = capsys.readouterr().out
    assert code == 0
    assert printed.count("(about 25 critic queries, 10 to send)") == 2
    assert "critic queries of the runs to do: about 50" in printed
    assert "--critic-option base_url=http://127.0.0.1:9/v1" in printed
    assert "--set critic_budget=10" in printed
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").rglob("*.pt"))


def test_sweep_rejects_a_bad_option_in_one_line(tmp_path, capsys):
    code = main(["sweep", "--out", str(tmp_path), "--critics", "openai:m", "--critic-option",
                 "max_concurrency=0", "--dry-run"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "max_concurrency" in err


def test_reproduce_gives_options_to_its_critic_only():
    plan = quick_plan(critic="openai:my-model", critic_options={"mode": "yesno"},
                      critic_settings={"critic_budget": 7})
    runs = plan.runs()
    assert len(runs) == len(quick_plan().runs())
    for run in (r for r in runs if r.critic is not None):  # TDQN asks no critic
        mine = run.critic == "openai:my-model"
        assert (run.config.critic_options == {"mode": "yesno"}) == mine
        assert (run.config.critic_budget == 7) == mine


def test_reproduce_dry_run_prints_the_plans_queries(tmp_path, capsys):
    code = main(["reproduce", "--quick", "--critic", "minilm", "--critic-option", "tau=0.2",
                 "--critic-budget", "100", "--out", str(tmp_path / "runs"), "--dry-run"])
    printed = capsys.readouterr().out
    assert code == 0  # six runs ask minilm (TDQN+VIAS and LLM-greedy, 3 seeds), 100 at most
    assert "critic minilm (language model): about 600 queries left" in printed
    assert not any((tmp_path / "runs").rglob("*.pt"))


def test_critic_options_are_not_overrides():
    with pytest.raises(SweepError, match=r"\[critic\] table"):
        SweepSpec.create(tasks="setup-table", methods="tdqn-vas", critics="minilm", seeds=0,
                         overrides={"critic_options": {"tau": 0.2}})
