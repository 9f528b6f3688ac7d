"""``vias reproduce``: the paper's experiment, end to end: sweep, then report.

- ``quick``: on Setup Table, 3 seeds, short runs evaluated often: TDQN, TDQN+VIAS with the
  embedded critic (minilm) and TDQN+VIAS with the planner oracle at noise 0.05 (a critic of
  known quality, not a language model), on the same seeds, plus LLM-greedy (each critic
  alone) as references: about 8 minutes on 2 cores. A new user sees what the method does
  with a good critic and what the embedded one gives, not the paper's final numbers.
- full: the paper's Figure 2 grid, 3 tasks x the paper's 5 methods x 10 seeds, 20,000
  steps, evaluation every 1,000 steps on 30 instances, minilm, plus LLM-greedy; beside it
  TDQN+VIAS and LLM-greedy with critics of known quality (the planner oracle at noise 0.05
  and 0.1) and with the random critic (no knowledge at all), on the same seeds.

Both run the paper's protocol (one fixed home per task) unless told ``heldout``. Critic
options and budgets (``critic_options``, ``critic_settings``: ``critic_budget`` /
``critic_cost_budget``) apply to the runs of the given critic only, not to the critics of
known quality beside it.

Both take ``overrides`` (``vias reproduce --set FIELD=VALUE``) over their own settings: the
full plan with ``COMMITTED_GRID_SETTINGS`` (TD batch 64, the consistency trust and the fresh
network's prior it ran with) is the committed grid of docs/results/paper exactly (the
shipped config ``paper-grid``).

Both are ordinary sweeps (rerunning skips finished runs and resumes interrupted ones),
run as one job seed by seed (every part of seed 0, then of seed 1, ...), so a grid stopped
after some hours holds whole seeds; the report goes to ``<out>/report``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vias.experiments.grid import RunSpec, SweepSpec, expand_parts
from vias.home.tasks import PAPER
from vias.methods import PAPER_METHODS

QUICK_OUT = "runs/reproduce-quick"
FULL_OUT = "runs/reproduce"
QUICK_STEPS = 6000
QUICK_ORACLE = "oracle:0.05"  # the critic of known quality beside the language model
# the critics of known quality beside the language model in the full grid
FULL_REFERENCE_CRITICS = ("oracle:0.05", "oracle:0.1", "random")
FULL_STEPS = 20_000
# the committed grid of docs/results/paper ran at TD batch 64 (the default is now 32), with the
# consistency trust and VIS's fit shrunk towards the fresh network (the defaults until the
# evidence trust and the critic's level)
COMMITTED_GRID_SETTINGS = {"batch_size": 64, "critic_trust": "consistency",
                           "vis_prior": "network"}
QUICK_OVERRIDES = {
    "eval_every": 500,
    "eval_episodes": 10,
    "checkpoint_every": 1000,
    # VIS pre-training is most of a short VIAS run's time: a third of the default updates here
    "vis_observations": 500,
    "vis_updates": 500,
    "vis_round_observations": 200,
}


@dataclass
class Plan:
    parts: list[SweepSpec]  # one sweep each, into the same folder
    out: Path
    description: str

    def runs(self) -> list[RunSpec]:
        """Every run of the plan, in the order it is run: seed 0 of every part, then seed 1..."""
        return expand_parts(self.parts)


def quick_plan(out: str | Path | None = None, critic: str = "minilm",
               protocol: str = PAPER, overrides: Mapping[str, Any] | None = None,
               critic_options: dict | None = None, critic_settings: dict | None = None) -> Plan:
    critics = [critic] if critic == QUICK_ORACLE else [critic, QUICK_ORACLE]
    overrides = {**QUICK_OVERRIDES, "protocol": protocol, **(overrides or {})}
    grid = {"tasks": "setup-table", "seeds": "0-2", "steps": QUICK_STEPS}
    methods = ["tdqn", "tdqn-vias", "llm-greedy"]
    if (critic_options or critic_settings) and critic != QUICK_ORACLE:  # the oracle apart
        parts = [SweepSpec.create(**grid, methods=methods, critics=[critic],
                                  overrides={**overrides, **(critic_settings or {})},
                                  critic=critic_options),
                 SweepSpec.create(**grid, methods=methods[1:], critics=[QUICK_ORACLE],
                                  overrides=overrides)]
    else:
        parts = [SweepSpec.create(**grid, methods=methods, critics=critics,
                                  overrides={**overrides, **(critic_settings or {})},
                                  critic=critic_options)]
    return Plan(parts, Path(out or QUICK_OUT),
                f"quick: TDQN vs TDQN+VIAS on Setup Table ({protocol} protocol), 3 seeds x "
                f"{QUICK_STEPS} steps, "
                f"critics {' and '.join(critics)} (the oracle is not a language model), "
                f"LLM-greedy as reference")


def full_plan(out: str | Path | None = None, critic: str = "minilm",
              protocol: str = PAPER, overrides: Mapping[str, Any] | None = None,
              critic_options: dict | None = None, critic_settings: dict | None = None) -> Plan:
    overrides = {"eval_every": 1000, "eval_episodes": 30, "protocol": protocol,
                 **(overrides or {})}
    paper = SweepSpec.create(tasks="all", methods=[*PAPER_METHODS, "llm-greedy"],
                             critics=critic, seeds="0-9", steps=FULL_STEPS,
                             overrides={**overrides, **(critic_settings or {})},
                             critic=critic_options)
    references = [c for c in FULL_REFERENCE_CRITICS if c != critic]
    known = SweepSpec.create(tasks="all", methods=["tdqn-vias", "llm-greedy"],
                             critics=references, seeds="0-9", steps=FULL_STEPS,
                             overrides=overrides)
    return Plan([paper, known], Path(out or FULL_OUT),
                f"the paper's grid: 3 tasks x {len(PAPER_METHODS)} methods x 10 seeds x "
                f"{FULL_STEPS} steps, critic {critic}, {protocol} protocol, LLM-greedy as "
                f"reference; TDQN+VIAS and LLM-greedy with {', '.join(references)} beside it")
