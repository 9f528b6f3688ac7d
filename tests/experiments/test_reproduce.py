"""`vias reproduce`: the quick and the full plan, and the command end to end on a tiny plan."""

from __future__ import annotations

import re

from experiments_testlib import tiny_overrides

from vias.cli import build_parser, main
from vias.cli.reproduce import plan_from_args
from vias.experiments import estimate, reproduce
from vias.experiments.grid import SweepSpec
from vias.experiments.sweep import format_duration
from vias.methods import PAPER_METHODS
from vias.train.folder import RunFolder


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


def tiny_plan_of(tmp_path, tiny):
    def tiny_plan(out=None, critic="minilm", protocol="paper", overrides=None):
        settings = {**tiny_overrides(tiny, eval_every=40), **(overrides or {})}
        learners = SweepSpec.create(tasks="setup-table", methods="tdqn", seeds="0-1",
                                    steps=80, overrides=settings)
        references = SweepSpec.create(tasks="setup-table", methods="llm-greedy",
                                      critics="oracle", seeds="0-1", steps=80,
                                      overrides=settings)
        return reproduce.Plan([learners, references], tmp_path / "runs", "tiny")

    return tiny_plan


def test_reproduce_command_end_to_end(tmp_path, monkeypatch, capsys, tiny):
    monkeypatch.setattr(reproduce, "quick_plan", tiny_plan_of(tmp_path, tiny))
    assert main(["reproduce", "--quick", "--workers", "2"]) == 0
    printed = capsys.readouterr().out
    assert "steps to 0.9" in printed and "LLM-greedy" in printed and "TDQN" in printed
    assert "report: " in printed
    # one count over every run of every part and seed, ending at the whole job
    counts = re.findall(r"^\[(\d+)/(\d+) done", printed, flags=re.MULTILINE)
    assert {total for _, total in counts} == {"4"}
    assert counts[-1] == ("4", "4")
    report = tmp_path / "runs" / "report"
    assert (report / "report.html").is_file() and (report / "figure2.png").is_file()
    assert "vias reproduce --quick" in (report / "report.md").read_text()


def test_set_reaches_every_run_and_a_bad_field_stops_before_any(tmp_path, capsys):
    args = build_parser().parse_args(["reproduce", "--set", "batch_size=64", "--set",
                                      "vas_lambda=0.3", "--device", "cpu"])
    runs = plan_from_args(args).runs()
    assert {run.config.agent.batch_size for run in runs} == {64}
    assert {run.config.agent.vas_lambda for run in runs} == {0.3}
    assert {run.config.eval_episodes for run in runs} == {30}  # the plan's own settings stay
    quick = plan_from_args(build_parser().parse_args(["reproduce", "--quick", "--set",
                                                      "batch_size=16"])).runs()
    assert {run.config.agent.batch_size for run in quick} == {16}
    out = tmp_path / "runs"
    for flags, problem in ((["--set", "batch_sze=64"], "unknown config field 'batch_sze'"),
                           (["--set", "batch_size=0"], "batch_size"),
                           (["--set", "steps=10"], "set by the sweep grid"),
                           (["--set", "novalue"], "expected FIELD=VALUE")):
        assert main(["reproduce", "--quick", "--out", str(out), *flags]) == 2
        error = capsys.readouterr().err
        assert error.startswith("vias reproduce: error: ") and problem in error
        assert len(error.strip().splitlines()) == 1
    assert not out.exists()  # refused before any run


def test_dry_run_lists_states_cpu_hours_and_queries(tmp_path, monkeypatch, capsys, tiny):
    monkeypatch.setattr(reproduce, "quick_plan", tiny_plan_of(tmp_path, tiny))
    monkeypatch.setattr(estimate, "calibrate", lambda: estimate.Rates(step=5.0, sample=1.0))
    plan = reproduce.quick_plan()
    finished, resumable = plan.runs()[:2]
    for run, rows in ((finished, 80), (resumable, 40)):  # a finished run, one stopped halfway
        folder = RunFolder(plan.out / run.path)
        folder.prepare(run.config)
        folder.write_metrics([{"step": 0}, {"step": rows}])
    done = RunFolder(plan.out / finished.path)
    done.write_json(done.result_path, {"cpu_seconds": {"acting": 3000.0, "td_updates": 600.0}})
    RunFolder(plan.out / resumable.path).checkpoint_path.write_bytes(b"")
    assert main(["reproduce", "--quick", "--dry-run"]) == 0
    printed = capsys.readouterr().out
    assert f"finished  {finished.path}  ran 1h00m CPU\n" in printed
    assert "the finished runs took 1.0 CPU hours" in printed
    seconds = estimate.plan_seconds(plan.runs(), estimate.calibrate())
    half = format_duration(seconds[resumable.path] / 2)  # what its last evaluation left
    assert f"resume    {resumable.path}  ~{half} CPU" in printed
    assert "4 run(s) under" in printed and "1 finished, 1 to resume, 2 to start" in printed
    assert "CPU hours" in printed and "an estimate" in printed
    assert "critic oracle (not a language model): about" in printed
    assert not (plan.out / "sweep.json").exists()  # nothing ran
    left = seconds[resumable.path] / 2 + sum(seconds[run.path] for run in plan.runs()[2:])
    assert f"{left / 3600:.1f} CPU hours" in printed
