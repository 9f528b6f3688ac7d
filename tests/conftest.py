"""Shared test settings: one torch thread, and a critic cache of the test run's own."""

import os
import tempfile

import pytest
import torch

from vias.agent.config import AgentConfig
from vias.train.config import RunConfig, ShapingConfig

torch.set_num_threads(1)
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ["VIAS_CACHE_DIR"] = tempfile.mkdtemp(prefix="vias-test-cache-")


def tiny_config(**overrides) -> RunConfig:
    """A run small enough for a unit test: seconds, not minutes."""
    agent = AgentConfig(
        hidden_size=32,
        embedding_dim=16,
        batch_size=16,
        learning_starts=40,
        target_sync_every=50,
        buffer_size=2000,
        per_beta_steps=200,
    )
    shaping = ShapingConfig(vis_observations=30, vis_updates=20, vis_batch=8,
                            vis_round_observations=10)
    values = dict(
        task="setup-table",
        method="tdqn",
        critic="oracle",
        seed=0,
        steps=240,
        eval_every=80,
        eval_episodes=3,
        checkpoint_every=80,
        agent=agent,
        shaping=shaping,
    )
    values.update(overrides)
    return RunConfig(**values)


@pytest.fixture
def tiny():
    return tiny_config


def pytest_collection_modifyitems(items):
    """The minute-long tests first: under pytest-xdist (``-n auto --dist worksteal``) the
    other workers take the short ones meanwhile, and no core waits alone for a learning
    test at the end."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
