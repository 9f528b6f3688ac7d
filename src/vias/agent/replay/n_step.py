"""Multi-step transitions: N one-step transitions of an episode folded into one.

    (o_t, a_t, r_t + gamma r_(t+1) + ... + gamma^(k-1) r_(t+k-1), o_(t+k), k)

with k = N, or fewer where the episode ends first (a terminal o' is never bootstrapped; a
truncated episode's last o' still is, after the k steps that remain). The TD target is then
y = R + gamma^k (1 - terminated) max_a' Q_target(o_(t+k), a'). The first step's critic values
(f of (o_t, a_t) and of o_t's admissible actions) stay with it: they are about o_t.
"""

from __future__ import annotations

from collections import deque
from typing import Any

from vias.agent.replay.base import Transition


class NStepFolder:
    """Turns a stream of one-step transitions into N-step ones, episode by episode."""

    def __init__(self, n: int, gamma: float):
        if n < 1:
            raise ValueError(f"n_step must be >= 1, got {n}")
        self.n = n
        self.gamma = gamma
        self.pending: deque[Transition] = deque()

    def push(self, transition: Transition, episode_over: bool) -> list[Transition]:
        """Add the episode's next one-step transition; return the N-step transitions now
        complete: the oldest one once N are waiting, every waiting one at the episode's end."""
        if self.n == 1:  # the one-step transition itself, unchanged
            return [transition]
        self.pending.append(transition)
        ready = []
        if len(self.pending) == self.n:
            ready.append(self._fold(list(self.pending)))
            self.pending.popleft()
        if episode_over:
            while self.pending:
                ready.append(self._fold(list(self.pending)))
                self.pending.popleft()
        return ready

    def _fold(self, steps: list[Transition]) -> Transition:
        first, last = steps[0], steps[-1]
        reward = 0.0
        for k, step in enumerate(steps):
            reward += self.gamma ** k * step.reward
        return Transition(
            obs=first.obs,
            action=first.action,
            reward=reward,
            next_obs=last.next_obs,
            terminated=last.terminated,
            next_admissible=last.next_admissible,
            f=first.f,
            admissible=first.admissible,
            f_admissible=first.f_admissible,
            bootstrap_steps=len(steps),
        )

    def state_dict(self) -> dict[str, Any]:
        return {"pending": [t.to_dict() for t in self.pending]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.pending = deque(Transition.from_dict(dict(d)) for d in state["pending"])
