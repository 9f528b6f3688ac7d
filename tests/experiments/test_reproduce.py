"""`vias reproduce`: the quick and the full plan, and the command end to end on a tiny plan."""

from __future__ import annotations

from experiments_testlib import tiny_overrides

from vias.cli import main
from vias.experiments import reproduce
from vias.experiments.grid import SweepSpec
from vias.methods import PAPER_METHODS


def test_quick_plan():
    plan = reproduce.quick_plan()
    (spec,) = plan.parts
    assert spec.tasks == ["setup-table"] and spec.seeds == [0, 1, 2]
    assert spec.critics == ["minilm", reproduce.QUICK_ORACLE]
    assert {"tdqn", "tdqn-vias"} <= set(spec.methods)
    runs = spec.expand()
    learning = {(r.method, r.critic) for r in runs if r.method != "llm-greedy"}
    assert learning == {("tdqn", None), ("tdqn-vias", "minilm"),
                        ("tdqn-vias", reproduce.QUICK_ORACLE)}
    for seed in (0, 1, 2):  # every method on the same seeds
        assert {(r.method, r.critic) for r in runs if r.seed == seed} >= learning
    assert reproduce.quick_plan(critic=reproduce.QUICK_ORACLE).parts[0].critics == [
        reproduce.QUICK_ORACLE]
    assert all(r.config.steps == reproduce.QUICK_STEPS for r in runs)
    assert all(r.config.eval_every == 500 for r in runs)
    assert str(plan.out) == reproduce.QUICK_OUT
    assert all(r.config.protocol == "paper" for r in runs)  # the paper's protocol
    heldout = reproduce.quick_plan(protocol="heldout").runs()
    assert all(r.config.protocol == "heldout" for r in heldout)


def test_full_plan_is_the_papers_grid_with_critics_of_known_quality_beside_it():
    plan = reproduce.full_plan("elsewhere")
    paper, known = plan.parts
    assert len(paper.tasks) == 3 and paper.seeds == list(range(10))
    assert [m for m in paper.methods if m != "llm-greedy"] == list(PAPER_METHODS)
    assert paper.critics == ["minilm"]
    assert known.methods == ["tdqn-vias", "llm-greedy"]
    assert known.critics == list(reproduce.FULL_REFERENCE_CRITICS)
    runs = plan.runs()
    learning = [r for r in runs if r.method != "llm-greedy"]
    assert len(learning) == 3 * 10 * (5 + len(reproduce.FULL_REFERENCE_CRITICS))
    assert len({r.path for r in runs}) == len(runs)  # no two runs share a folder
    assert all(r.config.steps == 20_000 and r.config.eval_every == 1000 for r in runs)
    assert all(r.config.eval_episodes == 30 for r in runs)
    assert all(r.config.protocol == "paper" for r in runs)
    seeds = [r.seed for r in runs]
    assert seeds == sorted(seeds)  # seed-major across the parts: a stopped grid has whole seeds
    assert str(plan.out) == "elsewhere"
    # a reference critic given as --critic is not run twice
    assert "oracle:0.05" not in reproduce.full_plan(critic="oracle:0.05").parts[1].critics


def test_reproduce_command_end_to_end(tmp_path, monkeypatch, capsys, tiny):
    def tiny_plan(out=None, critic="minilm", protocol="paper"):
        spec = SweepSpec.create(tasks="setup-table", methods="tdqn,llm-greedy",
                                critics="oracle", seeds="0", steps=80,
                                overrides=tiny_overrides(tiny, eval_every=40))
        return reproduce.Plan([spec], tmp_path / "runs", "tiny")

    monkeypatch.setattr(reproduce, "quick_plan", tiny_plan)
    assert main(["reproduce", "--quick", "--workers", "2"]) == 0
    printed = capsys.readouterr().out
    assert "steps to 0.9" in printed and "LLM-greedy" in printed and "TDQN" in printed
    assert "report: " in printed
    report = tmp_path / "runs" / "report"
    assert (report / "report.html").is_file() and (report / "figure2.png").is_file()
    assert "vias reproduce --quick" in (report / "report.md").read_text()
