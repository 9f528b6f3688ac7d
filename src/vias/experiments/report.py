"""The report of a folder of runs: the paper's Figure 2 and Table 2, sample efficiency, costs.

    result = write_report("runs/", "report/")

writes into ``report/``:

- ``figure2.png`` / ``.svg``: one panel per task, success rate against environment steps,
  mean over seeds with a 95% bootstrap band over seeds, one line per method, LLM-greedy as a
  dashed horizontal reference. A folder whose runs differ by critic or by a varied setting
  (an ablation sweep) gets ``ablation.png`` / ``.svg`` instead, one line per variant, and
  beside it ``figure2-<critic>.png`` / ``.svg`` for each language-model critic that two or
  more of the paper's shaped methods ran with: TDQN, those methods and LLM-greedy alone;
- ``report.md`` and a self-contained ``report.html`` (figures embedded as PNG): the
  figures; Table 2 (final success of TDQN+VIAS by critic and task, next to the paper's
  numbers, which are marked as the paper's); sample efficiency per task and method (success
  at step 0, steps to 0.5 and 0.9 on the mean curve, normalised area under the curve, final
  success, steps to 0.9 relative to TDQN's); the aggregate statistics across seeds
  (:mod:`vias.experiments.statistics`, with rliable: IQMs with stratified bootstrap
  intervals, and probabilities of improvement over TDQN with a verdict each); critic usage
  (queries, cache hit rate, failures, tokens, cost); the runs the sweeps expected that are
  missing or unfinished; the commands (from ``sweep.json``); the versions and the machine;
- ``summary.json``: the same numbers for programs.

A sub-folder holding its own ``sweep.json`` (an ablation sweep run with ``name``, e.g.
``runs/ablation-beta/``) becomes a section of its own, with figures prefixed by its name.
Only finished runs enter the figures and tables unless ``include_unfinished``. A run folder
that cannot be read (a damaged config, metrics or result file) enters no figure, table or
seed count: it is listed under the missing runs with what is wrong, and in
``ReportResult.damaged``.
"""

from __future__ import annotations

import base64
import datetime as dt
import html
import json
import os
import platform
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from vias.experiments.analysis import (
    THRESHOLDS,
    Aggregate,
    DamagedRun,
    Run,
    critic_label,
    find_run_folders,
    group_runs,
    ratio_to_tdqn,
    scan_runs,
)
from vias.experiments.curve import (
    CURVE_FILE,
    CURVE_METHODS,
    CurveError,
    curve_points,
    draw_curve,
    predict,
    save_curve,
)
from vias.experiments.grid import is_language_model, safe_name, variant_title
from vias.experiments.statistics import (
    METRIC_TITLES,
    METRICS,
    NOISE_RULE,
    Statistics,
    StatisticsConfig,
    StatisticsUnavailable,
    section_statistics,
    verdict,
)
from vias.experiments.sweep import (
    LOG_FILE,
    SWEEP_FILE,
    expected_runs,
    read_log,
    read_sweep_record,
)
from vias.games import task_title
from vias.home.tasks import TASKS
from vias.methods import METHODS

# The paper's Table 2: success rates of TDQN+VIAS with three LLMs (mean +- std).
PAPER_TABLE2: dict[str, dict[str, tuple[float, float]]] = {
    "GPT-4o": {"setup-table": (1.00, 0.00), "prepare-food": (0.99, 0.01),
               "turn-on-tv": (0.91, 0.09)},
    "Gemini-2.0": {"setup-table": (1.00, 0.00), "prepare-food": (1.00, 0.00),
                   "turn-on-tv": (0.96, 0.06)},
    "Claude-3.5": {"setup-table": (1.00, 0.00), "prepare-food": (0.95, 0.06),
                   "turn-on-tv": (0.94, 0.07)},
}
PAPER_MARK = "(paper)"
METHOD_COLORS = {
    "tdqn": "#7f7f7f",
    "tdqn-rs": "#ff7f0e",
    "tdqn-vis": "#2ca02c",
    "tdqn-vas": "#9467bd",
    "tdqn-vias": "#d62728",
    "tdqn-vias-rs": "#8c564b",
    "llm-greedy": "#1f77b4",
}
NOT_REACHED = "not reached"


# -- document blocks, rendered to Markdown and HTML -------------------------------------
@dataclass
class Table:
    headers: list[str]
    rows: list[list[str]]


@dataclass
class FigureRef:
    png: Path
    svg: Path
    caption: str


Block = tuple[str, Any]  # ("h1"|"h2"|"h3"|"p"|"code"|"list", text or items) or ("table", Table)


