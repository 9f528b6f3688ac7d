"""What a grid will cost before it runs: CPU seconds per run, and critic queries (estimates).

    rates = calibrate()                      # a few seconds of the default agent, here, now
    seconds = plan_seconds(runs, rates)      # {run path: estimated CPU seconds}
    recorded_seconds("runs/x/setup-table/tdqn/none/seed0")   # what a finished run took

The CPU model has two rates measured in this process by ``calibrate``: the CPU seconds of
one training step (the behaviour policy's choice and the environment's step) and of one
sample of a TD update (an update at batch B costs B samples), from a short TDQN run of the
default agent on Setup Table. A run is then priced phase by phase from its config:

- training: ``steps`` x the step rate, and (steps - learning_starts) / update_every
  updates of ``batch_size`` samples each;
- VIS (TDQN+VIS and TDQN+VIAS): its observations at ``COLLECT_STEPS`` steps each and its
  updates at ``vis_batch`` samples each, once per (task, critic, seed) as a sweep shares it;
  runs that pre-train also cost ``VIS_RUN_FACTOR`` times more per training step and update
  (D_init kept in the loss, VAS on every admissible action), as the committed grid's
  TDQN+VIAS runs did against its TDQN runs;
- evaluation: (steps / eval_every + 1) x eval_episodes greedy episodes, ``EVAL_EPISODE_STEPS``
  training steps each (the evaluation acts for every episode at once);
- ``OVERHEAD_SECONDS`` a run for start-up, checkpoints and the critic.

The constants come from the phases the project's grids recorded (``result.json``'s
``cpu_seconds``; ``benchmarks/grid_speed.py``). The figure is an estimate: the machine's load,
how long a task's episodes last and how early VIS's collection stops move it by tens of
percent either way.
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from dataclasses import dataclass

from vias.experiments.grid import RunSpec
from vias.methods import get_method
from vias.train.config import RunConfig

CALIBRATION_STEPS = 240  # about 60 TD updates of the default batch: a few seconds
COLLECT_STEPS = 2.0  # a VIS observation costs about two training steps to collect
VIS_RUN_FACTOR = 1.9  # a run that pre-trains acts and updates this much slower afterwards
EVAL_EPISODE_STEPS = 3.0  # an evaluation episode costs about three training steps
OVERHEAD_SECONDS = 15.0  # start-up, checkpoints, the critic's answers


@dataclass(frozen=True)
class Rates:
    step: float  # CPU seconds of one training step (acting + environment)
    sample: float  # CPU seconds of one sample of a TD update

    def line(self) -> str:
        return (f"{self.step * 1000:.2f} ms a training step, {self.sample * 1000:.3f} ms a "
                "TD-update sample")


def calibrate(steps: int = CALIBRATION_STEPS) -> Rates:
    """The two rates of the CPU model, measured now in this process (one torch thread)."""
    from vias.train.loop import Trainer

    config = RunConfig(task="setup-table", method="tdqn", steps=steps, eval_every=steps,
                       eval_episodes=1, checkpoint_every=steps)
    config.agent.learning_starts = config.agent.batch_size  # updates from the start
    with tempfile.TemporaryDirectory(prefix="vias-calibration-") as folder:
        trainer = Trainer(config, folder, quiet=True)
        trainer.run()
    seconds = trainer.timer.seconds
    agent = config.agent
    updates = sum(1 for step in range(agent.learning_starts, steps + 1)
                  if step % agent.update_every == 0)  # as the loop learns, replay full enough
    samples = max(1, updates) * agent.batch_size
    return Rates(step=(seconds["acting"] + seconds["environment"]) / steps,
                 sample=seconds["td_updates"] / samples)


def vis_key(config: RunConfig) -> tuple:
    """The runs that one VIS pre-training serves in a sweep."""
    return (config.task, config.critic, config.seed, config.protocol)


def vis_seconds(config: RunConfig, rates: Rates) -> float:
    shaping = config.shaping
    later = shaping.vis_rounds - 1
    observations = shaping.vis_observations + later * shaping.vis_round_observations
    updates = shaping.vis_updates * (
        1 + later * shaping.vis_round_observations / shaping.vis_observations)
    return (observations * COLLECT_STEPS * rates.step
            + updates * shaping.vis_batch * rates.sample)


def run_seconds(config: RunConfig, rates: Rates, with_vis: bool = True) -> float:
    """The estimated CPU seconds of one run from scratch (``with_vis=False``: its VIS
    pre-training counted elsewhere)."""
    method = get_method(config.method)
    agent = config.agent
    steps = config.steps if method.learns else 0
    updates = max(0, steps - agent.learning_starts) / agent.update_every
    training = steps * rates.step + updates * agent.batch_size * rates.sample
    if method.vis:
        training *= VIS_RUN_FACTOR
    evaluations = steps // config.eval_every + 1
    evaluation = evaluations * config.eval_episodes * EVAL_EPISODE_STEPS * rates.step
    vis = vis_seconds(config, rates) if method.vis and with_vis else 0.0
    return OVERHEAD_SECONDS + training + evaluation + vis


def plan_seconds(runs: Sequence[RunSpec], rates: Rates) -> dict[str, float]:
    """Estimated CPU seconds of each run of a grid, one VIS pre-training per (task, critic,
    seed) as the sweep shares it."""
    shared: set[tuple] = set()
    seconds = {}
    for run in runs:
        first = get_method(run.config.method).vis and vis_key(run.config) not in shared
        if first:
            shared.add(vis_key(run.config))
        seconds[run.path] = run_seconds(run.config, rates, with_vis=first)
    return seconds


def critic_queries(config: RunConfig) -> int:
    """The critic queries a run asks (the cache answers those already asked; a
    ``critic_budget`` caps them), estimated by ``vias.train.queries.estimate_queries``."""
    from vias.train.queries import estimate_queries

    total = estimate_queries(config, cache_entries={}).total
    return total if config.critic_budget is None else min(total, config.critic_budget)


def done_fraction(folder, config: RunConfig) -> float:
    """The share of a resumable run's training already done (its last evaluation's step)."""
    from vias.train.folder import RunFolder

    rows = RunFolder(folder).read_metrics()
    if not rows or not config.steps:
        return 0.0
    try:
        return min(1.0, int(float(rows[-1]["step"])) / config.steps)
    except (KeyError, ValueError):
        return 0.0


def recorded_seconds(folder) -> float | None:
    """The CPU seconds a finished run recorded in its result.json (None where it did not)."""
    import json
    from pathlib import Path

    try:
        phases = json.loads((Path(folder) / "result.json").read_text())["cpu_seconds"]
        return float(sum(phases.values()))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
