"""Value adaptive shaping (Section 4.2): when to ask the critic during training.

Eq. 4, Q <- Q + alpha*TD + beta*(f - Q), is the gradient step of the loss
TD-loss + lambda * (f - Q)^2 with lambda = beta / alpha: the learner adds that term, with
its weight schedule, on the transitions whose f is known (``vias.agent.losses``).
"""

from __future__ import annotations


def query_interval(optimal_length: int, every: int | None = None, fraction: float = 0.5) -> int:
    """Environment steps between two critic queries within an episode.

    The paper asks every 3-5 steps when the optimal plan takes 8; by default vias asks
    every ``round(fraction * optimal_length)`` steps (8 -> 4), at least every step.
    """
    if every is not None:
        return max(1, every)
    return max(1, round(fraction * optimal_length))
