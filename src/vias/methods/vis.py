"""Value initialization shaping (Section 4.1, Eq. 3): pre-train Q on the critic's values.

1. Collect observations before training: a random agent plays the train split (or given
   demonstration transcripts are replayed), keeping each distinct observation once.
2. Ask the critic for every admissible action of each observation: D_init = {(o, a, f)}.
3. Minimise (f - Q(o, a))^2 on every head each action uses, then sync the target network.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vias.critics.base import CriticQuery
from vias.critics.oracle import PlannerContext
from vias.home.env import HouseholdEnv


class DemonstrationError(ValueError):
    """A demonstration file that cannot be replayed (names the file and line)."""


@dataclass
class Sample:
    """One observation with its admissible actions (texts and id triples)."""

    query: CriticQuery
    admissible_ids: np.ndarray


def critic_query(env: HouseholdEnv, observation: str) -> CriticQuery:
    """The critic's question about the env's current observation."""
    return CriticQuery(
        goal=env.instance.goal_text,
        observation=observation,
        actions=tuple(env.admissible_texts),
        context=PlannerContext(env.instance, env.state, tuple(env.admissible)),
    )


def collect(
    env: HouseholdEnv,
    count: int,
    rng: np.random.Generator,
    critic=None,
    epsilon: float = 1.0,
) -> tuple[list[Sample], list[np.ndarray] | None]:
    """Distinct observations met by an agent on the env's split, before any training.

    Without a critic the agent is uniformly random. With one it is epsilon-greedy on the
    critic's values: the answers are needed for D_init anyway, and following them part of
    the time reaches the states near the goal that a random agent rarely sees. Returns the
    samples and, with a critic, its values for each.
    """
    samples: dict[str, Sample] = {}
    values: dict[str, np.ndarray] = {}
    observation, info = env.reset(seed=int(rng.integers(2**31 - 1)))
    budget = 50 * count
    while len(samples) < count and budget > 0:
        budget -= 1
        if observation not in samples:
            samples[observation] = Sample(critic_query(env, observation), env.admissible_ids)
            if critic is not None:
                values[observation] = critic.score([samples[observation].query])[0]
        action = int(rng.integers(len(info["admissible"])))
        if critic is not None and rng.random() >= epsilon:
            action = int(np.argmax(np.nan_to_num(values[observation], nan=-1.0)))
        observation, _, terminated, truncated, info = env.step(info["admissible"][action])
        if terminated or truncated:
            observation, info = env.reset()
    if critic is None:
        return list(samples.values()), None
    return list(samples.values()), [values[o] for o in samples]


def collect_demos(env: HouseholdEnv, path: str | Path, count: int) -> list[Sample]:
    """Observations along demonstration transcripts.

    The file holds one JSON object per line: ``{"instance_seed": 3, "actions": ["walk to
    the kitchencabinet", ...]}``, played on the env's split. An action that is not
    admissible where it is played is an error naming the line.
    """
    samples: dict[str, Sample] = {}
    for number, line in enumerate(Path(path).read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            demo = json.loads(line)
            seed, actions = int(demo["instance_seed"]), list(demo["actions"])
        except (ValueError, KeyError, TypeError):
            raise DemonstrationError(
                f'{path}:{number}: expected {{"instance_seed": N, "actions": [...]}}'
            ) from None
        observation, info = env.reset(options={"instance_seed": seed})
        for action in actions:
            if observation not in samples:
                samples[observation] = Sample(critic_query(env, observation), env.admissible_ids)
            if action not in info["admissible"]:
                raise DemonstrationError(f"{path}:{number}: {action!r} is not admissible there")
            observation, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        if len(samples) >= count:
            break
    return list(samples.values())[:count]


def pretrain(
    learner,
    tokenizer,
    samples: list[Sample],
    values: list[np.ndarray],
    updates: int,
    batch_observations: int,
    rng: np.random.Generator,
    on_update: Callable[[int, float], None] | None = None,
) -> dict[str, float]:
    """Eq. 3 over D_init; returns the loss before and after pre-training."""
    rows = []  # (token ids, action ids [N, 3], f [N]) of the answered actions
    for sample, f in zip(samples, values, strict=True):
        known = ~np.isnan(f)
        if known.any():
            rows.append(
                (tokenizer.encode(sample.query.observation), sample.admissible_ids[known], f[known])
            )
    if not rows:
        raise RuntimeError("VIS: the critic answered none of the pre-training queries")

    def batch(indices):
        obs, actions, targets = [], [], []
        for k in indices:
            tokens, ids, f = rows[k]
            obs.extend([tokens] * len(ids))
            actions.append(ids)
            targets.append(f)
        return obs, np.concatenate(actions), np.concatenate(targets)

    first = last = float("nan")
    for update in range(updates):
        chosen = rng.choice(len(rows), size=min(batch_observations, len(rows)), replace=False)
        loss = learner.pretrain_step(*batch(chosen))["vis_loss"]
        first = loss if update == 0 else first
        last = loss
        if on_update is not None:
            on_update(update, loss)
    learner.sync_target()
    return {
        "vis_pairs": float(sum(len(r[1]) for r in rows)),
        "vis_loss_first": first,
        "vis_loss_last": last,
        "vis_observations": float(len(rows)),
    }
