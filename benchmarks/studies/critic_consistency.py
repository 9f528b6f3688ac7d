"""How Bellman-consistent is a critic? Its own residual, and the trust the learner gives it.

    python benchmarks/studies/critic_consistency.py [--critics oracle,oracle:0.05,oracle:0.1,minilm]
                                            [--steps 300] [--seed 0]

A random agent plays each task's train split; the critic is asked about every observation;
printed per critic and task: the mean over the steps of
|f(o, a) - (r + gamma (1 - terminated) max_a' f(o', a'))| and the trust
exp(-(residual / trust_tolerance)^2) that scales the critic's terms in training under the
default ``critic_trust = "consistency"`` (there the residual is measured over VIS's own
collection, which follows the critic half of the time, so it comes out lower).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from vias.agent.config import AgentConfig
from vias.critics.spec import make_critic
from vias.home.env import HouseholdEnv
from vias.home.tasks import TASKS
from vias.methods.vis import Step, critic_consistency, critic_query


def residual(spec: str, task: str, steps: int, seed: int, gamma: float) -> float:
    critic = make_critic(spec, cache_path=":memory:", gamma=gamma, seed=seed)
    env, rng = HouseholdEnv(task, "train"), np.random.default_rng(seed)
    observation, info = env.reset(seed=seed)
    answers, path = {}, []
    for _ in range(steps):
        if observation not in answers:
            answers[observation] = critic.score([critic_query(env, observation)])[0]
        action = int(rng.integers(len(info["admissible"])))
        before, n_actions = observation, len(info["admissible"])
        observation, reward, terminated, truncated, info = env.step(info["admissible"][action])
        if observation not in answers:
            answers[observation] = critic.score([critic_query(env, observation)])[0]
        path.append(Step(before, action, reward, terminated, observation, n_actions))
        if terminated or truncated:
            observation, info = env.reset()
    critic.close()
    return critic_consistency(path, answers, gamma)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--critics", default="oracle,oracle:0.05,oracle:0.1,minilm")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    defaults = AgentConfig()
    print(f"critic Bellman residual over {args.steps} random steps per task "
          f"(trust = exp(-(residual / {defaults.trust_tolerance:g})^2))")
    print(f"{'critic':<14}" + "".join(f"{t:>24}" for t in TASKS))
    for spec in [c.strip() for c in args.critics.split(",") if c.strip()]:
        cells = []
        for task in TASKS:
            value = residual(spec, task, args.steps, args.seed, defaults.gamma)
            trust = math.exp(-((value / defaults.trust_tolerance) ** 2))
            cells.append(f"{value:.3f} (trust {trust:.2f})")
        print(f"{spec:<14}" + "".join(f"{c:>24}" for c in cells))


if __name__ == "__main__":
    main()
