"""How much the critic's values still weigh where the agent has its own evidence.

Two kinds of evidence: the agent's visits of each pair (below) and the agreement of the
critic's ranking with the returns the agent observes (``ReturnAgreement``, at the end).

The critic's answer about (o, a) counts as ``n0`` visits of (o, a) (a pseudo-count prior);
once the agent has taken a in o itself n(o, a) times, the critic's terms on that pair (VAS,
and Eq. 3 on D_init during training) weigh

    w(o, a) = n0 / (n0 + n(o, a))

so that, in the tabular limit, Q(o, a) is the posterior mean (n0 f + sum of the TD targets)
/ (n0 + n): the critic decides where the agent has not been, its returns where it has. Pairs
the agent never tries keep the critic's full weight; an imperfect critic is overruled exactly
where TD has the reward to correct it (Wu 2024, LLM-guided Q-learning: the heuristic term
only biases exploration once the data is there).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from vias.critics.evaluation import spearman


def _keys(tokens: torch.Tensor, lengths: torch.Tensor) -> list[bytes]:
    """The identity of each padded row: its tokens' bytes (as the tokenizer's int64 arrays)."""
    array = tokens.cpu().numpy().astype(np.int64, copy=False)
    return [array[row, :length].tobytes() for row, length in enumerate(lengths.tolist())]


class VisitCounts:
    """n(o, a): how often the agent took action a in observation o during training."""

    def __init__(self) -> None:
        self.counts: dict[tuple[bytes, tuple[int, int, int]], int] = {}

    def add(self, obs_tokens: np.ndarray, action: tuple[int, int, int]) -> None:
        key = (np.asarray(obs_tokens, dtype=np.int64).tobytes(), tuple(int(v) for v in action))
        self.counts[key] = self.counts.get(key, 0) + 1

    def __len__(self) -> int:
        return len(self.counts)

    def visits(self, obs_keys: list[bytes], obs_index: torch.Tensor,
               actions: torch.Tensor) -> np.ndarray:
        """n(o, a) of each (obs_keys[obs_index[i]], actions[i])."""
        rows = obs_index.tolist()
        triples = actions.tolist()
        get = self.counts.get
        return np.array([get((obs_keys[r], tuple(a)), 0) for r, a in zip(rows, triples,
                                                                          strict=True)],
                        dtype=np.float32)

    def state_dict(self) -> dict[str, Any]:
        keys = list(self.counts)
        return {"obs": [k[0] for k in keys], "actions": [k[1] for k in keys],
                "counts": [self.counts[k] for k in keys]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.counts = {(obs, tuple(action)): int(count) for obs, action, count
                       in zip(state["obs"], state["actions"], state["counts"], strict=True)}


def prior_weights(visits: np.ndarray, prior_visits: float) -> torch.Tensor:
    """w = n0 / (n0 + n) per pair."""
    return torch.from_numpy(prior_visits / (prior_visits + visits))


def batch_critic_weights(counts: VisitCounts, batch, prior_visits: float
                         ) -> tuple[torch.Tensor, torch.Tensor]:
    """The critic's weight on each admissible action of each replayed o ([K], for VAS on
    every answered action) and on each taken action ([B], for VAS on the taken one)."""
    keys = _keys(batch.obs_tokens, batch.obs_lengths)
    admissible = counts.visits(keys, batch.obs_index[batch.adm_row], batch.adm_actions)
    taken = counts.visits(keys, batch.obs_index, batch.actions)
    return prior_weights(admissible, prior_visits), prior_weights(taken, prior_visits)


def init_critic_weights(counts: VisitCounts, init, prior_visits: float) -> torch.Tensor:
    """The weight of Eq. 3 on each D_init pair of a sample [M]."""
    keys = _keys(init.obs_tokens, init.obs_lengths)
    return prior_weights(counts.visits(keys, init.obs_index, init.actions), prior_visits)


# -- the critic's agreement with the returns the agent observes ------------------------------
def discounted_returns(rewards: Sequence[float], gamma: float) -> np.ndarray:
    """G_t = r_t + gamma G_(t+1) along one episode (0 after its last step)."""
    returns = np.zeros(len(rewards))
    following = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        following = rewards[t] + gamma * following
        returns[t] = following
    return returns


def rank_correlation(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rho of paired samples; NaN when either side is constant or < 3 pairs."""
    if len(x) < 3:
        return float("nan")
    return spearman(np.asarray(x, dtype=float), np.asarray(y, dtype=float))


def agreement_weight(rho: float, tolerance: float) -> float:
    """The critic's weight from its rank agreement with the returns: 1 while rho >= 0 (its
    ranking helps, or says nothing that the returns contradict: its level still shapes
    the values), falling linearly to 0 at rho = -tolerance; 1 without evidence (NaN)."""
    if not math.isfinite(rho):
        return 1.0
    return float(min(1.0, max(0.0, 1.0 + rho / tolerance)))


class ReturnAgreement:
    """Pairs (f(o, a), G) of the steps whose taken action the critic valued, G the discounted
    return that followed in the agent's own episode: whether the critic's ranking of what
    the agent did agrees with what it got. Steps enter when their episode ends."""

    def __init__(self, gamma: float) -> None:
        self.gamma = gamma
        self.values: list[float] = []
        self.returns: list[float] = []
        self.episode: list[tuple[float, float]] = []  # (f or NaN, reward) of the open episode

    def add_step(self, f: float, reward: float, episode_over: bool) -> None:
        self.episode.append((f, reward))
        if episode_over:
            values = np.array([value for value, _ in self.episode])
            returns = discounted_returns([reward for _, reward in self.episode], self.gamma)
            known = np.isfinite(values)
            self.values += values[known].tolist()
            self.returns += returns[known].tolist()
            self.episode = []

    def __len__(self) -> int:
        return len(self.values)

    def correlation(self) -> float:
        return rank_correlation(self.values, self.returns)

    def weight(self, tolerance: float) -> float:
        return agreement_weight(self.correlation(), tolerance)

    def state_dict(self) -> dict[str, Any]:
        return {"values": list(self.values), "returns": list(self.returns),
                "episode": list(self.episode)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.values = list(state["values"])
        self.returns = list(state["returns"])
        self.episode = [tuple(pair) for pair in state["episode"]]
