"""Helpers of the agent tests: small synthetic observations, actions and transitions."""

from __future__ import annotations

import numpy as np

VOCAB = 40
N_TEMPLATES = 5
N_OBJECTS = 9
ARITY = [1, 2, 0, 1, 2]  # e.g. walk to OBJ, put OBJ on OBJ, stand up, grab OBJ, put OBJ in OBJ


def random_obs(rng: np.random.Generator, lo: int = 3, hi: int = 12) -> np.ndarray:
    return rng.integers(2, VOCAB, size=int(rng.integers(lo, hi + 1)))


def random_admissible(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """n actions with valid ids for ARITY (unused slots 0)."""
    n = int(rng.integers(1, 7)) if n is None else n
    u = rng.integers(0, N_TEMPLATES, size=n)
    k = np.array(ARITY)[u]
    x = np.where(k >= 1, rng.integers(1, N_OBJECTS, size=n), 0)
    y = np.where(k >= 2, rng.integers(1, N_OBJECTS, size=n), 0)
    return np.stack([u, x, y], 1)


def random_transition(
    rng: np.random.Generator, f: float | None = None, reward: float | None = None
):
    from vias.agent import Transition

    adm = random_admissible(rng)
    return Transition(
        obs=random_obs(rng),
        action=tuple(int(v) for v in adm[0]),
        reward=float(rng.random() < 0.2) if reward is None else reward,
        next_obs=random_obs(rng),
        terminated=bool(rng.random() < 0.2),
        next_admissible=random_admissible(rng),
        f=(float(rng.random()) if rng.random() < 0.5 else float("nan")) if f is None else f,
        admissible=adm,
    )
