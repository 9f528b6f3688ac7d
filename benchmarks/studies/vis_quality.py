"""How good is the warm start itself? VIS with the exact critic, before any training.

    python benchmarks/studies/vis_quality.py [--tasks all] [--seeds 0] [--episodes 30] [--workers 2]

For each task and seed, TDQN+VIS with the exact planner oracle is pre-trained (no training
step) in four forms, and its greedy policy plays the first ``--episodes`` instances of the
held-out test split:

- ``paper``: one collection by an agent half random, half following the critic, no
  mention bits;
- ``+mentions``: the object heads see where their object is named in the text;
- ``+rounds``: two more rounds collected by the pre-trained agent itself (DAgger);
- ``default``: both (vias's defaults).

Printed: success rate and mean episode length over the episodes, per task and form.
"""

from __future__ import annotations

import argparse
import multiprocessing
import tempfile

import numpy as np

FORMS = {
    "paper": {"mentions": False, "vis_rounds": 1},
    "+mentions": {"mentions": True, "vis_rounds": 1},
    "+rounds": {"mentions": False, "vis_rounds": 3},
    "default": {},
}


def vis_success(task: str, form: str, seed: int, episodes: int) -> tuple[float, float]:
    import torch

    from vias.home.env import HouseholdEnv
    from vias.train.config import RunConfig
    from vias.train.loop import Trainer

    torch.set_num_threads(1)
    config = RunConfig(task=task, method="tdqn-vis", critic="oracle", steps=0, seed=seed,
                       eval_episodes=1, checkpoint_every=10**9, protocol="heldout")
    for name, value in FORMS[form].items():
        setattr(config.shaping if hasattr(config.shaping, name) else config.agent, name, value)
    with tempfile.TemporaryDirectory() as out:
        trainer = Trainer(config, out, quiet=True)
        trainer.run()
    env, successes, lengths = HouseholdEnv(task, "test"), [], []
    for instance in range(episodes):
        observation, info = env.reset(options={"instance_seed": instance})
        done = False
        while not done:
            q = trainer.learner.q_values([trainer.tokenizer.encode(observation)],
                                         [info["admissible_ids"]])[0]
            observation, _, terminated, truncated, info = env.step(
                info["admissible"][int(np.argmax(q))]
            )
            done = terminated or truncated
        successes.append(float(info["success"]))
        lengths.append(info["steps"])
    return float(np.mean(successes)), float(np.mean(lengths))


def _job(args):
    return args, vis_success(*args)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--forms", default=",".join(FORMS))
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    from vias.experiments.grid import parse_seeds, parse_tasks

    tasks, seeds = parse_tasks(args.tasks), parse_seeds(args.seeds)
    forms = [f.strip() for f in args.forms.split(",")]
    unknown = [f for f in forms if f not in FORMS]
    if unknown:
        raise SystemExit(f"unknown form(s) {unknown}: use {', '.join(FORMS)}")
    jobs = [(t, f, s, args.episodes) for t in tasks for f in forms for s in seeds]
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        results = dict(pool.map(_job, jobs))
    print(f"VIS with the exact oracle, greedy success on {args.episodes} held-out instances "
          f"(mean over seeds {args.seeds}; mean episode length in brackets)")
    print(f"{'task':<14}" + "".join(f"{f:>18}" for f in forms))
    for task in tasks:
        cells = []
        for form in forms:
            values = [results[(task, form, s, args.episodes)] for s in seeds]
            success = np.mean([v[0] for v in values])
            length = np.mean([v[1] for v in values])
            cells.append(f"{success:.2f} ({length:4.1f})")
        print(f"{task:<14}" + "".join(f"{c:>18}" for c in cells))


if __name__ == "__main__":
    main()
