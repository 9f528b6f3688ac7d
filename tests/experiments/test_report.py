"""Reports: a real small sweep, missing runs, the paper's Table 2, ablation sections."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import pytest
from experiments_testlib import fake_run, tiny_overrides

from vias.cli import main
from vias.experiments.grid import SweepSpec
from vias.experiments.report import format_seeds, write_report
from vias.experiments.sweep import record_sweep, run_sweep

_SWEPT: dict[str, object] = {}


@pytest.fixture
def swept(tmp_path_factory, tiny):
    """A real sweep of 2 methods x 2 seeds (made once); sweep.json also expects a third seed."""
    if "out" in _SWEPT:
        return _SWEPT["out"]
    out = tmp_path_factory.mktemp("sweep") / "runs"
    grid = dict(tasks="setup-table", methods="tdqn,tdqn-vias", critics="oracle:0.05", steps=120,
                overrides=tiny_overrides(tiny, eval_every=40))
    spec = SweepSpec.create(seeds="0-1", **grid)
    summary = run_sweep(spec, out, workers=2)
    assert summary.ok and len(summary.done) == 4
    bigger = SweepSpec.create(seeds="0-2", **grid)
    record_sweep(out, bigger, bigger.expand(), bigger.command(out))  # seed 2: never run
    _SWEPT["out"] = out
    return out


def test_report_of_a_real_sweep(swept, tmp_path):
    result = write_report(swept, tmp_path / "report")
    for name in ("report.md", "report.html", "figure2.png", "figure2.svg", "summary.json"):
        assert (tmp_path / "report" / name).stat().st_size > 0, name
    assert (tmp_path / "report" / "figure2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    saved = json.loads((tmp_path / "report" / "summary.json").read_text())
    for root in (saved["root"], *(s["root"] for s in saved["sections"])):  # relative paths
        assert not Path(root).is_absolute() and (tmp_path / "report" / root).resolve().is_dir()
    assert (tmp_path / "report" / saved["root"]).resolve() == Path(swept).resolve()
    assert "<svg" in (tmp_path / "report" / "figure2.svg").read_text()
    markdown = result.markdown.read_text()
    assert "![Figure 2" in markdown and "(figure2.png)" in markdown
    # Table 2: this sweep's critic, labelled as no language model, beside the paper's numbers
    assert "Table 2" in markdown
    assert "oracle:0.05 (not a language model)" in markdown
    for column in ("GPT-4o (paper)", "Gemini-2.0 (paper)", "Claude-3.5 (paper)"):
        assert column in markdown
    table2 = result.summary["sections"][0]["table2"]
    rows = {row[0]: row for row in table2["rows"]}
    assert rows["Turn on TV"][-3:] == ["0.91 ± 0.09", "0.96 ± 0.06", "0.94 ± 0.07"]
    assert rows["Prepare Food"][-3:] == ["0.99 ± 0.01", "1.00 ± 0.00", "0.95 ± 0.06"]
    assert re.match(r"\d\.\d\d ± \d\.\d\d \(n=2\)", rows["Setup Table"][1])
    # sample efficiency and critic usage
    assert "Sample efficiency" in markdown and "steps to 0.9 / TDQN" in markdown
    assert "Critic usage" in markdown and "cache hit rate" in markdown
    groups = result.summary["sections"][0]["groups"]
    assert {(g["method"], tuple(g["seeds"])) for g in groups} == {
        ("tdqn", (0, 1)), ("tdqn-vias", (0, 1))}
    for group in groups:
        assert group["steps"] == [0.0, 40.0, 80.0, 120.0]
        assert all(lo <= m <= hi for lo, m, hi in
                   zip(group["low"], group["mean"], group["high"], strict=True))
    vias = next(g for g in groups if g["method"] == "tdqn-vias")
    assert vias["critic_usage"]["queries"] > 0
    # the weights each run gave the critic's terms, as the runs recorded them
    runs = sorted((Path(swept) / "setup-table" / "tdqn-vias" / "oracle-0.05").glob("seed*"))
    recorded = [json.loads((run / "result.json").read_text())["vis"] for run in runs]
    assert [w["init"] for w in vias["critic_weights"]] == [r["critic_trust"] for r in recorded]
    assert [w["vas"] for w in vias["critic_weights"]] == [r["critic_vas_trust"] for r in recorded]
    assert "Critic weights" in markdown and "VAS weight" in markdown
    # the missing runs of seed 2, and the commands
    missing = result.summary["sections"][0]["missing"]
    assert sorted(missing) == ["setup-table/tdqn-vias/oracle-0.05/seed2: not started",
                               "setup-table/tdqn/none/seed2: not started"]
    assert "seed 2: not started (none of their 2 run(s))" in markdown
    assert "Seeds with every run finished: 0-1 (of 0-2)" in markdown
    assert "vias sweep --tasks setup-table --methods tdqn,tdqn-vias" in markdown
    # versions and machine
    assert "torch" in markdown and "cpus" in markdown and "python" in markdown
    text = result.efficiency_text()
    assert "TDQN+VIAS" in text and "steps to 0.9" in text


def test_html_is_self_contained(swept, tmp_path):
    result = write_report(swept, tmp_path / "report")
    page = result.html.read_text()
    images = re.findall(r"<img [^>]*src='([^']+)'", page)
    assert images and all(src.startswith("data:image/png;base64,") for src in images)
    png = base64.b64decode(images[0].split(",", 1)[1])
    assert png == (tmp_path / "report" / "figure2.png").read_bytes()
    assert "<table>" in page and "class=paper" in page
    assert "http://" not in page and "https://" not in page


def test_report_with_unfinished_and_absent_runs(tmp_path, tiny):
    spec = SweepSpec.create(tasks="setup-table", methods="tdqn", seeds="0-2", steps=200)
    record_sweep(tmp_path, spec, spec.expand(), spec.command(tmp_path))
    fake_run(tiny, tmp_path / "setup-table/tdqn/none/seed0", [(0, 0.0), (100, 0.3), (200, 0.6)],
             steps=200)
    fake_run(tiny, tmp_path / "setup-table/tdqn/none/seed1", [(0, 0.0), (100, 0.1)], steps=200,
             seed=1, finished=False)
    result = write_report(tmp_path, tmp_path / "report")
    missing = result.summary["sections"][0]["missing"]
    assert "setup-table/tdqn/none/seed2: not started" in missing
    assert ("setup-table/tdqn/none/seed1: unfinished (last evaluation at step 100 of 200)"
            in missing)
    (group,) = result.summary["sections"][0]["groups"]
    assert group["seeds"] == [0]  # unfinished runs stay out unless asked for
    again = write_report(tmp_path, tmp_path / "report2", include_unfinished=True)
    assert again.summary["sections"][0]["groups"][0]["seeds"] == [0, 1]


def test_empty_folder_gives_a_readable_report(tmp_path):
    result = write_report(tmp_path, tmp_path / "report")
    assert "No runs found" in result.markdown.read_text()
    assert result.html.is_file()


def test_ablation_sections_and_reference_line(tmp_path, tiny):
    from vias.agent.config import AgentConfig

    def agent(value):
        return AgentConfig(hidden_size=32, embedding_dim=16, batch_size=16,
                           learning_starts=40, target_sync_every=50, buffer_size=2000,
                           per_beta_steps=200, vas_lambda=value)

    main_runs = tmp_path / "setup-table"
    for seed in (0, 1):
        fake_run(tiny, main_runs / f"tdqn/none/seed{seed}", [(0, 0.0), (500, 0.4), (1000, 0.9)],
                 method="tdqn", seed=seed, steps=1000)
        fake_run(tiny, main_runs / f"tdqn-vias/oracle/seed{seed}",
                 [(0, 0.6), (500, 0.95), (1000, 1.0)], method="tdqn-vias", seed=seed,
                 steps=1000, critic_stats={"queries": 10, "hits": 5})
    fake_run(tiny, main_runs / "llm-greedy/oracle/seed0", [(0, 0.7)], method="llm-greedy",
             steps=1000)
    ablation = tmp_path / "ablation-beta"
    spec = SweepSpec.create(tasks="setup-table", methods="tdqn-vias", baselines="tdqn",
                            critics="oracle", seeds="0", steps=1000,
                            vary={"vas_lambda": [0.0, 3.0]}, name="ablation-beta")
    record_sweep(ablation, spec, spec.expand(), spec.command(tmp_path))
    for value in (0.0, 3.0):
        fake_run(tiny, ablation / f"vas_lambda-{value}/setup-table/tdqn-vias/oracle/seed0",
                 [(0, 0.1), (1000, 0.5 + value / 10)], method="tdqn-vias", steps=1000,
                 agent=agent(value))
    result = write_report(tmp_path, tmp_path / "report")
    titles = [s["title"] for s in result.summary["sections"]]
    assert titles == ["Runs", "Sweep ablation-beta"]
    main_section, ablation_section = result.summary["sections"]
    assert not main_section["ablation"] and ablation_section["ablation"]
    assert (tmp_path / "report" / "figure2.png").is_file()
    assert (tmp_path / "report" / "ablation-beta-ablation.png").is_file()
    assert (tmp_path / "report" / "ablation-beta-ablation.svg").is_file()
    labels = [g["label"] for g in ablation_section["groups"]]
    assert labels == ["TDQN+VIAS [oracle] (vas_lambda=0.0)", "TDQN+VIAS [oracle] (vas_lambda=3.0)"]
    assert ablation_section["missing"] == ["baseline/setup-table/tdqn/none/seed0: not started"]
    greedy = next(g for g in main_section["groups"] if g["method"] == "llm-greedy")
    assert greedy["steps"] == [0.0] and greedy["final_mean"] == pytest.approx(0.7)
    vias = next(g for g in main_section["groups"] if g["method"] == "tdqn-vias")
    assert vias["steps_to"] == {"0.5": 0.0, "0.9": 500.0}
    assert vias["ratio_to_tdqn_0.9"] == "0.50"
    assert vias["critic_usage"]["queries"] == 20
    markdown = result.markdown.read_text()
    assert "## Sweep ablation-beta" in markdown and "50.0%" in markdown


def test_cli_report(swept, tmp_path, capsys):
    assert main(["report", str(swept), "--out", str(tmp_path / "r")]) == 0
    printed = capsys.readouterr().out
    assert "report: " in printed and "TDQN+VIAS" in printed and "missing" in printed
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["sections"]
    assert main(["report", str(tmp_path / "absent")]) == 2


def test_missing_runs_are_grouped_by_untouched_seed(tmp_path, tiny):
    spec = SweepSpec.create(tasks="setup-table", methods="tdqn", seeds="0-4", steps=200)
    record_sweep(tmp_path, spec, spec.expand(), spec.command(tmp_path))
    fake_run(tiny, tmp_path / "setup-table/tdqn/none/seed0", [(0, 0.0), (200, 0.5)], steps=200)
    fake_run(tiny, tmp_path / "setup-table/tdqn/none/seed2", [(0, 0.0), (100, 0.1)], steps=200,
             seed=2, finished=False)
    result = write_report(tmp_path, tmp_path / "report")
    markdown = result.markdown.read_text()
    assert "Seeds with every run finished: 0 (of 0-4)" in markdown
    assert "setup-table/tdqn/none/seed2: unfinished (last evaluation at step 100 of 200)" \
        in markdown
    assert "seeds 1, 3-4: not started (none of their 3 run(s))" in markdown
    assert "seed1: not started" not in markdown
    # the summary keeps one entry per missing run
    assert len(result.summary["sections"][0]["missing"]) == 4


@pytest.mark.parametrize(("seeds", "text"), [
    ([], ""), ([3], "3"), ([0, 1, 2], "0-2"), ([5, 0, 1, 7, 8, 2], "0-2, 5, 7-8")])
def test_format_seeds(seeds, text):
    assert format_seeds(seeds) == text


def test_kept_data_rebuilds_the_same_report(swept, tmp_path):
    first = write_report(swept, tmp_path / "report", keep_data=True)
    data = tmp_path / "report" / "data"
    assert (data / "sweep.json").is_file() and (data / "sweep-log.jsonl").is_file()
    kept = sorted(p.relative_to(data).as_posix() for p in data.rglob("*") if p.is_file())
    assert "setup-table/tdqn/none/seed0/metrics.csv" in kept
    assert not any(name.endswith(".pt") or "/events" in name for name in kept)  # light copy
    assert "--keep-data" in first.markdown.read_text()
    again = write_report(data, tmp_path / "again")

    def numbers(result):
        return [{k: g[k] for k in ("method", "seeds", "steps", "mean", "low", "high")}
                for g in result.summary["sections"][0]["groups"]]

    assert numbers(again) == numbers(first)
    assert again.summary["sections"][0]["missing"] == first.summary["sections"][0]["missing"]


def test_kept_data_inside_the_runs_is_refused(swept, capsys):
    assert main(["report", str(swept), "--keep-data", "--quiet"]) == 2  # default out: RUNS/report
    assert "outside" in capsys.readouterr().err
    assert not (swept / "report" / "data").exists()


def test_curves_flat_at_zero_are_named_in_their_panel(tmp_path, tiny):
    for method, critic in (("tdqn", None), ("tdqn-vias", "oracle:0.05")):
        fake_run(tiny, tmp_path / f"prepare-food/{method}/x/seed0", [(0, 0.0), (200, 0.0)],
                 steps=200, task="prepare-food", method=method, critic=critic)
    fake_run(tiny, tmp_path / "setup-table/tdqn/none/seed0", [(0, 0.0), (200, 0.4)], steps=200)
    write_report(tmp_path, tmp_path / "report")
    svg = (tmp_path / "report" / "figure2.svg").read_text()
    assert svg.count("at 0 at every evaluation:") == 1  # Prepare Food only
    assert "TDQN+VIAS" in svg


def test_legend_columns_fit_the_figure_width():
    from vias.experiments.report import _legend_columns

    long = ["TDQN", "TDQN+VIAS [minilm]", "TDQN+VIAS [oracle:0.05]", "LLM-greedy [minilm]",
            "LLM-greedy [oracle:0.05]"]
    columns = _legend_columns(long, 6.0)  # one panel: 6 inches
    assert 1 <= columns < len(long)
    assert columns * (max(map(len, long)) + 6) <= 6.0 * 12
    short = ["TDQN", "TDQN+RS", "TDQN+VIS", "TDQN+VAS", "TDQN+VIAS", "LLM-greedy"]
    assert _legend_columns(short, 13.8) == 6  # three panels: one row


def test_a_mixed_critic_folder_also_gets_the_papers_figure_per_language_model(tmp_path, tiny):
    runs = tmp_path / "runs"
    curve = [(0, 0.0), (500, 0.4), (1000, 0.8)]
    fake_run(tiny, runs / "setup-table/tdqn/none/seed0", curve, method="tdqn", steps=1000)
    for method in ("tdqn-vias", "tdqn-vas"):
        fake_run(tiny, runs / f"setup-table/{method}/minilm/seed0", curve, method=method,
                 critic="minilm", steps=1000)
    fake_run(tiny, runs / "setup-table/tdqn-vias/oracle-0.05/seed0", [(0, 1.0), (1000, 1.0)],
             method="tdqn-vias", critic="oracle:0.05", steps=1000)
    fake_run(tiny, runs / "setup-table/tdqn-rs/hash/seed0", curve, method="tdqn-rs",
             critic="hash", steps=1000)  # one shaped method with this critic: no figure
    result = write_report(runs, tmp_path / "report")
    report = tmp_path / "report"
    assert (report / "ablation.png").is_file()
    assert (report / "figure2-minilm.png").is_file() and (report / "figure2-minilm.svg").is_file()
    assert not list(report.glob("figure2-hash*")) and not (report / "figure2.png").exists()
    markdown = result.markdown.read_text()
    assert "(figure2-minilm.png)" in markdown
    assert "Figure 2: the paper's methods with critic minilm" in markdown
    svg = (report / "figure2-minilm.svg").read_text()
    assert "TDQN+VAS" in svg and "TDQN+VIAS" in svg and "oracle:0.05" not in svg
    assert "TDQN+RS" not in svg


def test_aggregate_and_comparison_tables_with_their_verdicts(tmp_path, tiny, capsys):
    runs = tmp_path / "runs"
    levels = {"tdqn": [0.2, 0.3, 0.4], "tdqn-vis": [0.25, 0.3, 0.35],
              "tdqn-vias": [0.8, 0.9, 1.0], "tdqn-vas": [0.6]}  # VAS: one seed
    for method, finals in levels.items():
        critic = None if method == "tdqn" else "oracle"
        for seed, final in enumerate(finals):
            fake_run(tiny, runs / f"setup-table/{method}/{critic}/seed{seed}",
                     [(0, 0.0), (100, final / 2), (200, final)], method=method,
                     critic=critic, seed=seed, steps=200)
    result = write_report(runs, tmp_path / "report")
    markdown = result.markdown.read_text()
    assert "### Aggregate (rliable)" in markdown and "### Comparisons" in markdown
    assert "Agarwal et al. 2021" in markdown and "holds 0.5" in markdown  # the rule, stated
    statistics = result.summary["sections"][0]["statistics"]
    verdicts = {(c["x"], c["y"]): c["final"]["verdict"] for c in statistics["comparisons"]}
    assert verdicts == {
        ("TDQN+VIS [oracle]", "TDQN"): "within noise",
        ("TDQN+VAS [oracle]", "TDQN"): "no CI (1 seed)",
        ("TDQN+VIAS [oracle]", "TDQN"): "better",
        ("TDQN+VIAS [oracle]", "TDQN+VIS [oracle]"): "better",
        ("TDQN+VIAS [oracle]", "TDQN+VAS [oracle]"): "no CI (1 seed)",
    }
    vias = next(c for c in statistics["aggregate"] if c["method"] == "tdqn-vias")
    assert vias["final"]["value"] == pytest.approx(0.9)
    assert vias["final"]["low"] <= 0.9 <= vias["final"]["high"]
    assert re.search(r"\| Setup Table \| TDQN\+VIAS \[oracle\] \| TDQN \| 3 / 3 \| 1\.00 "
                     r"\[1\.00, 1\.00\] \| better \|", markdown)
    assert "0.60 (no CI: 1 seed)" in markdown
    again = write_report(runs, tmp_path / "again")
    assert again.summary["sections"][0]["statistics"] == statistics  # bit for bit
    assert main(["report", str(runs), "--out", str(tmp_path / "cli")]) == 0
    printed = capsys.readouterr().out
    assert "IQM [95% CI]" in printed and "within noise" in printed
