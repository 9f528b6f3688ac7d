"""Fixtures of the agent tests."""

from __future__ import annotations

import pytest

from vias.agent import torch_setup


@pytest.fixture(autouse=True, scope="session")
def _one_thread():
    torch_setup(1)