def text_table(table: Table) -> str:
    """A plain-text table for the terminal."""
    widths = [len(h) for h in table.headers]
    for row in table.rows:
        widths = [max(w, len(c)) for w, c in zip(widths, row, strict=True)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(table.headers, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    for row in table.rows:
        lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)))
    return "\n".join(lines)


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def to_markdown(blocks: Sequence[Block]) -> str:
    out: list[str] = []
    for kind, content in blocks:
        if kind in ("h1", "h2", "h3"):
            out.append("#" * int(kind[1]) + " " + content)
        elif kind == "p":
            out.append(content)
        elif kind == "code":
            out.append("```\n" + content + "\n```")
        elif kind == "list":
            out.append("\n".join(f"- {item}" for item in content) if content else "- (none)")
        elif kind == "table":
            rows = [content.headers, ["---"] * len(content.headers), *content.rows]
            out.append("\n".join("| " + " | ".join(_md_cell(c) for c in row) + " |"
                                 for row in rows))
        elif kind == "figure":
            out.append(f"![{content.caption}]({content.png.name})\n\n*{content.caption}* "
                       f"([SVG]({content.svg.name}))")
    return "\n\n".join(out) + "\n"


HTML_STYLE = """
body { font-family: system-ui, sans-serif; max-width: 1200px; margin: 2em auto; padding: 0 1em;
       color: #222; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.6em; text-align: left; }
th { background: #f3f3f3; }
td.paper, th.paper { background: #fff6e0; }
pre { background: #f6f6f6; padding: 0.8em; overflow-x: auto; }
figure { margin: 1em 0; } img { max-width: 100%; }
figcaption { font-style: italic; color: #555; }
"""


