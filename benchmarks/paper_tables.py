"""The README's tables of the paper's grid, read from a report's summary.json.

    python benchmarks/paper_tables.py docs/results/paper/summary.json

prints, in Markdown: (1) every arm of the grid by task (seeds, area under the mean success
curve, final success mean ± std, steps to 0.9 on the mean curve); (2) the paper's Table 2:
TDQN+VIAS's final success by critic beside the paper's three language models; (3) where
TDQN+VIAS ranks among the paper's five methods with the language-model critic, by AUC and
by final success. Nothing is computed here that the report did not compute; this only
arranges it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from vias.experiments.report import PAPER_METHODS, PAPER_TABLE2
from vias.home.tasks import TASKS
from vias.methods import METHODS

ARMS = [("tdqn", None), ("tdqn-rs", "minilm"), ("tdqn-vis", "minilm"), ("tdqn-vas", "minilm"),
        ("tdqn-vias", "minilm"), ("tdqn-vias", "oracle:0.05"), ("tdqn-vias", "oracle:0.1"),
        ("tdqn-vias", "random"), ("llm-greedy", "minilm"), ("llm-greedy", "oracle:0.05"),
        ("llm-greedy", "oracle:0.1")]


def arm_name(method: str, critic: str | None) -> str:
    title = METHODS[method].title
    if critic is None:
        return title
    marker = "" if critic == "minilm" else " (not an LM)"
    return f"{title}, {critic}{marker}"


def steps_text(value: float | None) -> str:
    return "never" if value is None else f"{round(value):,}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("summary", type=Path, help="a report's summary.json")
    parser.add_argument("--critic", default="minilm",
                        help="the language-model critic of the paper's five methods")
    args = parser.parse_args(argv)
    if not args.summary.is_file():
        parser.error(f"{args.summary} is not a file: give a report's summary.json "
                     "(vias report RUNS --out DIR writes DIR/summary.json)")
    groups = [g for section in json.loads(args.summary.read_text())["sections"]
              for g in section["groups"] if not g["variant"]]
    by_key = {(g["task"], g["method"], g["critic"]): g for g in groups}
    tasks = [t for t in TASKS if any(g["task"] == t for g in groups)]
    arms = [(m, args.critic if c == "minilm" else c) for m, c in ARMS]

    print("| arm | " + " | ".join(f"{TASKS[t].title}: seeds, AUC, final, to 0.9"
                                   for t in tasks) + " |")
    print("|---|" + "---|" * len(tasks))
    for method, critic in arms:
        cells = []
        for task in tasks:
            g = by_key.get((task, method, critic))
            if g is None:
                cells.append("—")
                continue
            to_09 = "" if method == "llm-greedy" else f", {steps_text(g['steps_to']['0.9'])}"
            cells.append(f"{len(g['seeds'])}, {g['auc']:.2f}, "
                         f"{g['final_mean']:.2f} ± {g['final_std']:.2f}{to_09}")
        if any(cell != "—" for cell in cells):
            print(f"| {arm_name(method, critic)} | " + " | ".join(cells) + " |")

    print()
    critics = [c for c in (args.critic, "oracle:0.05", "oracle:0.1", "random")
               if any(g["method"] == "tdqn-vias" and g["critic"] == c for g in groups)]
    print("| task | " + " | ".join(c if c == args.critic else f"{c} (not an LM)"
                                   for c in critics)
          + " | " + " | ".join(f"{name} (paper)" for name in PAPER_TABLE2) + " |")
    print("|---|" + "---|" * (len(critics) + len(PAPER_TABLE2)))
    for task in tasks:
        ours = []
        for critic in critics:
            g = by_key.get((task, "tdqn-vias", critic))
            ours.append("—" if g is None else f"{g['final_mean']:.2f} ± {g['final_std']:.2f}")
        paper = [f"{PAPER_TABLE2[name][task][0]:.2f} ± {PAPER_TABLE2[name][task][1]:.2f}"
                 for name in PAPER_TABLE2]
        print(f"| {TASKS[task].title} | " + " | ".join(ours + paper) + " |")

    print()
    for task in tasks:
        five = [(m, by_key.get((task, m, None if m == "tdqn" else args.critic)))
                for m in PAPER_METHODS]
        if any(g is None for _, g in five):
            print(f"{TASKS[task].title}: not every one of the five methods has finished")
            continue
        for metric in ("auc", "final_mean"):
            order = sorted(five, key=lambda pair: -pair[1][metric])
            rank = [m for m, _ in order].index("tdqn-vias") + 1
            listing = ", ".join(f"{METHODS[m].title} {g[metric]:.2f}" for m, g in order)
            print(f"{TASKS[task].title}, {metric}: TDQN+VIAS ranks {rank} of 5 ({listing})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
