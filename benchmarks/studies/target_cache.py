"""How often a TD update's target network runs, and what it costs, in a real TDQN run.

    python benchmarks/studies/target_cache.py [--task prepare-food] [--steps 8000] [--method tdqn]

The learner keeps the target heads of each distinct o' until the next target sync
(``target_cache_size``); a TD update runs the target network only on the o' of its batch
that the cache misses. One run of ``--method`` (critic oracle:0.05 for a method that asks
one) with every other setting at its default, its updates watched: the share of a batch's
o' that missed, how many times the cache was full and cleared, and the CPU seconds of the
target heads against those of the whole update (``time.process_time``, this process).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import Counter

import torch

from vias.agent.learner import TDQNLearner
from vias.train.config import RunConfig
from vias.train.loop import train


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="prepare-food")
    parser.add_argument("--steps", type=int, default=8000)
    parser.add_argument("--method", default="tdqn")
    args = parser.parse_args()
    torch.set_num_threads(1)
    counts: Counter[str] = Counter()
    seconds: Counter[str] = Counter()
    target_heads, update = TDQNLearner._target_heads, TDQNLearner.update

    def watched_target_heads(self, batch):
        cache = self._target_cache
        missed = sum(key not in cache for key in batch.next_keys)
        counts["next observations"] += len(batch.next_keys)
        counts["missed"] += missed
        counts["clears"] += len(cache) + missed > self.config.target_cache_size
        start = time.process_time()
        heads = target_heads(self, batch)
        seconds["target"] += time.process_time() - start
        return heads

    def watched_update(self, *args, **kwargs):
        start = time.process_time()
        stats = update(self, *args, **kwargs)
        seconds["update"] += time.process_time() - start
        counts["updates"] += 1
        return stats

    TDQNLearner._target_heads, TDQNLearner.update = watched_target_heads, watched_update
    config = RunConfig(task=args.task, method=args.method, critic="none" if args.method ==
                       "tdqn" else "oracle:0.05", steps=args.steps, eval_every=args.steps)
    with tempfile.TemporaryDirectory(prefix="vias-target-cache-") as out:
        train(config, out, quiet=True)
    updates = max(counts["updates"], 1)
    print(f"{args.method} on {args.task}, {args.steps} steps: {counts['updates']} TD updates")
    print(f"   distinct o' a batch {counts['next observations'] / updates:.1f}, missed by the "
          f"cache {counts['missed'] / max(counts['next observations'], 1):.1%}, cache cleared "
          f"{counts['clears']} times")
    print(f"   CPU ms an update {1000 * seconds['update'] / updates:.1f}, of it the target "
          f"heads {1000 * seconds['target'] / updates:.1f} "
          f"({seconds['target'] / max(seconds['update'], 1e-9):.0%})")


if __name__ == "__main__":
    main()
