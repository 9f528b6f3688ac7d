"""Speed of the household simulator: environment steps, resets, and planner searches.

    python benchmarks/env_speed.py [--steps 20000] [--resets 300] [--plans 300]

For each task, on generated homes and on VirtualHome's TestScene1 when the shared scenes
are there (``../shared/virtualhome`` from the project root, or ``VIAS_VIRTUALHOME_DIR``):

- step: microseconds per ``env.step`` with a random admissible action given as text; a
  step computes the next state, the observation text and the admissible actions with
  their texts and id triples (episode resets happen outside the timer);
- core: the same work without the environment (``World.apply`` + ``describe`` +
  ``World.admissible``), and the step/core ratio (the environment's own overhead);
- reset: microseconds per ``env.reset`` on a new instance seed (sampling a new instance,
  which includes its optimal plan), and how many steps cost as much as one reset;
- plans/s: planner searches per second from random mid-episode states, with the
  instance's planner cache cleared before each call, so every call is a real search;
  plan len: their mean length; admissible: mean admissible actions per step.

Against: the simulator's own core (step/core: what the environment adds to the world model)
and the project's budget of tens of microseconds a step (docs/design/run-time.md); VirtualHome's
TestScene1 beside the generated homes says how the figures carry over to a real scene.
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import time
from pathlib import Path

from vias.home.env import HouseholdEnv
from vias.home.graph import SceneGraph
from vias.home.planner import plan
from vias.home.text import describe

TASKS = ("setup-table", "prepare-food", "turn-on-tv")


def virtualhome_scene() -> Path | None:
    root = os.environ.get("VIAS_VIRTUALHOME_DIR")
    folder = Path(root) if root else Path(__file__).resolve().parents[1].parent / "shared" / (
        "virtualhome"
    )
    path = folder / "scenes" / "TestScene1_graph.json"
    return path if path.is_file() else None


def time_steps(env: HouseholdEnv, steps: int, rng: random.Random, pool: int):
    """Microseconds per step, and the mean number of admissible actions met."""
    env.reset(options={"instance_seed": rng.randrange(pool)})
    elapsed, admissible = 0.0, 0
    for _ in range(steps):
        action = rng.choice(env.admissible_texts)
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        elapsed += time.perf_counter() - start
        admissible += len(env.admissible_texts)
        if terminated or truncated:
            env.reset(options={"instance_seed": rng.randrange(pool)})
    return elapsed / steps * 1e6, admissible / steps


def time_core(env: HouseholdEnv, steps: int, rng: random.Random, pool: int) -> float:
    """Microseconds per step of the simulator alone: apply, describe, admissible."""
    env.reset(options={"instance_seed": rng.randrange(pool)})
    world, state = env.instance.world, env.instance.initial
    admissible = world.admissible(state)
    elapsed = 0.0
    for k in range(steps):
        action = rng.choice(admissible)
        start = time.perf_counter()
        state = world.apply(state, action)
        describe(world, state)
        admissible = world.admissible(state)
        elapsed += time.perf_counter() - start
        if k % 60 == 59:  # back to the start now and then, as episodes do
            state = env.instance.initial
            admissible = world.admissible(state)
    return elapsed / steps * 1e6


def time_resets(env: HouseholdEnv, resets: int, rng: random.Random) -> float:
    seeds = rng.sample(range(1_000_000, 2_000_000), resets)  # fresh: not in any cache
    start = time.perf_counter()
    for seed in seeds:
        env.reset(options={"instance_seed": seed})
    return (time.perf_counter() - start) / resets * 1e6


def time_plans(env: HouseholdEnv, plans: int, rng: random.Random, pool: int):
    """Planner calls per second from random mid-episode states, and their mean length."""
    cases = []
    while len(cases) < plans:
        env.reset(options={"instance_seed": rng.randrange(pool)})
        instance, world, state = env.instance, env.instance.world, env.instance.initial
        for _ in range(rng.randint(0, 12)):
            state = world.apply(state, rng.choice(world.admissible(state)))
        if not instance.satisfied(state):
            cases.append((instance, state))
    lengths = []
    elapsed = 0.0
    for instance, state in cases:
        instance.__dict__.pop("_planner_cache", None)
        start = time.perf_counter()
        steps = plan(instance, state)
        elapsed += time.perf_counter() - start
        lengths.append(len(steps))
    return plans / elapsed, statistics.mean(lengths)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20_000, help="timed steps per row")
    parser.add_argument("--resets", type=int, default=300, help="timed resets per row")
    parser.add_argument("--plans", type=int, default=300, help="timed planner calls per row")
    parser.add_argument("--scene-resets", type=int, default=10,
                        help="timed resets per row on TestScene1 (a few tenths of a second each)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    scenes: list[tuple[str, SceneGraph | None]] = [("generated", None)]
    path = virtualhome_scene()
    if path is not None:
        scenes.append(("TestScene1", SceneGraph.load(path)))
    else:
        print("(VirtualHome TestScene1 not found: generated homes only)")

    header = (f"{'task':<13} {'scene':<11} {'step us':>8} {'core us':>8} {'step/core':>9} "
              f"{'reset us':>9} {'reset/step':>10} {'plans/s':>8} {'plan len':>8} "
              f"{'admissible':>10}")
    print(header)
    print("-" * len(header))
    for scene_name, scene in scenes:
        for task in TASKS:
            rng = random.Random(f"{args.seed}/{task}/{scene_name}")
            env = HouseholdEnv(task, scene=scene)
            # instance seeds drawn from a pool (instances are cached): resets are timed apart
            pool = 200 if scene is None else 12
            step_us, admissible = time_steps(env, args.steps, rng, pool)
            core_us = time_core(env, args.steps, rng, pool)
            resets = args.resets if scene is None else args.scene_resets
            reset_us = time_resets(env, resets, rng)
            plans_per_s, plan_len = time_plans(env, args.plans, rng, pool)
            print(f"{task:<13} {scene_name:<11} {step_us:>8.1f} {core_us:>8.1f} "
                  f"{step_us / core_us:>9.2f} {reset_us:>9.0f} {reset_us / step_us:>10.1f} "
                  f"{plans_per_s:>8.0f} {plan_len:>8.2f} {admissible:>10.1f}")


if __name__ == "__main__":
    main()
