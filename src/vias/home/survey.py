"""How hard a task is under a protocol, measured: the figures behind `vias tasks`.

A uniform-random policy over the admissible actions plays ``episodes`` instances of the
train split to their step limit; the survey reports its success rate (what exploration
alone finds, hence whether a sparse reward can be learned at all), the optimal plan
lengths and step limits of those instances, the admissible actions per step and the
distinct observations the episodes met.
"""

from __future__ import annotations

import random
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from vias.home.graph import SceneGraph
from vias.home.tasks import HELDOUT, get_task


@dataclass(frozen=True)
class TaskSurvey:
    task: str
    protocol: str
    episodes: int
    random_success: float  # share of random episodes that reached the goal
    optimal_min: int
    optimal_mean: float
    optimal_max: int
    step_limit_mean: float
    admissible_mean: float  # admissible actions per step of the random episodes
    distinct_observations: int  # distinct (goal, observation) texts the episodes met
    distinct_goals: int

    def as_dict(self) -> dict:
        return asdict(self)


def survey_task(task: str, protocol: str = HELDOUT, episodes: int = 200, seed: int = 0,
                scene: str | Path | SceneGraph | None = None, home_seed: int = 0,
                split: str = "train") -> TaskSurvey:
    """Play ``episodes`` train instances (seeds seed, seed+1, ...) with a random policy."""
    from vias.home.env import HouseholdEnv  # env imports this package's tasks; keep it lazy

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    env = HouseholdEnv(task, split, scene=scene, protocol=protocol, home_seed=home_seed)
    rng = random.Random(f"survey/{task}/{protocol}/{seed}")
    successes, optimal, limits, admissible = 0, [], [], []
    observations, goals = set(), set()
    for k in range(episodes):
        observation, info = env.reset(options={"instance_seed": seed + k})
        optimal.append(info["instance"]["optimal_length"])
        limits.append(info["max_steps"])
        goals.add(info["goal"])
        observations.add(observation)
        done = False
        while not done:
            admissible.append(len(info["admissible"]))
            action = rng.choice(info["admissible"])
            observation, _, terminated, truncated, info = env.step(action)
            observations.add(observation)
            done = terminated or truncated
        successes += bool(info["success"])
    return TaskSurvey(
        task=get_task(task).name,
        protocol=protocol,
        episodes=episodes,
        random_success=successes / episodes,
        optimal_min=int(min(optimal)),
        optimal_mean=float(np.mean(optimal)),
        optimal_max=int(max(optimal)),
        step_limit_mean=float(np.mean(limits)),
        admissible_mean=float(np.mean(admissible)),
        distinct_observations=len(observations),
        distinct_goals=len(goals),
    )


def format_surveys(surveys: list[TaskSurvey]) -> str:
    """A markdown table, one row per task and protocol."""
    lines = [
        "| task | protocol | random success | optimal length (min / mean / max) | step limit "
        "| admissible actions | distinct observations | distinct goals |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in surveys:
        lines.append(
            f"| {get_task(s.task).title} | {s.protocol} | {s.random_success:.3f} "
            f"({s.episodes} episodes) | {s.optimal_min} / {s.optimal_mean:.1f} / {s.optimal_max} "
            f"| {s.step_limit_mean:.0f} | {s.admissible_mean:.1f} | {s.distinct_observations} "
            f"| {s.distinct_goals} |"
        )
    return "\n".join(lines)
