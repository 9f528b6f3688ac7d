"""How well a critic's ranking of what an agent did agrees with the returns it got, per task.

    python benchmarks/studies/critic_agreement.py [--critics minilm,random,oracle:0.05]
        [--observations 3000] [--tolerance 0.2]

For each task (paper protocol) and critic: VIS's first collection with today's defaults
(``--observations`` distinct observations, the collecting agent random with probability 0.5
and greedy on the critic's values otherwise), then the rank correlation of each step's f of
the action taken with the discounted return that followed in its episode, and the weight
that ``critic_trust = agreement`` gives it (``vias.methods.evidence.agreement_weight``).
Against: the planner oracle, whose ranking is right by construction.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from vias.critics.spec import make_critic
from vias.games import make_env
from vias.home.tasks import PAPER, TASKS
from vias.methods.vis import collect, collection_agreement


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--critics", default="minilm,random,oracle:0.05")
    parser.add_argument("--observations", type=int, default=3000)
    parser.add_argument("--tolerance", type=float, default=0.2)
    parser.add_argument("--gamma", type=float, default=0.9)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print("| task | critic | steps | successes | pairs | rank agreement | weight |")
    print("|---|---|---|---|---|---|---|")
    for task in TASKS:
        for spec in [c.strip() for c in args.critics.split(",") if c.strip()]:
            env = make_env(task, "train", protocol=PAPER)
            critic = make_critic(spec, gamma=args.gamma, seed=0)
            steps = []
            samples, values = collect(env, args.observations, np.random.default_rng([0, 2]),
                                      critic, 0.5, steps=steps, patience=1000)
            answers = {s.query.observation: v for s, v in zip(samples, values, strict=True)}
            agreement = collection_agreement(steps, answers, args.gamma)
            rho = agreement.correlation()
            successes = sum(step.reward > 0 for step in steps)
            print(f"| {task} | {spec} | {len(steps)} | {successes} | {len(agreement)} | "
                  f"{rho:.3f} | {agreement.weight(args.tolerance):.2f} |", flush=True)
            critic.close()


if __name__ == "__main__":
    main()
