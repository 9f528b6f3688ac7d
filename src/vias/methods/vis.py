"""Value initialization shaping (Section 4.1, Eq. 3): pre-train Q on the critic's values.

1. Collect observations before training: an agent that is partly random and partly follows
   the critic plays the train split (or given demonstration transcripts are replayed),
   keeping each distinct observation once. Optionally, in further rounds, the pre-trained
   agent itself collects more (acting greedily on its Q, at random now and then), so that
   D_init also holds the states its own mistakes lead to (DAgger, Ross et al. 2011).
2. Ask the critic for every admissible action of each observation: D_init = {(o, a, f)}.
3. Minimise (f - Q(o, a))^2 (Eq. 3), then sync the target network. D_init stays with the
   run: the learner may keep Eq. 3 in its loss during training (``AgentConfig.init_weight``).
4. With ``vis_trust``, shrink what was fitted towards a prior value (the fresh network's
   mean, or the critic's) by the fit's trust, keeping each state's ranking: by default
   ``consistency_trust`` of the fitted values' own Bellman residual (``critic_consistency``
   of ``fitted_values``); with ``vis_trust_measure = "agreement"`` the critic's rank
   agreement with the returns of the collection (``collection_agreement``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vias.agent.replay.init_buffer import InitBuffer
from vias.critics.base import CriticQuery
from vias.games.contract import TextEnv
from vias.methods.evidence import ReturnAgreement


class DemonstrationError(ValueError):
    """A demonstration file that cannot be replayed (names the file and line)."""


@dataclass(frozen=True)
class Step:
    """One step of a collecting agent: observation, action index, reward, next observation."""

    observation: str
    action: int
    reward: float
    terminated: bool
    next_observation: str
    n_actions: int = -1  # admissible actions of the observation when the step was taken
    episode_over: bool = False  # terminated or truncated: the next step begins an episode


@dataclass
class Sample:
    """One observation with its admissible actions (texts and id triples)."""

    query: CriticQuery
    admissible_ids: np.ndarray


def critic_query(env: TextEnv, observation: str) -> CriticQuery:
    """The critic's question about the env's current observation."""
    return CriticQuery(
        goal=env.goal_text,
        observation=observation,
        actions=tuple(env.admissible_texts),
        context=env.oracle_context(),
        domain=env.domain,
    )


def collect(
    env: TextEnv,
    count: int,
    rng: np.random.Generator,
    critic=None,
    epsilon: float = 1.0,
    greedy: Callable[[str, dict, np.ndarray], int] | None = None,
    known: Collection[str] = (),
    steps: list[Step] | None = None,
    patience: int | None = None,
) -> tuple[list[Sample], list[np.ndarray] | None]:
    """Distinct observations met by an agent on the env's split, before any training.

    Without a critic the agent is uniformly random. With one it acts at random with
    probability ``epsilon`` and otherwise greedily: on the critic's values by default (the
    answers are needed for D_init anyway, and following them part of the time reaches the
    states near the goal that a random agent rarely sees), or by ``greedy(observation, info,
    values)`` (the pre-trained agent itself, in the later rounds of VIS). Observations in
    ``known`` are walked through but not collected again; ``steps``, when given, receives
    every step taken. With ``patience``, the walk stops early once that many steps in a row
    brought no new observation (a small game's states are all known by then). Returns the
    samples and, with a critic, its values for each.
    """
    samples: dict[str, Sample] = {}
    values: dict[str, np.ndarray] = {}
    observation, info = env.reset(seed=int(rng.integers(2**31 - 1)))
    budget = 50 * count
    since_new = 0  # steps since the last new observation
    while len(samples) < count and budget > 0:
        if patience is not None and since_new >= patience:
            break
        budget -= 1
        since_new += 1
        query_values = values.get(observation)
        if observation not in samples and observation not in known:
            since_new = 0
            samples[observation] = Sample(critic_query(env, observation), env.admissible_ids)
            if critic is not None:
                query_values = values[observation] = critic.score([samples[observation].query])[0]
        action = int(rng.integers(len(info["admissible"])))
        if critic is not None and rng.random() >= epsilon:
            if greedy is not None:
                action = greedy(observation, info, query_values)
            else:
                if query_values is None:  # a known observation: ask again (cached)
                    query_values = critic.score([critic_query(env, observation)])[0]
                action = int(np.argmax(np.nan_to_num(query_values, nan=-1.0)))
        before, before_actions = observation, info["admissible"]
        observation, reward, terminated, truncated, info = env.step(info["admissible"][action])
        if steps is not None:
            steps.append(Step(before, action, reward, terminated, observation,
                              len(before_actions), terminated or truncated))
        if terminated or truncated:
            observation, info = env.reset()
    if critic is None:
        return list(samples.values()), None
    return list(samples.values()), [values[o] for o in samples]


def collect_demos(env: TextEnv, path: str | Path, count: int,
                  steps: list[Step] | None = None) -> list[Sample]:
    """Observations along demonstration transcripts (their steps into ``steps``).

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
        for position, action in enumerate(actions, start=1):
            if observation not in samples:
                samples[observation] = Sample(critic_query(env, observation), env.admissible_ids)
            if action not in info["admissible"]:
                raise DemonstrationError(f"{path}:{number}: {action!r} is not admissible there")
            before, index = observation, info["admissible"].index(action)
            n_actions = len(info["admissible"])
            observation, reward, terminated, truncated, info = env.step(action)
            over = terminated or truncated or position == len(actions)
            if steps is not None:
                steps.append(Step(before, index, reward, terminated, observation, n_actions,
                                  over))
            if over:
                break
        if len(samples) >= count:
            break
    return list(samples.values())[:count]


def critic_consistency(steps: Sequence[Step], values: Mapping[str, np.ndarray],
                       gamma: float) -> float:
    """The critic's own Bellman residual: the mean over the steps whose values are known of
    |f(o, a) - (r + gamma (1 - terminated) max_a' f(o', a'))|. NaN when none is known.

    Values that are expected discounted returns satisfy Bellman's equation along any
    trajectory, whatever the policy: the planner with noise sigma has a residual of about
    sigma, a critic whose values rank actions within a state but are not returns (the best
    action of every state worth 0.95) far more. Values are kept per observation text, and a
    text can stand for states that differ in what it does not show, so even the exact
    planner's residual is not quite 0 (about 0.01 on Prepare Food).
    """
    residuals = []
    for step in steps:
        f = values.get(step.observation)
        if f is None or len(f) != step.n_actions or not np.isfinite(f[step.action]):
            continue
        if step.terminated:
            bootstrap = 0.0
        else:
            following = values.get(step.next_observation)
            if following is None or not np.isfinite(following).any():
                continue
            bootstrap = float(np.nanmax(following))
        residuals.append(abs(float(f[step.action]) - (step.reward + gamma * bootstrap)))
    return float(np.mean(residuals)) if residuals else float("nan")


def collection_agreement(steps: Sequence[Step], values: Mapping[str, np.ndarray],
                         gamma: float) -> ReturnAgreement:
    """The critic's agreement with the returns of the collecting agent's own episodes: each
    step's f of the action taken beside the discounted return that followed it."""
    agreement = ReturnAgreement(gamma)
    for step in steps:
        f = values.get(step.observation)
        known = f is not None and len(f) == step.n_actions
        agreement.add_step(float(f[step.action]) if known else math.nan, step.reward,
                           step.episode_over)
    return agreement


def ranked_share(values: Iterable[np.ndarray]) -> float:
    """The share of the observations (the answers to each) with two or more answered actions
    whose answers are not all equal: how often the critic ranks anything at all. NaN where no
    observation has two.

    A critic that ranks nothing (``constant:C``) can still look like returns to the Bellman
    residual: a constant c is off by only (1 - gamma) c along an episode.
    """
    ranked = counted = 0
    for answers in values:
        known = answers[np.isfinite(answers)]
        if len(known) < 2:
            continue
        counted += 1
        ranked += bool(known.max() > known.min())
    return ranked / counted if counted else float("nan")


def consistency_trust(residual: float, tolerance: float) -> float:
    """How far a critic with Bellman residual ``residual`` is trusted: exp(-(e / tolerance)^2),
    1 where no residual was measured."""
    return math.exp(-((residual / tolerance) ** 2)) if math.isfinite(residual) else 1.0


def mean_value(learner, buffer: InitBuffer, chunk: int = 256) -> float:
    """The learner's mean Q over D_init's pairs (before VIS: where TD would start from
    without a critic, the prior that ``vis_trust`` shrinks towards)."""
    values = []
    for start in range(0, len(buffer), chunk):
        values += learner.q_values(buffer.obs[start:start + chunk],
                                   buffer.actions[start:start + chunk])
    return float(np.mean(np.concatenate(values)))


def fitted_values(learner, tokenizer, admissible: Mapping[str, np.ndarray],
                  chunk: int = 256) -> dict[str, np.ndarray]:
    """The learner's Q of every admissible action of each observation (``admissible``: its
    action id triples), in the order of the ids: what VIS fitted, for ``critic_consistency``."""
    names, values = list(admissible), []
    for start in range(0, len(names), chunk):
        part = names[start:start + chunk]
        values += learner.q_values([tokenizer.encode(o) for o in part],
                                   [admissible[o] for o in part])
    return dict(zip(names, values, strict=True))


def init_buffer(tokenizer, samples: list[Sample], values: list[np.ndarray],
                buffer: InitBuffer | None = None) -> InitBuffer:
    """D_init = {(o, a, f)}: the answered admissible actions of every collected observation
    (added to ``buffer`` when given)."""
    buffer = InitBuffer() if buffer is None else buffer
    for sample, f in zip(samples, values, strict=True):
        buffer.add(tokenizer.encode(sample.query.observation), sample.admissible_ids, f)
    if not len(buffer):
        raise RuntimeError("VIS: the critic answered none of the pre-training queries")
    return buffer


@dataclass(frozen=True)
class StopRule:
    """When VIS has learned: the Eq. 3 loss on a held-out slice of D_init (every
    ``round(1 / holdout)``-th observation, never sampled for an update) has not fallen below
    its best by more than the share ``min_improvement`` for ``patience`` updates; it is
    measured every ``check_every`` updates. (A plateau's noise keeps setting new bests by a
    hair, so without a minimum a strict rule seldom stops.)"""

    patience: int
    holdout: float = 0.1
    check_every: int = 25
    min_improvement: float = 0.0

    def improves(self, loss: float, best: float) -> bool:
        return loss < best * (1.0 - self.min_improvement)

    def split(self, n_observations: int) -> tuple[np.ndarray, np.ndarray]:
        """(rows to train on, held-out rows) of a D_init of ``n_observations``."""
        every = max(2, round(1 / self.holdout))
        rows = np.arange(n_observations)
        held = rows % every == every - 1
        return rows[~held], rows[held]


def pretrain(
    learner,
    buffer: InitBuffer,
    updates: int,
    batch_observations: int,
    rng: np.random.Generator,
    on_update: Callable[[int, float], None] | None = None,
    stop: StopRule | None = None,
    averaging: float = 0.0,
) -> dict[str, float]:
    """Eq. 3 over D_init, ``updates`` updates or, with ``stop``, until the held-out loss
    stops falling; returns the loss before and after pre-training and the updates run.
    ``averaging``: tau of the learner's average of the weights over the updates (it goes on
    across calls, until ``learner.finish_pretraining()``)."""
    first = last = float("nan")
    train_rows, held = (None, None) if stop is None else stop.split(len(buffer))
    if held is not None and (not len(held) or not len(train_rows)):
        train_rows, held = None, None  # too small to hold any out
    held_batch = None if held is None else buffer.batch(held)
    best, best_at, run = math.inf, 0, 0
    for update in range(updates):
        if held_batch is not None and update % stop.check_every == 0:
            loss = learner.init_loss(held_batch)
            if stop.improves(loss, best):
                best, best_at = loss, update
            elif update - best_at >= stop.patience:
                break
        if train_rows is None:
            sample = buffer.sample(batch_observations, rng)
        else:
            size = min(batch_observations, len(train_rows))
            sample = buffer.batch(rng.choice(train_rows, size=size, replace=False))
        loss = learner.pretrain_step(sample, averaging)["vis_loss"]
        first = loss if update == 0 else first
        last = loss
        run += 1
        if on_update is not None:
            on_update(update, loss)
    learner.sync_target()
    return {
        "vis_pairs": float(buffer.n_pairs),
        "vis_loss_first": first,
        "vis_loss_last": last,
        "vis_observations": float(len(buffer)),
        "vis_updates_run": float(run),
    }
