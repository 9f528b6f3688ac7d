"""A limit on what a run may ask of its critic: a number of queries, or a cost.

Only queries that reach the critic count (cache hits are free). Once the budget is spent, the
cache still answers what it holds and every other query is left unasked: its values are
unknown (NaN), as for a step where the critic is not asked, and the run goes on. The state
(what was spent, how many were left unasked) is saved with the run's checkpoints, so a
resumed run goes on with what is left rather than a fresh budget.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

__all__ = ["QueryBudget"]


@dataclass
class QueryBudget:
    """``queries``: the most queries the critic may be asked; ``cost``: the most it may cost
    (in the currency of its prices). None: no limit of that kind."""

    queries: int | None = None
    cost: float | None = None
    asked: int = 0  # queries sent to the critic
    cost_before: float = 0.0  # what the critic cost before this process (a resumed run)
    unasked: int = 0  # queries left unasked because the budget was spent
    reached: bool = False
    on_reached: Callable[[str], None] | None = field(default=None, repr=False, compare=False)

    @property
    def limited(self) -> bool:
        return self.queries is not None or self.cost is not None

    def allow(self, wanted: int, cost_now: float) -> int:
        """How many of ``wanted`` queries may be asked now (``cost_now``: what the critic has
        cost in this process)."""
        allowed = wanted
        if self.queries is not None:
            allowed = min(allowed, max(0, self.queries - self.asked))
        if self.cost is not None and self.cost_before + cost_now >= self.cost:
            allowed = 0
        self.asked += allowed
        self.unasked += wanted - allowed
        if allowed < wanted and not self.reached:
            self.reached = True
            if self.on_reached is not None:
                self.on_reached(self.describe_reached())
        return allowed

    def describe_reached(self) -> str:
        limits = []
        if self.queries is not None:
            limits.append(f"{self.queries} queries")
        if self.cost is not None:
            limits.append(f"a cost of {self.cost:g}")
        return (f"critic budget reached ({' / '.join(limits)}): from here on only the cache "
                "answers; other queries are left unasked (f unknown)")

    def queries_left(self) -> int | None:
        return None if self.queries is None else max(0, self.queries - self.asked)

    def cost_left(self, cost_now: float) -> float | None:
        return None if self.cost is None else max(0.0, self.cost - self.cost_before - cost_now)

    def state_dict(self, cost_now: float) -> dict[str, Any]:
        return {"asked": self.asked, "cost": self.cost_before + cost_now,
                "unasked": self.unasked, "reached": self.reached}

    def load_state_dict(self, state: dict[str, Any], cost_now: float = 0.0) -> None:
        """Continue from a saved state (``cost_now``: what this process's critic has already
        cost, which the saved cost replaces)."""
        self.asked = int(state["asked"])
        self.cost_before = float(state["cost"]) - cost_now
        self.unasked = int(state["unasked"])
        left = [x for x in (self.queries_left(), self.cost_left(cost_now)) if x is not None]
        self.reached = bool(state["reached"]) and any(x <= 0 for x in left)  # else: raised
