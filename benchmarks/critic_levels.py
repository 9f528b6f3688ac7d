"""The level of a critic's answers beside the exact values, per task.

    python benchmarks/critic_levels.py [--critics minilm,random,constant:0.5] [--states 150]

For test states of each task (paper protocol, ``vias critic-eval``'s sample), the mean and
spread of the exact Q* of every admissible action and of each critic's answers: how far above
or below the true values a critic pulls the Q it shapes, apart from how it ranks them.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from vias.critics.evaluation import sample_states
from vias.critics.spec import make_critic
from vias.home.tasks import PAPER, TASKS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--critics", default="minilm,random,constant:0.5")
    parser.add_argument("--states", type=int, default=150)
    parser.add_argument("--gamma", type=float, default=0.9)
    args = parser.parse_args()
    torch.set_num_threads(1)
    critics = [c.strip() for c in args.critics.split(",") if c.strip()]
    print("| task | values | mean | sd | min | max |")
    print("|---|---|---|---|---|---|")
    for task in TASKS:
        queries = sample_states(task, args.states, 0, "test", protocol=PAPER)
        rows = {"exact Q*": np.concatenate([np.asarray(q.context.action_values(args.gamma))
                                            for q in queries])}
        for spec in critics:
            with make_critic(spec, cache_path=":memory:", gamma=args.gamma) as critic:
                rows[spec] = np.concatenate(critic.score(queries))
        for name, values in rows.items():
            values = values[~np.isnan(values)]
            print(f"| {task} | {name} | {values.mean():.2f} | {values.std():.2f} | "
                  f"{values.min():.2f} | {values.max():.2f} |")


if __name__ == "__main__":
    main()
