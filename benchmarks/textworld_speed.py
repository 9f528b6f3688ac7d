"""Speed of TextWorld games behind the contract, and how often the walkthrough is not shortest.

    python benchmarks/textworld_speed.py [--tasks tw-coin:5,tw-treasure:5,tw-cooking:2]
                                         [--steps 1000] [--shortest 200] [--budget 20000]
                                         [--json FILE]

For each task (its train games, generated into the cache on first use):

- steps/s: ``env.step`` with a random admissible command (the interpreter's answer, the
  cleaned observation, the admissible commands as texts and id triples);
- with oracle: the same walk where every step also asks the walkthrough oracle for the
  value of every admissible command (what ``vias train`` with ``--critic oracle`` does when
  it queries every step), and the oracle's milliseconds per query;
- admissible: mean admissible commands per step;
- shortest (with ``--shortest N``): on N states of walks that mix walkthrough and random
  commands, the share where TextWorld's walkthrough is longer than the shortest plan found
  by breadth-first search over the game's logical states, and its mean excess in steps;
  states whose search exceeds its budget are counted apart.

Against: the same walk without the oracle (what the critic's answers add to a step), and
breadth-first search's shortest plan as the reference for the walkthrough's length.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from vias.games import make_env
from vias.games.tw.oracle import (
    DEFAULT_SEARCH_BUDGET,
    SearchBudgetExceeded,
    shortest_plan_length,
)

DEFAULT_TASKS = "tw-coin:5,tw-treasure:5,tw-cooking:2"


def random_steps(env, steps: int, rng: np.random.Generator, oracle: bool) -> dict:
    _, info = env.reset(options={"instance_seed": 0})
    instance, stepped, admissible, oracle_seconds = 0, 0.0, 0, 0.0
    for _ in range(steps):
        admissible += len(info["admissible"])
        if oracle:
            start = time.perf_counter()
            env.oracle_context().action_values(0.9)
            oracle_seconds += time.perf_counter() - start
        command = info["admissible"][int(rng.integers(len(info["admissible"])))]
        start = time.perf_counter()
        _, _, terminated, truncated, info = env.step(command)
        stepped += time.perf_counter() - start
        if terminated or truncated:
            instance += 1
            _, info = env.reset(options={"instance_seed": instance})
    return {"steps_per_s": steps / (stepped + oracle_seconds),
            "oracle_ms": 1000 * oracle_seconds / steps if oracle else None,
            "admissible": admissible / steps}


def walkthrough_excess(env, states: int, rng: np.random.Generator, budget: int,
                       walkthrough_share: float = 0.6) -> dict:
    """How often the walkthrough is longer than the shortest plan, on walk states."""
    longer, excess, exceeded, measured, instance = 0, [], 0, 0, 0
    _, info = env.reset(options={"instance_seed": instance})
    while measured + exceeded < states:
        walkthrough = env.walkthrough()
        if walkthrough:
            try:
                shortest = shortest_plan_length(env.tracker, budget)
            except SearchBudgetExceeded:
                exceeded += 1
            else:
                measured += 1
                if shortest is not None and len(walkthrough) > shortest:
                    longer += 1
                    excess.append(len(walkthrough) - shortest)
        if walkthrough and rng.random() < walkthrough_share:
            command = walkthrough[0]
        else:
            command = info["admissible"][int(rng.integers(len(info["admissible"])))]
        _, _, terminated, truncated, info = env.step(command)
        if terminated or truncated or not walkthrough:
            instance += 1
            _, info = env.reset(options={"instance_seed": instance})
    return {"states": measured, "longer_share": longer / measured if measured else None,
            "mean_excess": float(np.mean(excess)) if excess else 0.0,
            "over_budget": exceeded}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=DEFAULT_TASKS)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--shortest", type=int, default=0, metavar="N",
                        help="states on which to compare the walkthrough with the shortest plan")
    parser.add_argument("--budget", type=int, default=DEFAULT_SEARCH_BUDGET,
                        help="states per search before it gives up (counted apart)")
    parser.add_argument("--json", help="also write the figures to this file")
    args = parser.parse_args()
    rows = []
    print(f"{'task':28s} {'steps/s':>8s} {'w/ oracle':>9s} {'oracle ms':>9s} "
          f"{'admissible':>10s} {'longer':>7s} {'excess':>7s} {'states':>6s}")
    for task in args.tasks.split(","):
        env = make_env(task, "train")
        sys.stdout.flush()
        plain = random_steps(env, args.steps, np.random.default_rng(0), oracle=False)
        with_oracle = random_steps(env, args.steps, np.random.default_rng(0), oracle=True)
        row = {"task": task, "steps_per_s": plain["steps_per_s"],
               "steps_per_s_with_oracle": with_oracle["steps_per_s"],
               "oracle_ms_per_query": with_oracle["oracle_ms"],
               "admissible": plain["admissible"]}
        if args.shortest:
            row["shortest"] = walkthrough_excess(env, args.shortest, np.random.default_rng(1),
                                                 args.budget)
        env.close()
        rows.append(row)
        shortest = row.get("shortest") or {}
        longer = shortest.get("longer_share")
        print(f"{task:28s} {row['steps_per_s']:8.0f} {row['steps_per_s_with_oracle']:9.0f} "
              f"{row['oracle_ms_per_query']:9.2f} {row['admissible']:10.1f} "
              f"{'-' if longer is None else f'{longer:.2f}':>7s} "
              f"{shortest.get('mean_excess', 0):7.2f} {shortest.get('states', 0):6d}"
              + (f"  ({shortest['over_budget']} over the search budget)"
                 if shortest.get("over_budget") else ""), flush=True)
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(rows, handle, indent=2)


if __name__ == "__main__":
    main()
