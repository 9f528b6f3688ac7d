"""Shared fixtures of the environment tests: small generated TextWorld tasks.

Tests that play TextWorld games skip, saying why, where the textworld package is not
installed (``pip install 'vias[textworld]'``; ``scripts/setup.sh`` installs it, so CI runs
them). Games are generated once per test run into the run's own cache
(``VIAS_CACHE_DIR``, set by the top-level conftest).
"""

import pytest
from tw_testlib import COIN, TEXTWORLD_MISSING


@pytest.fixture(scope="session")
def make_tw_env():
    """TextWorldEnv(task, split, ...) for the whole test run, closed at its end."""
    if TEXTWORLD_MISSING:
        pytest.skip("TextWorld is not installed: pip install 'vias[textworld]'")
    from vias.games.tw.env import TextWorldEnv

    made = []

    def make(task=COIN, split="train", **kwargs):
        env = TextWorldEnv(task, split, **kwargs)
        made.append(env)
        return env

    yield make
    for env in made:
        env.close()