def to_html(blocks: Sequence[Block], title: str) -> str:
    e = html.escape
    out = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
           f"<title>{e(title)}</title><style>{HTML_STYLE}</style></head><body>"]
    for kind, content in blocks:
        if kind in ("h1", "h2", "h3"):
            out.append(f"<{kind}>{e(content)}</{kind}>")
        elif kind == "p":
            out.append(f"<p>{e(content)}</p>")
        elif kind == "code":
            out.append(f"<pre><code>{e(content)}</code></pre>")
        elif kind == "list":
            items = "".join(f"<li>{e(item)}</li>" for item in content) or "<li>(none)</li>"
            out.append(f"<ul>{items}</ul>")
        elif kind == "table":
            paper = [PAPER_MARK in h for h in content.headers]
            head = "".join(f"<th{' class=paper' if p else ''}>{e(h)}</th>"
                           for h, p in zip(content.headers, paper, strict=True))
            body = "".join(
                "<tr>" + "".join(f"<td{' class=paper' if p else ''}>{e(c)}</td>"
                                 for c, p in zip(row, paper, strict=True)) + "</tr>"
                for row in content.rows
            )
            out.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        elif kind == "figure":
            data = base64.b64encode(content.png.read_bytes()).decode("ascii")
            out.append(f"<figure><img alt='{e(content.caption)}' "
                       f"src='data:image/png;base64,{data}'>"
                       f"<figcaption>{e(content.caption)}</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


# -- sections ---------------------------------------------------------------------------
@dataclass
class Section:
    title: str
    root: Path
    prefix: str  # figure file prefix ("" for the top folder)
    runs: list[Run]  # the runs that enter the figures and tables
    all_runs: list[Run]  # every run that can be read
    record: dict[str, Any] | None
    groups: list[Aggregate] = field(default_factory=list)
    damaged: list[DamagedRun] = field(default_factory=list)  # run folders that cannot be read

    @property
    def tasks(self) -> list[str]:
        present = {g.task for g in self.groups}
        return [t for t in TASKS if t in present] + sorted(present - set(TASKS))

    @property
    def is_ablation(self) -> bool:
        critics = {g.critic for g in self.groups if g.critic is not None and not g.is_reference}
        return len(critics) > 1 or any(g.variant for g in self.groups)


def find_sections(root: Path, include_unfinished: bool) -> list[Section]:
    nested = sorted(p.parent for p in root.rglob(SWEEP_FILE) if p.parent != root)
    roots = [root, *nested]
    sections = []
    for index, section_root in enumerate(roots):
        inner = [p for p in nested if p != section_root and section_root in p.parents]
        scan = scan_runs(section_root, exclude=inner)
        runs = scan.runs
        record = read_sweep_record(section_root)
        if index and not runs and not scan.damaged and record is None:
            continue
        if index == 0 and not runs and not scan.damaged and record is None and nested:
            continue
        relative = section_root.relative_to(root).as_posix()
        title = "Runs" if index == 0 else f"Sweep {relative}"
        if record and record["sweeps"] and record["sweeps"][-1].get("grid", {}).get("name"):
            title = f"Sweep {record['sweeps'][-1]['grid']['name']}"
        used = [r for r in runs if r.finished or (include_unfinished and len(r.steps))]
        section = Section(title, section_root, "" if index == 0 else safe_name(relative) + "-",
                          used, runs, record, damaged=scan.damaged)
        section.groups = group_runs(used)
        sections.append(section)
    return sections


# -- figures ----------------------------------------------------------------------------
def _line_colors(groups: Sequence[Aggregate], by_method: bool) -> dict[int, str]:
    if by_method:
        return {id(g): METHOD_COLORS.get(g.method, "#333333") for g in groups}
    import matplotlib

    palette = matplotlib.colormaps["tab10"].colors
    labels: dict[str, str] = {}
    colors = {}
    for group in groups:
        key = _ablation_key(group)
        if key not in labels:
            labels[key] = matplotlib.colors.to_hex(palette[len(labels) % len(palette)])
        colors[id(group)] = labels[key]
    return colors


def _ablation_key(group: Aggregate) -> str:
    return f"{group.method}|{group.critic}|{json.dumps(group.variant, default=str)}"


def draw_figure(section: Section, stem: Path, title: str) -> FigureRef:
    """One panel per task, success vs steps with the bootstrap band; PNG and SVG."""
    import matplotlib
    from matplotlib.figure import Figure

    tasks = section.tasks or ["(no runs)"]
    figure = Figure(figsize=(max(6.0, 4.6 * len(tasks)), 4.3), layout="constrained")
    axes = figure.subplots(1, len(tasks), squeeze=False)[0]
    colors = _line_colors(section.groups, by_method=not section.is_ablation)
    x_max = max((float(g.steps[-1]) for g in section.groups if len(g.steps)), default=1.0)
    x_max = max(x_max, 1.0)
    handles: dict[str, Any] = {}
    for axis, task in zip(axes, tasks, strict=True):
        for group in (g for g in section.groups if g.task == task and len(g.mean)):
            color = colors[id(group)]
            label = group.label if section.is_ablation else _method_label(group)
            if group.is_reference:
                line = axis.axhline(float(group.mean.mean()), color=color, linestyle="--",
                                    linewidth=1.5, label=label)
            else:
                (line,) = axis.plot(group.steps, group.mean, color=color, linewidth=1.8,
                                    label=label, marker="o" if len(group.steps) < 3 else None)
                if len(group.runs) > 1:
                    axis.fill_between(group.steps, group.low, group.high, color=color,
                                      alpha=0.18, linewidth=0)
            handles.setdefault(label, line)
        flat = [(group.label if section.is_ablation else _method_label(group))
                for group in section.groups
                if group.task == task and len(group.mean) and not group.is_reference
                and not group.mean.any()]
        if len(flat) > 1:  # curves lying on top of each other at 0: say which they are
            axis.text(0.03, 0.96, "at 0 at every evaluation:\n" + "\n".join(flat),
                      transform=axis.transAxes, va="top", fontsize=8, color="#444444")
        axis.set_title(TASKS[task].title if task in TASKS else task)
        axis.set_xlim(0, x_max)
        axis.set_ylim(-0.03, 1.03)
        axis.set_xlabel("environment steps")
        axis.grid(alpha=0.3)
    axes[0].set_ylabel("success rate")
    if handles:
        figure.legend(list(handles.values()), list(handles), loc="outside lower center",
                      ncols=_legend_columns(list(handles), figure.get_figwidth()),
                      frameon=False)
    figure.suptitle(title, fontsize=11)
    png, svg = stem.with_suffix(".png"), stem.with_suffix(".svg")
    figure.savefig(png, dpi=110)
    with matplotlib.rc_context({"svg.fonttype": "none"}):  # text stays text in the SVG
        figure.savefig(svg)
    return FigureRef(png, svg, " ".join(title.split()))


PAPER_METHODS = ("tdqn", "tdqn-rs", "tdqn-vis", "tdqn-vas", "tdqn-vias")


def paper_figure_views(section: Section) -> list[tuple[str, Section]]:
    """The paper's Figure 2 inside a section that mixes critics: for each language-model
    critic that at least two of the paper's shaped methods ran with, a view of TDQN, those
    methods and LLM-greedy with that critic (settings left at their defaults)."""
    views = []
    critics = sorted({g.critic for g in section.groups
                      if g.critic is not None and is_language_model(g.critic)})
    for critic in critics:
        shaped = {g.method for g in section.groups
                  if g.critic == critic and g.method in PAPER_METHODS and not g.variant}
        if len(shaped) < 2:
            continue
        groups = [g for g in section.groups if not g.variant and (
            (g.method == "tdqn" and g.critic is None)
            or (g.critic == critic and g.method in (*PAPER_METHODS, "llm-greedy")))]
        views.append((critic, replace(section, groups=groups)))
    return views


def _legend_columns(labels: list[str], width_inches: float) -> int:
    """As many legend columns as fit the figure's width (about 12 characters an inch)."""
    per_entry = max(len(label) for label in labels) + 6  # the line sample and the gap
    return max(1, min(len(labels), 6, int(width_inches * 12 // per_entry)))


def _method_label(group: Aggregate) -> str:
    title = METHODS[group.method].title if group.method in METHODS else group.method
    return title


# -- tables -----------------------------------------------------------------------------
def _fmt(value: float | None, digits: int = 2) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _fmt_steps(value: float | None) -> str:
    return NOT_REACHED if value is None else str(round(value))


def _mean_std(group: Aggregate) -> str:
    if group.final_mean is None:
        return "—"
    return f"{group.final_mean:.2f} ± {group.final_std:.2f} (n={len(group.finals)})"


def table2(section: Section) -> Table | None:
    vias = [g for g in section.groups if g.method == "tdqn-vias"]
    columns: list[tuple[str, list[Aggregate]]] = []
    for group in vias:
        name = critic_label(group.critic)
        if group.variant:
            name += f" ({variant_title(group.variant)})"
        for label, members in columns:
            if label == name:
                members.append(group)
                break
        else:
            columns.append((name, [group]))
    headers = ["task", *(label for label, _ in columns),
               *(f"{llm} {PAPER_MARK}" for llm in PAPER_TABLE2)]
    rows = []
    present = {g.task for g in vias}
    household = [t for t in TASKS if t in present or not present - set(TASKS)]
    for task in household + sorted(present - set(TASKS)):  # text games: no paper numbers
        row = [task_title(task)]
        for _, members in columns:
            match = [g for g in members if g.task == task]
            row.append(_mean_std(match[0]) if match else "—")
        for numbers in PAPER_TABLE2.values():
            mean_std = numbers.get(task)
            row.append("—" if mean_std is None else f"{mean_std[0]:.2f} ± {mean_std[1]:.2f}")
        rows.append(row)
    return Table(headers, rows)


def sample_efficiency(section: Section) -> Table:
    ratios = ratio_to_tdqn(section.groups, 0.9)
    headers = ["task", "method", "critic", "seeds", "success at 0",
               *(f"steps to {level}" for level in THRESHOLDS), "AUC", "final success",
               "steps to 0.9 / TDQN"]
    if any(g.variant for g in section.groups):
        headers.insert(3, "variant")
    rows = []
    for group in section.groups:
        row = [
            TASKS[group.task].title if group.task in TASKS else group.task,
            _method_label(group),
            critic_label(group.critic),
            str(len(group.runs)),
            _fmt(group.success_at_zero),
            *(_fmt_steps(group.steps_to(level)) if not group.is_reference else "—"
              for level in THRESHOLDS),
            _fmt(group.auc),
            _mean_std(group),
            ratios[id(group)],
        ]
        if "variant" in headers:
            row.insert(3, variant_title(group.variant) or "—")
        rows.append(row)
    return Table(headers, rows)


def _task_title(task: str | None) -> str:
    if task is None:
        return "all tasks"
    return TASKS[task].title if task in TASKS else task


def aggregate_table(statistics: Statistics) -> Table:
    """The IQM of each score over seeds, with its stratified bootstrap interval."""
    headers = ["task", "method", "critic", "seeds",
               *(f"{METRIC_TITLES[m]} IQM [95% CI]" for m in METRICS)]
    with_variant = any(cell.variant for cell in statistics.cells)
    if with_variant:
        headers.insert(3, "variant")
    rows = []
    for cell in statistics.cells:
        row = [_task_title(cell.task), _method_label_of(cell.method), critic_label(cell.critic),
               str(len(cell.seeds)), *(getattr(cell, m).text() for m in METRICS)]
        if with_variant:
            row.insert(3, variant_title(cell.variant) or "—")
        rows.append(row)
    return Table(headers, rows)


def comparisons_table(statistics: Statistics) -> Table:
    """P(X > Y) of each comparison, its interval and its verdict, per score."""
    headers = ["task", "X", "Y", "seeds (X / Y)"]
    for metric in METRICS:
        headers += [f"P(X > Y), {METRIC_TITLES[metric]} [95% CI]",
                    f"{METRIC_TITLES[metric]} verdict"]
    rows = []
    for comparison in statistics.comparisons:
        row = [_task_title(comparison.task), comparison.x, comparison.y,
               " / ".join(str(len(seeds)) for seeds in comparison.seeds)]
        for metric in METRICS:
            probability = getattr(comparison, metric)
            row += [probability.text(), verdict(probability)]
        rows.append(row)
    return Table(headers, rows)


def _statistics_blocks(section: Section, config: StatisticsConfig | None
                       ) -> tuple[list[Block], list[Table], dict[str, Any] | None]:
    """The report's "Aggregate (rliable)" and "Comparisons" parts, their tables and their
    numbers for summary.json."""
    if not section.groups:
        return [], [], None
    try:
        statistics = section_statistics(section.groups, config)
    except StatisticsUnavailable as error:
        return ([("h3", "Aggregate (rliable)"), ("p", f"Not computed: {error}.")], [],
                {"unavailable": str(error)})
    if not statistics.cells:
        return [], [], statistics.as_dict()
    reps = statistics.config.reps
    aggregate, comparisons = aggregate_table(statistics), comparisons_table(statistics)
    blocks: list[Block] = [
        ("h3", "Aggregate (rliable)"),
        ("p", "Interquartile mean (IQM: the mean of the middle 50% of runs) over seeds of each "
              "run's normalised AUC (at the evaluation steps its group shares) and of its "
              "final success, with 95% stratified bootstrap confidence intervals "
              f"({reps} resamples of the runs, within each task for 'all tasks'; rliable, "
              "Agarwal et al. 2021). One seed gives no interval."),
        ("table", aggregate),
    ]
    if comparisons.rows:
        blocks += [
            ("h3", "Comparisons"),
            ("p", "P(X > Y): the probability that a run of X scores above a run of Y on the "
                  "same task (ties count one half), averaged over tasks for 'all tasks', with "
                  f"its 95% bootstrap interval (X's and Y's runs resampled apart). Verdict (read "
                  f"on the unrounded interval): {NOISE_RULE}. Each method is compared with TDQN, "
                  "and TDQN+VIAS with TDQN+VIS and TDQN+VAS of the same critic. With few "
                  "seeds the percentile bootstrap's intervals are too narrow: read their "
                  "verdicts as indications (see docs/guide/statistics.md)."),
            ("table", comparisons),
        ]
    tables = [aggregate, comparisons] if comparisons.rows else [aggregate]
    return blocks, tables, statistics.as_dict()


def _protocol_text(protocols: Sequence[str]) -> str:
    words = {"paper": "paper protocol (one fixed home per task, test instances from the "
                      "training distribution)",
             "heldout": "heldout protocol (held-out homes and goal combinations)"}
    if not protocols:
        return "runs' protocol"
    return " and the ".join(words.get(p, f"{p} protocol") for p in protocols)


def _has_curve(section: Section) -> bool:
    critics = {g.critic for g in section.groups if g.method in CURVE_METHODS and g.critic}
    return len(critics) >= 2 and any(g.method == "tdqn" for g in section.groups)


def _curve_blocks(section: Section, out: Path) -> list[Block]:
    """The critic-quality curve of a section that trained one method with several critics."""
    if not _has_curve(section):
        return []
    try:
        points, notes = curve_points(section.root, section.groups)
    except (CurveError, OSError) as error:
        return [("h3", "Critic quality and benefit"), ("p", f"Not drawn: {error}")]
    if not points:
        return [("h3", "Critic quality and benefit"), ("p", "Not drawn: " + (
            "; ".join(notes) or "no critic quality could be measured"))]
    stem = out / f"{section.prefix}critic-quality"
    png, svg = draw_curve(points, stem)
    curve_file = out / f"{section.prefix}{CURVE_FILE}"
    save_curve(points, curve_file)
    rows = [[TASKS[p.task].title if p.task in TASKS else p.task, _method_label_of(p.method),
             critic_label(p.critic), str(p.seeds), f"{p.top1:.2f}", f"{p.spearman:.2f}",
             f"{p.auc:.2f}", f"{p.auc_gain:+.2f}", f"{p.final_gain:+.2f}",
             _fmt_steps(p.steps_to_09), p.steps_ratio] for p in points]
    table = Table(["task", "method", "critic", "seeds", "top-1", "Spearman", "AUC",
                   "AUC gain", "final gain", "steps to 0.9", "steps to 0.9 / TDQN"], rows)
    blocks: list[Block] = [
        ("h3", "Critic quality and benefit"),
        ("p", "Each critic's quality is measured as `vias critic-eval` measures it (200 test "
              "states of the same task and protocol: top-1 agreement and Spearman correlation "
              "with the planner's Q*); its benefit is the method's gain over TDQN on the same "
              "task (area under the mean success curve, final success). "
              f"`vias critic-eval --critic SPEC --task T --curve {out}` places another critic "
              f"on this curve. Points: {curve_file.name}."),
        ("figure", FigureRef(png, svg, "Benefit over TDQN against the critic's quality")),
        ("table", table),
    ]
    checks = []
    for point in (p for p in points if not p.is_reference):
        title = TASKS[point.task].title if point.task in TASKS else point.task
        try:
            guess = predict(points, point.task, point.method, "spearman", spearman=point.spearman)
        except CurveError as error:
            checks.append(f"{point.critic} on {title} ({_method_label_of(point.method)}): "
                          f"cannot predict ({error}); measured: AUC {point.auc_gain:+.2f}, "
                          f"final success {point.final_gain:+.2f}")
            continue
        checks.append(f"{point.critic} on {title} ({_method_label_of(point.method)}): "
                      f"{guess.describe()}; measured: AUC {point.auc_gain:+.2f}, final "
                      f"success {point.final_gain:+.2f}")
    if checks:
        blocks.append(("p", "The curve through the oracle and random critics, read at each "
                            "language model's Spearman, against what the model gave:"))
        blocks.append(("list", checks))
    if notes:
        blocks.append(("list", notes))
    return blocks


def _method_label_of(method: str) -> str:
    return METHODS[method].title if method in METHODS else method


def critic_usage(section: Section) -> Table:
    headers = ["task", "method", "critic", "runs", "queries", "cache hit rate", "failures",
               "tokens", "cost (USD)"]
    rows = []
    for group in section.groups:
        if group.critic is None:
            continue
        usage = group.critic_usage()
        queries = usage["queries"]
        rows.append([
            TASKS[group.task].title if group.task in TASKS else group.task,
            group.label.split(" [")[0],
            critic_label(group.critic),
            str(len(group.runs)),
            str(int(queries)),
            f"{usage['hits'] / queries:.1%}" if queries else "—",
            str(int(usage["failures"])),
            str(int(usage["tokens"])),
            f"{usage['cost_usd']:.4f}",
        ])
    return Table(headers, rows)


WEIGHT_COLUMNS = (("residual", "Bellman residual"), ("agreement", "rank agreement"),
                  ("init", "D_init weight"), ("vas", "VAS weight"), ("fit", "VIS fit shrink"))


def critic_weights(section: Section) -> Table:
    """Per arm with VIS, what it measured of its critic and the weights its runs used: mean
    over the runs, [min, max] where they differ."""
    headers = ["task", "method", "critic", "runs"] + [title for _, title in WEIGHT_COLUMNS]
    rows = []
    for group in section.groups:
        measured = [run.critic_weights() for run in group.runs]
        measured = [weights for weights in measured if weights]
        if group.critic is None or not measured:
            continue
        cells = []
        for name, _ in WEIGHT_COLUMNS:
            values = np.array([weights[name] for weights in measured if name in weights])
            values = values[np.isfinite(values)]
            if not len(values):
                cells.append("—")
            elif values.min() == values.max():
                cells.append(f"{values[0]:.3f}")
            else:
                cells.append(f"{values.mean():.3f} [{values.min():.3f}, {values.max():.3f}]")
        rows.append([TASKS[group.task].title if group.task in TASKS else group.task,
                     group.label.split(" [")[0], critic_label(group.critic),
                     str(len(measured)), *cells])
    return Table(headers, rows)


def _missing_states(section: Section) -> dict[str, str]:
    """Expected runs (sweep.json) that are absent, unfinished or damaged, and damaged runs
    the sweeps did not expect: path -> what is known."""
    log = read_log(section.root)
    by_path = {run.relpath: run for run in section.all_runs}
    damaged = {run.relpath: run.problem for run in section.damaged}
    missing = {}
    for entry in expected_runs(section.root):
        path = entry["path"]
        run = by_path.get(path)
        if run is not None and run.finished:
            continue
        last = log.get(path, {})
        if path in damaged:
            state = f"cannot be read: {damaged[path]}"
        elif last.get("status") == "failed":
            state = f"failed: {last.get('error')}"
        elif run is None:
            state = "not started"
        else:
            step = int(run.steps[-1]) if len(run.steps) else 0
            state = f"unfinished (last evaluation at step {step} of {run.config.steps})"
        missing[path] = state
    for path, problem in damaged.items():
        missing.setdefault(path, f"cannot be read: {problem}")
    return missing


def seed_coverage(section: Section, states: dict[str, str] | None = None
                  ) -> tuple[list[str], list[int]]:
    """The missing runs as readable lines, and the seeds whose every expected run finished.

    Seeds none of whose runs has started make one line ("seeds 4-9: not started ...") rather
    than one line per run, so the report of a partly run grid stays readable. ``states``:
    the missing runs' states when already known (``_missing_states``).
    """
    states = _missing_states(section) if states is None else states
    seed_of = {entry["path"]: int(entry.get("seed", -1)) for entry in expected_runs(section.root)}
    unexpected = [path for path in states if path not in seed_of]  # damaged, not in sweep.json
    runs_of_seed: dict[int, list[str]] = {}
    for path, seed in seed_of.items():
        runs_of_seed.setdefault(seed, []).append(path)
    complete = [seed for seed, paths in sorted(runs_of_seed.items())
                if not any(path in states for path in paths)]
    untouched = [seed for seed, paths in sorted(runs_of_seed.items())
                 if all(states.get(path) == "not started" for path in paths)]
    lines = [f"{path}: {state}" for path, state in states.items()
             if path not in unexpected and seed_of[path] not in untouched]
    if untouched:
        count = sum(len(runs_of_seed[seed]) for seed in untouched)
        word = "seed" if len(untouched) == 1 else "seeds"
        lines.append(f"{word} {format_seeds(untouched)}: not started "
                     f"(none of their {count} run(s))")
    lines += [f"{path}: {states[path]}" for path in unexpected]
    return lines, complete


def format_seeds(seeds: Sequence[int]) -> str:
    """``[0, 1, 2, 5, 7, 8]`` -> ``"0-2, 5, 7-8"``."""
    spans: list[list[int]] = []
    for seed in sorted(seeds):
        if spans and seed == spans[-1][1] + 1:
            spans[-1][1] = seed
        else:
            spans.append([seed, seed])
    return ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in spans)


# -- the whole report ---------------------------------------------------------------------
@dataclass
class ReportResult:
    out: Path
    markdown: Path
    html: Path
    summary_path: Path
    figures: list[FigureRef]
    summary: dict[str, Any]
    efficiency: list[Table]
    statistics: list[Table] = field(default_factory=list)  # the aggregates and comparisons
    damaged: list[DamagedRun] = field(default_factory=list)  # every section's
    readable: int = 0  # run folders that could be read (finished or not)

    def efficiency_text(self) -> str:
        return "\n\n".join(text_table(t) for t in self.efficiency)

    def statistics_text(self) -> str:
        return "\n\n".join(text_table(t) for t in self.statistics)


def environment() -> dict[str, str]:
    import matplotlib
    import torch

    from vias import __version__

    return {
        "vias": __version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "matplotlib": matplotlib.__version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine() or "unknown",
        "processor": platform.processor() or "unknown",
        "cpus": str(os.cpu_count()),
    }


def _commands(section: Section) -> list[str]:
    commands = []
    for sweep in (section.record or {}).get("sweeps", []):
        command = sweep.get("command")
        if command and command not in commands:
            commands.append(command)
        if sweep.get("config_file"):
            note = f"# grid read from {sweep['config_file']}"
            if note not in commands:
                commands.append(note)
    return commands


def _group_summary(group: Aggregate, ratio: str) -> dict[str, Any]:
    return {
        "task": group.task,
        "method": group.method,
        "critic": group.critic,
        "variant": dict(group.variant),
        "label": group.label,
        "seeds": group.seeds,
        "steps": group.steps.tolist(),
        "mean": group.mean.tolist(),
        "low": group.low.tolist(),
        "high": group.high.tolist(),
        "success_at_zero": group.success_at_zero,
        "steps_to": {str(level): group.steps_to(level) for level in THRESHOLDS},
        "auc": group.auc,
        "final_mean": group.final_mean,
        "final_std": group.final_std,
        "ratio_to_tdqn_0.9": ratio,
        "critic_usage": group.critic_usage() if group.critic else None,
        "critic_weights": [run.critic_weights() for run in group.runs] if group.critic else None,
    }


RUN_DATA_FILES = ("config.json", "metrics.csv", "result.json")


class ReportError(ValueError):
    """A report that cannot be written as asked."""


def keep_run_data(root: Path, dest: Path) -> int:
    """Copy what a report reads (sweep records, each run's config, metrics and result, not
    its checkpoints or events) from ``root`` to ``dest``, keeping the layout; returns the
    number of runs copied. ``vias report DEST`` then rebuilds the same report."""
    dest.mkdir(parents=True, exist_ok=True)
    copied = 0
    for name in (SWEEP_FILE, LOG_FILE):
        for source in root.rglob(name):
            target = dest / source.relative_to(root)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(source.read_bytes())
    for folder in find_run_folders(root):
        target = dest / folder.relative_to(root)
        target.mkdir(parents=True, exist_ok=True)
        for name in RUN_DATA_FILES:
            if (folder / name).is_file():
                (target / name).write_bytes((folder / name).read_bytes())
        copied += 1
    return copied


def write_report(
    root: str | Path,
    out: str | Path,
    *,
    include_unfinished: bool = False,
    keep_data: bool = False,
    command: str | None = None,
    extra_commands: Sequence[str] = (),
    statistics: StatisticsConfig | None = None,
) -> ReportResult:
    """The report of the runs under ``root``, written to ``out``; with ``keep_data`` also a
    light copy of the runs in ``out/data`` (``out`` must then lie outside ``root``).
    ``statistics``: the bootstrap's resamples, confidence and seed (defaults otherwise)."""
    root, out = Path(root), Path(out)
    if not root.is_dir():
        raise FileNotFoundError(f"{root} is not a folder of runs")
    if keep_data and root.resolve() in [out.resolve(), *out.resolve().parents]:
        raise ReportError(f"keeping the run data needs a report folder outside {root} (the "
                         "copy would count as runs there): pass an --out elsewhere")
    out.mkdir(parents=True, exist_ok=True)
    sections = find_sections(root, include_unfinished)
    env = environment()
    blocks: list[Block] = [("h1", f"vias report: {root}")]
    protocols = sorted({run.config.protocol for sec in sections for run in sec.runs})
    blocks.append(("p", f"Generated {dt.datetime.now().astimezone().isoformat(timespec='seconds')}"
                        f" from the run folders under {root}. Success rates are greedy "
                        f"evaluations on the test instances of the {_protocol_text(protocols)}; "
                        "curves are means over seeds with 95% bootstrap confidence bands "
                        "(seeds resampled); the aggregate statistics and comparisons are "
                        "rliable's (IQM, stratified bootstrap, probability of improvement)."))
    figures: list[FigureRef] = []
    efficiency: list[Table] = []
    statistics_tables: list[Table] = []
    summary: dict[str, Any] = {"root": _relative(root, out), "environment": env,
                               "sections": []}
    for section in sections:
        finished = sum(r.finished for r in section.all_runs)
        blocks.append(("h2", section.title))
        damaged_text = (f"; {len(section.damaged)} cannot be read (left out, listed under "
                        "Missing runs)" if section.damaged else "")
        blocks.append(("p", f"Folder {section.root}: {len(section.all_runs)} run folder(s), "
                            f"{finished} finished; {len(section.runs)} in the figures and "
                            f"tables{damaged_text}."))
        if not section.all_runs:
            blocks.append(("p", "No runs found." if not section.damaged else
                                "No run here can be read."))
        if section.groups:
            stem = out / f"{section.prefix}{'ablation' if section.is_ablation else 'figure2'}"
            critics = sorted({g.critic for g in section.groups if g.critic})
            if section.is_ablation:
                title = "Success rate by variant\n(mean over seeds, 95% bootstrap CI)"
            else:
                critic_text = f", critic {critics[0]}" if critics else ""
                title = (f"Figure 2: success rate vs environment steps{critic_text}\n"
                         "(mean over seeds, 95% bootstrap CI)")
            figure = draw_figure(section, stem, title)
            figures.append(figure)
            blocks.append(("figure", figure))
            if section.is_ablation:
                for critic, paper_view in paper_figure_views(section):
                    figure = draw_figure(
                        paper_view, out / f"{section.prefix}figure2-{safe_name(critic)}",
                        f"Figure 2: the paper's methods with critic {critic}\n"
                        "(mean over seeds, 95% bootstrap CI)")
                    figures.append(figure)
                    blocks.append(("figure", figure))
        table = table2(section) if any(g.method == "tdqn-vias" for g in section.groups) else None
        if table is not None:
            blocks.append(("h3", "Table 2: final success rate of TDQN+VIAS by critic"))
            blocks.append(("p", f"Mean ± std over seeds of the success rate at the last "
                                f"evaluation. Columns marked {PAPER_MARK} are the numbers the "
                                "paper reports for GPT-4o, Gemini-2.0 and Claude-3.5 (its "
                                "Table 2), not results of these runs. Critics that are not "
                                "language models (the planner oracle) are labelled so."))
            blocks.append(("table", table))
        efficiency_table = sample_efficiency(section)
        if efficiency_table.rows:
            efficiency.append(efficiency_table)
            blocks.append(("h3", "Sample efficiency"))
            blocks.append(("p", "Steps to a level: the first evaluation step at which the "
                                "mean curve over seeds reaches it. AUC: area under the mean "
                                "success curve divided by the step range (1 = solved from "
                                "the start). Last column: steps to 0.9 divided by TDQN's on "
                                "the same task ('< r' when TDQN never reached 0.9: r uses its "
                                "last evaluation step)."))
            blocks.append(("table", efficiency_table))
        statistics_blocks, tables, statistics_summary = _statistics_blocks(section, statistics)
        blocks.extend(statistics_blocks)
        statistics_tables.extend(tables)
        curve = _curve_blocks(section, out)
        blocks.extend(curve)
        weights = critic_weights(section)
        if weights.rows:
            blocks.append(("h3", "Critic weights"))
            blocks.append(("p", "What VIS measured of the critic over its collection and the "
                                "factors the runs gave its terms in training (result.json's "
                                "vis; design/critic-trust.md): mean over the runs [min, max]; "
                                "— where a run did not measure it."))
            blocks.append(("table", weights))
        usage = critic_usage(section)
        if usage.rows:
            blocks.append(("h3", "Critic usage"))
            blocks.append(("p", "Totals over the runs of each row; cache hit rate = answers "
                                "from the persistent cache / queries."))
            blocks.append(("table", usage))
        states = _missing_states(section)
        missing = [f"{path}: {state}" for path, state in states.items()]
        blocks.append(("h3", "Missing runs"))
        if section.record is None:
            blocks.append(("p", f"No {SWEEP_FILE} here: the expected runs are unknown."))
            if missing:
                blocks.append(("list", missing))
        else:
            expected = expected_runs(section.root)
            lines, complete = seed_coverage(section, states)
            seeds = sorted({int(entry.get("seed", -1)) for entry in expected})
            blocks.append(("p", f"{len(missing)} of the {len(expected)} expected run(s) "
                                "are missing or unfinished. Seeds with every run finished: "
                                f"{format_seeds(complete) or 'none'} (of "
                                f"{format_seeds(seeds)})."))
            blocks.append(("list", lines))
        commands = _commands(section)
        if commands:
            blocks.append(("h3", "Commands"))
            blocks.append(("code", "\n".join(commands)))
        ratios = ratio_to_tdqn(section.groups, 0.9)
        summary["sections"].append({
            "title": section.title,
            "root": _relative(section.root, out),
            "ablation": section.is_ablation,
            "groups": [_group_summary(g, ratios[id(g)]) for g in section.groups],
            "table2": {"headers": table.headers, "rows": table.rows} if table else None,
            "statistics": statistics_summary,
            "missing": missing,
            "damaged": [{"path": d.relpath, "problem": d.problem} for d in section.damaged],
            "commands": commands,
        })
    blocks.append(("h2", "Reproduce"))
    report_command = command or f"vias report {root} --out {out}" + (
        " --keep-data" if keep_data else "")
    blocks.append(("code", "\n".join([*extra_commands, report_command])))
    if keep_data:
        data = out / "data"
        copied = keep_run_data(root, data)
        blocks.append(("p", f"The configs, metrics and results of the {copied} run(s) are kept "
                            f"in {data.name}/ (no checkpoints); `vias report {data} --out "
                            "DIR` rebuilds this report from them."))
    blocks.append(("h2", "Environment"))
    blocks.append(("table", Table(["", "value"], [[k, v] for k, v in env.items()])))
    markdown = out / "report.md"
    markdown.write_text(to_markdown(blocks), encoding="utf-8")
    html_path = out / "report.html"
    html_path.write_text(to_html(blocks, f"vias report: {root}"), encoding="utf-8")
    summary_path = out / "summary.json"
    summary_path.write_text(json.dumps(summary, indent=2, default=str) + "\n", encoding="utf-8")
    return ReportResult(out, markdown, html_path, summary_path, figures, summary, efficiency,
                        statistics=statistics_tables,
                        damaged=[d for section in sections for d in section.damaged],
                        readable=sum(len(section.all_runs) for section in sections))


__all__ = [
    "PAPER_TABLE2",
    "ReportError",
    "ReportResult",
    "Table",
    "environment",
    "text_table",
    "write_report",
]


def _relative(path: Path, out: Path) -> str:
    """``path`` as seen from the report folder ``out`` (no machine's absolute path in what
    is committed)."""
    return os.path.relpath(Path(path).resolve(), Path(out).resolve())
