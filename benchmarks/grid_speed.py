"""How long the paper's grid takes: a slice of it timed for real, next to the reference TDQN.

    python benchmarks/grid_speed.py [--tasks all] [--seeds 0] [--steps 20000] [--workers 2]
                                    [--reference-steps 3000]

1. The slice: the paper's grid (TDQN, +RS, +VIS, +VAS, +VIAS with the embedded minilm
   critic, 20,000 steps, evaluation every 1,000 steps on 10 episodes) for the given tasks
   and seeds, run as ``vias sweep`` runs it (``--workers`` processes, VIS shared by VIS and
   VIAS), into a fresh folder with a fresh critic cache. Printed: wall time, environment
   steps per second per core, and the full grid (3 tasks x 5 methods x 10 seeds)
   extrapolated from it on the same number of cores.
2. The whole-run ratio against the reference: TDQN on every task of the slice for
   ``--reference-steps`` steps, once with vias's network and once with the original TDQN
   encoder (four ``nn.GRU`` over four strings: here the goal, the room, what is held and
   the previous action; embedding 128, hidden 128), in this process, one after the other,
   in CPU seconds. Both share the heads, the loss, the replay and the loop, so the ratio
   measures what the encoder costs in a real run.

Figures depend on the machine and on what else it runs: compare ratios from one run.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import torch
from torch import nn

from vias.agent import learner as learner_module
from vias.agent.mentions import MARKERS
from vias.agent.network import TDQNNetwork
from vias.experiments.grid import SweepSpec
from vias.experiments.sweep import format_duration, run_sweep
from vias.methods import PAPER_METHODS

PAPER_SEEDS = 10


class ReferenceEncoderNetwork(TDQNNetwork):
    """vias's heads on the original TDQN encoder: four GRUs over four parts of the text."""

    def __init__(self, vocab_size, n_templates, n_objects, embedding_dim=128, hidden_size=128,
                 **kwargs):
        kwargs.pop("goal_token", None)
        super().__init__(vocab_size, n_templates, n_objects, 128, 128, **kwargs)
        self.encoders = nn.ModuleList([nn.GRU(128, 128, batch_first=True) for _ in range(4)])
        self.hidden = nn.Linear(4 * 128, 128)
        self.marker_ids: list[int] | None = None

    def encode(self, tokens: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        parts = _split_at_markers(tokens, lengths, self.marker_ids or [])
        codes = []
        for gru, (part, part_lengths) in zip(self.encoders, parts, strict=True):
            out, _ = gru(self.embedding(part))
            codes.append(out[torch.arange(len(part)), part_lengths.clamp(min=1) - 1])
        return torch.cat(codes, 1)


def _split_at_markers(tokens, lengths, markers):
    """[B, T] -> four (tokens, lengths): goal, description, held, previous action."""
    width = tokens.shape[1]
    positions = torch.arange(width).unsqueeze(0)
    real = positions < lengths.unsqueeze(1)
    part = sum(torch.cumsum((tokens == m).long(), 1).clamp(max=1) for m in markers) \
        if markers else torch.zeros_like(tokens)
    out = []
    for k in range(4):
        mask = real & (part == k)
        counts = mask.sum(1)
        order = torch.argsort((~mask).to(torch.int8), dim=1, stable=True)
        gathered = torch.gather(tokens, 1, order)[:, : max(1, int(counts.max()))]
        keep = torch.arange(gathered.shape[1]).unsqueeze(0) < counts.unsqueeze(1)
        out.append((torch.where(keep, gathered, torch.zeros_like(gathered)), counts))
    return out


def time_slice(tasks: str, seeds: str, steps: int, workers: int) -> tuple[float, int, int]:
    """Wall seconds, environment steps and runs of the slice, on a fresh folder and cache."""
    with tempfile.TemporaryDirectory(prefix="vias-grid-speed-") as root:
        os.environ["VIAS_CACHE_DIR"] = str(Path(root) / "cache")
        spec = SweepSpec.create(tasks=tasks, methods=list(PAPER_METHODS), critics="minilm",
                                seeds=seeds, steps=steps,
                                overrides={"eval_every": 1000, "eval_episodes": 10})
        started = time.perf_counter()
        summary = run_sweep(spec, Path(root) / "runs", workers=workers,
                            progress=lambda event: print("  " + event.line(), flush=True))
        wall = time.perf_counter() - started
        if not summary.ok:
            raise SystemExit(f"the slice failed: {summary.failed}")
        runs = spec.expand()
        return wall, sum(run.config.steps for run in runs), len(runs)


def cpu_seconds_of_tdqn(task: str, steps: int, reference: bool) -> float:
    from vias.train.config import RunConfig
    from vias.train.loop import Trainer

    config = RunConfig(task=task, method="tdqn", steps=steps, eval_every=1000,
                       checkpoint_every=steps)
    original = learner_module.TDQNNetwork
    if reference:
        learner_module.TDQNNetwork = ReferenceEncoderNetwork
    try:
        with tempfile.TemporaryDirectory() as out:
            trainer = Trainer(config, out, quiet=True)
            if reference:
                ids = trainer.tokenizer.ids
                for net in (trainer.learner.online, trainer.learner.target):
                    net.marker_ids = [ids[m] for m in MARKERS]
            start = time.process_time()
            trainer.run()
            return time.process_time() - start
    finally:
        learner_module.TDQNNetwork = original


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--reference-steps", type=int, default=3000)
    parser.add_argument("--skip-slice", action="store_true", help="only the reference ratio")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"torch {torch.__version__}")
    spec = SweepSpec.create(tasks=args.tasks, seeds=args.seeds, methods=list(PAPER_METHODS))
    if not args.skip_slice:
        print(f"slice: {len(spec.tasks)} task(s) x {len(PAPER_METHODS)} methods x "
              f"{len(spec.seeds)} seed(s) x {args.steps} steps, minilm, {args.workers} workers")
        wall, steps, runs = time_slice(args.tasks, args.seeds, args.steps, args.workers)
        per_core = steps / (wall * args.workers)
        full = wall * (3 / len(spec.tasks)) * (PAPER_SEEDS / len(spec.seeds))
        print(f"slice: {runs} runs, {steps:,} environment steps in {format_duration(wall)}; "
              f"{per_core:.0f} steps/s per core")
        print(f"the paper's grid (3 tasks x 5 methods x {PAPER_SEEDS} seeds) on "
              f"{args.workers} cores: {format_duration(full)} (extrapolated)")
    print(f"whole TDQN runs of {args.reference_steps} steps, CPU seconds (one thread):")
    total = {False: 0.0, True: 0.0}
    for task in spec.tasks:
        for reference in (False, True):
            seconds = cpu_seconds_of_tdqn(task, args.reference_steps, reference)
            total[reference] += seconds
            name = "reference TDQN encoder" if reference else "vias"
            print(f"  {task:<13} {name:<23} {seconds:7.1f} s  "
                  f"({args.reference_steps / seconds:.0f} steps/s)")
    print(f"whole-run ratio, reference / vias: x{total[True] / total[False]:.2f}")


if __name__ == "__main__":
    main()
