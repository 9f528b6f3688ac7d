"""Where a run's CPU time goes: CPU seconds of this process per phase.

A phase entered inside another pauses the outer one (the critic asked while collecting VIS
observations counts as critic, not as collection), so the phases add up to the time spent in
any of them. Time is ``time.process_time()``: the CPU of this process, so a critic served by
another process (a llama.cpp or OpenAI-compatible server) shows only its client's share.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

PHASES = (
    "vis_collection",  # VIS: playing the collecting agent, building D_init
    "vis_updates",  # VIS: the Eq. 3 updates
    "acting",  # the behaviour policy's forward pass and choice
    "environment",  # environment steps and storing transitions
    "td_updates",  # sampling the replay and the TDQN (+ VAS, + D_init) updates
    "evaluation",  # the greedy evaluation episodes
    "critic",  # answering critic queries (cache included)
    "checkpoints",  # writing checkpoints
)


class PhaseTimer:
    """Accumulates CPU seconds per phase; ``with timer.phase("acting"): ...``."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = dict.fromkeys(PHASES, 0.0)
        self._open: list[str] = []
        self._since = 0.0

    @contextmanager
    def phase(self, name: str) -> Iterator[None]:
        if name not in self.seconds:
            raise ValueError(f"unknown phase {name!r}; known: {', '.join(PHASES)}")
        self._switch()
        self._open.append(name)
        try:
            yield
        finally:
            self._switch()
            self._open.pop()

    @property
    def current(self) -> str | None:
        """The phase being timed now (the innermost), None outside every phase."""
        return self._open[-1] if self._open else None

    def _switch(self) -> None:
        now = time.process_time()
        if self._open:
            self.seconds[self._open[-1]] += now - self._since
        self._since = now

    def load(self, seconds: dict[str, float]) -> None:
        """Continue from the totals of a checkpoint."""
        for name, value in seconds.items():
            if name in self.seconds:
                self.seconds[name] = float(value)


class TimedCritic:
    """A critic whose answers count as the ``critic`` phase; everything else is the critic's."""

    def __init__(self, critic: Any, timer: PhaseTimer):
        self._critic, self._timer = critic, timer

    def score(self, queries):
        with self._timer.phase("critic"):
            return self._critic.score(queries)

    def rate(self, query, action):
        with self._timer.phase("critic"):
            return self._critic.rate(query, action)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._critic, name)
