"""How far is a trained policy's Q from the planner's Q* on the states its test episodes reach?

    python benchmarks/studies/value_error.py RUN_FOLDER [RUN_FOLDER ...] [--episodes 30]

For every run folder with a checkpoint, the greedy policy of the checkpoint plays the run's
evaluation instances (instance seeds 0, 1, ...), as the run's evaluation does. At each
state it reaches, the admissible actions' Q are compared with their exact Q* (the
planner's, gamma of the run). Printed per run:

- success, steps, and the share of steps whose chosen action is not optimal by Q*;
- the *ranking error*: per state with 3 or more actions, the standard deviation of Q about
  its least-squares line in Q* (a + b Q*), averaged over states. It ignores the scale and
  offset that VIS's trust shrink and TD give Q, and measures what decides the greedy
  choice: how far each action sits from where its Q* would put it, beside the gaps
  between actions (one turn of the task: (1 - gamma) Q*, about 0.05).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from vias.experiments.policy import LoadedPolicy
from vias.home.planner import q_star


def measure(folder: str, episodes: int) -> dict[str, float]:
    policy = LoadedPolicy.from_run(folder)
    env, gamma = policy.env, policy.config.agent.gamma
    steps = wrong = successes = 0
    errors = []
    for seed in range(episodes):
        observation, info = env.reset(options={"instance_seed": seed})
        done = False
        while not done:
            decision = policy.decide(observation, info["admissible"], info["admissible_ids"])
            exact = np.asarray(q_star(env.instance, env.state, list(env.admissible), gamma))
            q = np.asarray(decision.values, dtype=float)
            if len(exact) >= 3:
                design = np.stack([np.ones_like(exact), exact], axis=1)
                coef, *_ = np.linalg.lstsq(design, q, rcond=None)
                errors.append(float(np.std(q - design @ coef)))
            steps += 1
            wrong += int(exact[int(np.argmax(q))] < exact.max() - 1e-9)
            observation, _, terminated, truncated, info = env.step(decision.action)
            done = terminated or truncated
        successes += int(info["success"])
    return {"success": successes / episodes, "steps": steps, "not_optimal": wrong / steps,
            "ranking_error": float(np.mean(errors)) if errors else float("nan")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", help="run folders with a checkpoint")
    parser.add_argument("--episodes", type=int, default=30)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print("| run | success | steps | not optimal | ranking error |")
    print("|---|---|---|---|---|")
    for folder in args.folders:
        m = measure(folder, args.episodes)
        print(f"| {folder} | {m['success']:.2f} | {m['steps']} | {m['not_optimal']:.2f} | "
              f"{m['ranking_error']:.3f} |", flush=True)


if __name__ == "__main__":
    main()
