"""How close each phase of a run is to the machine: multiply-adds done, the rate achieved,
and this machine's dense matrix-product rate measured in the same process.

    python benchmarks/studies/phase_rates.py [--task prepare-food] [--method tdqn-vias]
                                     [--critic oracle:0.05] [--steps 3000] [--repeats 20]
                                     [FLAGS of vias train after --]

1. One run of ``vias train`` (every setting at its default unless given after ``--``) in
   this process, on one thread, with a fresh critic cache, counting the multiply-adds of
   every encoder and MLP pass by the phase it runs in (VIS updates, TD updates, acting,
   evaluation). Counted from the shapes: a GRU step of one node (a distinct prefix of the
   trie GRU; a padded token of ``nn.GRU``) is 3H x H for W_hh plus the input term (3H x E
   per node, or the vocabulary table V x E x 3H once per pass), the MLP
   B x (F x H + H x n_templates + 2 x H x H) (conditioned heads); a pass with gradients
   costs 3x its forward (the backward's two products per forward product). The per-action
   scorer and the losses are left out (a few per cent). Printed per phase: CPU seconds
   (``vias.train.timing``), multiply-adds, the rate, and the gap to the dense rate.
2. The dense rate: ``torch.mm`` of 2048 x 2048 matrices, one thread, best of five.
3. One VIS update (Eq. 3 on D_init of the run above) at batch 64 against batch 256: ms per
   update, ms per observation, and the rate: what larger products would buy.

Figures depend on the machine and on what else it runs: read the ratios.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import defaultdict
from contextlib import contextmanager

import numpy as np
import torch

from vias.agent import network
from vias.cli.options import add_dataclass_arguments, dataclass_from_args
from vias.train.config import RunConfig
from vias.train.loop import Trainer

PHASES = ("vis_updates", "td_updates", "acting", "evaluation")


def dense_rate(size: int = 2048, repeats: int = 5) -> float:
    """Multiply-adds per CPU second of one large ``torch.mm`` on this thread (best of
    repeats; CPU time, as the phases are measured, so other processes do not count)."""
    a, b = torch.randn(size, size), torch.randn(size, size)
    out = torch.empty(size, size)
    torch.mm(a, b, out=out)
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        torch.mm(a, b, out=out)
        best = min(best, time.process_time() - start)
    return size**3 / best


class MacCounter:
    """Counts the multiply-adds of every ``TDQNNetwork`` pass, by the phase ``where()`` names."""

    def __init__(self, where):
        self.where = where
        self.macs: dict[str, float] = defaultdict(float)
        self._nodes: list[int] = []

    @contextmanager
    def installed(self):
        counter = self
        run_gru, forward, trie_gru = (network.TDQNNetwork._run_gru, network.TDQNNetwork.forward,
                                      network.trie_gru)

        def counting_trie_gru(gi, w_hh, b_hn, trie):
            counter._nodes.append(trie.n_nodes)
            return trie_gru(gi, w_hh, b_hn, trie)

        def counting_run_gru(net, gru, tokens, lengths):
            counter._nodes.clear()
            out = run_gru(net, gru, tokens, lengths)
            hidden, embed = gru.hidden_size, gru.input_size
            if counter._nodes:  # the trie GRU
                nodes = counter._nodes[0]
                vocab = net.embedding.num_embeddings
                inputs = vocab * embed * 3 * hidden if vocab <= nodes else \
                    nodes * embed * 3 * hidden
            else:  # nn.GRU over the padded batch
                nodes = tokens.numel()
                inputs = nodes * embed * 3 * hidden
            counter.add((nodes * 3 * hidden * hidden + inputs) * _factor(gru.weight_hh_l0))
            return out

        def counting_forward(net, tokens, lengths):
            hidden = net.hidden.out_features
            per_row = (net.hidden.in_features * hidden + hidden * net.template_head.out_features
                       + 2 * hidden * net.arg_width)
            counter.add(len(tokens) * per_row * _factor(net.hidden.weight))
            return forward(net, tokens, lengths)

        network.TDQNNetwork._run_gru = counting_run_gru
        network.TDQNNetwork.forward = counting_forward
        network.trie_gru = counting_trie_gru
        try:
            yield self
        finally:
            network.TDQNNetwork._run_gru = run_gru
            network.TDQNNetwork.forward = forward
            network.trie_gru = trie_gru

    def add(self, macs: float) -> None:
        self.macs[self.where()] += macs


def _factor(weight: torch.Tensor) -> int:
    """3 with gradients (forward + the backward's two products), else 1."""
    return 3 if torch.is_grad_enabled() and weight.requires_grad else 1


def update_rates(trainer: Trainer, repeats: int, counter: MacCounter) -> None:
    learner, buffer = trainer.learner, trainer.init_buffer
    rng = np.random.default_rng(0)
    print("3. one VIS update (Eq. 3 on this run's D_init), CPU of this process:")
    rates = {}
    for batch in (64, 256):
        samples = [buffer.sample(batch, rng) for _ in range(repeats + 3)]
        for sample in samples[:3]:
            learner.pretrain_step(sample)
        counter.macs.clear()
        start = time.process_time()
        for sample in samples[3:]:
            learner.pretrain_step(sample)
        seconds = (time.process_time() - start) / repeats
        macs = counter.macs["update"] / repeats
        rates[batch] = macs / seconds
        print(f"   batch {batch:>3}: {1000 * seconds:6.2f} ms an update, "
              f"{1000 * seconds / batch:5.3f} ms an observation, {macs / 1e6:7.1f} M "
              f"multiply-adds, {rates[batch] / 1e9:5.2f} G/s")
    print(f"   batch 256 / batch 64: x{rates[256] / rates[64]:.2f} the rate")


def main() -> None:
    argv = sys.argv[1:]
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="prepare-food")
    parser.add_argument("--method", default="tdqn-vias")
    parser.add_argument("--critic", default="oracle:0.05")
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args(argv[: len(argv) - len(extra) - (1 if extra else 0)])
    flags = argparse.ArgumentParser()
    add_dataclass_arguments(flags, RunConfig, skip=("task", "method", "critic", "steps"))
    config = dataclass_from_args(RunConfig, flags.parse_args(extra))
    config.task, config.method, config.critic, config.steps = (args.task, args.method,
                                                               args.critic, args.steps)
    torch.set_num_threads(1)
    print(f"machine: {os.cpu_count()} CPUs, torch {torch.__version__}, one thread; load "
          f"average {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory(prefix="vias-phase-rates-") as folder:
        os.environ["VIAS_CACHE_DIR"] = os.path.join(folder, "cache")  # a fresh critic cache
        trainer = Trainer(config, os.path.join(folder, "run"), quiet=True)
        timer = trainer.timer
        counter = MacCounter(lambda: timer.current or "other")
        with counter.installed():
            trainer.run()
            seconds = dict(timer.seconds)
            macs = dict(counter.macs)
            peak = dense_rate()
            print(f"1. {args.method} on {args.task}, {args.steps} steps "
                  f"{' '.join(extra)}".rstrip())
            print(f"   {'phase':<12} {'CPU s':>8} {'multiply-adds':>14} {'rate':>10} "
                  f"{'dense / rate':>13}")
            for phase in PHASES:
                done, spent = macs.get(phase, 0.0), seconds[phase]
                rate = done / spent if spent else 0.0
                gap = f"x{peak / rate:.1f}" if rate else "-"
                print(f"   {phase:<12} {spent:8.1f} {done / 1e9:12.1f} G {rate / 1e9:6.2f} G/s "
                      f"{gap:>13}")
            print(f"2. dense matrix product (torch.mm 2048 x 2048, one thread, CPU time): "
                  f"{peak / 1e9:.1f} G multiply-adds/s")
            if trainer.init_buffer is not None:
                counter.where = lambda: "update"
                update_rates(trainer, args.repeats, counter)
        if trainer.critic is not None:
            trainer.critic.close()


if __name__ == "__main__":
    main()
