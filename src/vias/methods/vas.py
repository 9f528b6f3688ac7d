"""Value adaptive shaping (Section 4.2): when to ask the critic, and how much to trust it.

Eq. 4, Q <- Q + alpha*TD + beta*(f - Q), is the gradient step of the loss
TD-loss + lambda * (f - Q)^2 with lambda = beta / alpha; the learner adds that term on the
transitions whose f is known.
"""

from __future__ import annotations

import math

import torch

BETA_SCHEDULES = ("constant", "adaptive")


def query_interval(optimal_length: int, every: int | None = None, fraction: float = 0.5) -> int:
    """Environment steps between two critic queries.

    The paper asks every 3-5 steps when the optimal plan takes 8; by default vias asks
    every ``round(fraction * optimal_length)`` steps (8 -> 4), at least every step.
    """
    if every is not None:
        return max(1, every)
    return max(1, round(fraction * optimal_length))


def should_query(episode_step: int, interval: int) -> bool:
    return episode_step % interval == 0


def shaping_weights(
    f: torch.Tensor, target: torch.Tensor, lam: float, schedule: str, tolerance: float
) -> torch.Tensor:
    """Per-transition weight of the (f - Q)^2 term; zero where f is unknown (NaN).

    ``constant``: lambda everywhere f is known.
    ``adaptive``: lambda * exp(-|f - y| / tolerance), where y is the TD target
    r + gamma * max Q_target(o', a'), what the agent has learned from rewards so far:
    the critic keeps its full weight where it agrees with the agent's own bootstrapped
    return and fades where the two disagree (an overconfident or wrong critic).
    """
    known = ~torch.isnan(f)
    if schedule == "constant":
        weights = torch.full_like(f, lam)
    elif schedule == "adaptive":
        gap = (torch.nan_to_num(f) - target.detach()).abs()
        weights = lam * torch.exp(-gap / tolerance)
    else:
        raise ValueError(f"unknown beta schedule {schedule!r}: use one of {BETA_SCHEDULES}")
    return torch.where(known, weights, torch.zeros_like(weights))


def lambda_from_beta(beta: float, alpha: float) -> float:
    """Eq. 4 as a loss: lambda = beta / alpha."""
    if alpha <= 0 or not math.isfinite(beta / alpha):
        raise ValueError("alpha must be positive and beta finite")
    return beta / alpha
