"""How good is a critic? Its values against the environment's oracle on states of a task.

The oracle is the environment's own (``env.oracle_context()``, the environment contract):
the planner's exact Q* on the household tasks, the walkthrough's values (a lower bound of
Q*, see ``vias.games.tw.oracle``) on TextWorld games.

States come from walks on task instances that mix optimal and random actions (so they
cover the path to the goal and the detours an exploring agent takes). For each state the
critic scores every admissible action once, and is compared with Q*(s, a) =
gamma ** (optimal steps left after a):

- ``top1``: share of states where the critic's best action is an optimal one;
- ``spearman``: mean rank correlation between f and Q* over the states where Q* is not
  constant;
- ``mae``: mean |f - Q*| over all answered actions (a calibration measure: minilm's values
  are relative, so its MAE says little);
- ``queries`` and ``seconds_per_query``: what the critic cost (cache hits included).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from vias.critics.base import Critic, CriticQuery
from vias.games import make_env
from vias.home.tasks import HELDOUT


@dataclass
class CriticReport:
    critic: str
    task: str
    states: int
    top1: float
    spearman: float
    mae: float
    queries: int
    seconds_per_query: float
    is_language_model: bool
    protocol: str = HELDOUT

    def as_dict(self) -> dict:
        return asdict(self)


def sample_states(task: str, count: int, seed: int = 0, split: str = "test",
                  optimal_share: float = 0.6, protocol: str = HELDOUT, home_seed: int = 0):
    """``count`` (env snapshot, query) pairs from walks on ``task``'s instances."""
    rng = np.random.default_rng(seed)
    env = make_env(task, split, protocol=protocol, home_seed=home_seed)
    picked = []
    instance_seed = 0
    while len(picked) < count:
        observation, info = env.reset(options={"instance_seed": instance_seed})
        instance_seed += 1
        for _ in range(int(info["instance"]["optimal_length"]) + 2):
            if len(picked) >= count:
                break
            context = env.oracle_context()
            if not info["success"]:
                picked.append(CriticQuery(env.goal_text, observation,
                                          tuple(env.admissible_texts), context, env.domain))
            best = context.best_action_index()
            if best is not None and rng.random() < optimal_share:
                action = info["admissible"][best]
            else:
                action = info["admissible"][int(rng.integers(len(info["admissible"])))]
            observation, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
    env.close()
    return picked


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Rank correlation with average ranks for ties; NaN when either side is constant."""
    ra, rb = _ranks(np.asarray(a, dtype=float)), _ranks(np.asarray(b, dtype=float))
    ra, rb = ra - ra.mean(), rb - rb.mean()
    if not ra.any() or not rb.any():
        return float("nan")
    return float(ra @ rb / np.sqrt((ra @ ra) * (rb @ rb)))


def _ranks(values: np.ndarray) -> np.ndarray:
    """Ranks 0..n-1, ties given their mean rank (as Spearman's rho needs)."""
    order = np.argsort(values, kind="stable")
    ranks = np.empty(len(values))
    ranks[order] = np.arange(len(values), dtype=float)
    sorted_values = values[order]
    starts = np.flatnonzero(np.r_[True, sorted_values[1:] != sorted_values[:-1]])
    ends = np.r_[starts[1:], len(values)]
    for start, end in zip(starts, ends, strict=True):
        if end - start > 1:
            ranks[order[start:end]] = (start + end - 1) / 2.0
    return ranks


def evaluate_critic(critic: Critic, task: str, states: int = 200, seed: int = 0,
                    gamma: float = 0.9, split: str = "test", protocol: str = HELDOUT,
                    home_seed: int = 0) -> CriticReport:
    queries = sample_states(task, states, seed, split, protocol=protocol, home_seed=home_seed)
    started = time.perf_counter()
    answers = critic.score(queries)
    elapsed = time.perf_counter() - started
    top1, correlations, errors = [], [], []
    for query, values in zip(queries, answers, strict=True):
        truth = np.asarray(query.context.action_values(gamma), dtype=np.float64)
        known = ~np.isnan(values)
        if not known.any():
            top1.append(0.0)
            continue
        best = int(np.argmax(np.where(known, values, -np.inf)))
        top1.append(float(truth[best] >= truth.max() - 1e-9))
        errors.extend(np.abs(values[known] - truth[known]))
        if known.sum() >= 2:
            rho = spearman(values[known], truth[known])
            if not np.isnan(rho):
                correlations.append(rho)
    return CriticReport(
        critic=critic.name,
        task=task,
        states=len(queries),
        top1=float(np.mean(top1)),
        spearman=float(np.mean(correlations)) if correlations else float("nan"),
        mae=float(np.mean(errors)) if errors else float("nan"),
        queries=len(queries),
        seconds_per_query=elapsed / max(1, len(queries)),
        is_language_model=critic.is_language_model,
        protocol=protocol,
    )
