"""The critic-eval table: each critic against the planner's Q* on all three tasks.

    python benchmarks/studies/critic_quality.py [--states 100] [--llamacpp-states 15]
                                                [--no-llamacpp]

Critics: minilm (embedded), llamacpp (SmolLM2-135M served by llama.cpp; slow, so fewer
states), and the planner oracle exact and with Gaussian noise (not language models). A
random critic (uniform values) is the floor.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from vias.critics.base import Critic
from vias.critics.evaluation import evaluate_critic
from vias.critics.spec import make_critic
from vias.home import TASKS


class RandomCritic(Critic):
    name, model, is_language_model, cacheable = "random", "uniform", False, False

    def __init__(self, seed: int = 0):
        super().__init__()
        self.rng = np.random.default_rng(seed)

    def score(self, queries):
        return [self.rng.random(len(q.actions)) for q in queries]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=100)
    parser.add_argument("--llamacpp-states", type=int, default=15)
    parser.add_argument("--no-llamacpp", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    specs = [("random", None), ("minilm", args.states), ("oracle", args.states),
             ("oracle:0.02", args.states), ("oracle:0.05", args.states),
             ("oracle:0.1", args.states)]
    if not args.no_llamacpp:
        specs.insert(2, ("llamacpp", args.llamacpp_states))
    print(f"{'critic':12s} {'task':13s} {'states':>6s} {'top1':>5s} {'spearman':>8s} "
          f"{'mae':>6s} {'ms/query':>9s}  LM")
    for spec, states in specs:
        critic = RandomCritic() if spec == "random" else make_critic(spec)
        with critic:
            for task in TASKS:
                r = evaluate_critic(critic, task, states or args.states)
                print(f"{spec:12s} {task:13s} {r.states:6d} {r.top1:5.2f} {r.spearman:8.2f} "
                      f"{r.mae:6.3f} {1000 * r.seconds_per_query:9.1f}  "
                      f"{'yes' if r.is_language_model else 'no'}")


if __name__ == "__main__":
    main()
