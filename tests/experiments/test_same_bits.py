"""benchmarks/same_bits.py: where two checkpoints first differ."""

from __future__ import annotations

import math

import numpy as np
import torch
from experiments_testlib import load_benchmark


def _checkpoint(weight: torch.Tensor, **changes):
    state = {"learner": {"online": {"w": weight, "b": torch.tensor([math.nan, 1.0])}},
             "replay": {"priorities": np.array([0.5, math.nan])},
             "rows": [{"step": 0, "loss": math.nan, "cpu_seconds": 1.0}],
             "cpu_seconds": {"td_updates": 3.0}, "critic_seconds": 1.0,
             "config": {"out": "/a", "seed": 0}}
    state.update(changes)
    return state


def test_equal_checkpoints_differ_nowhere_but_in_clocks_and_folders():
    module = load_benchmark("same_bits")
    a = _checkpoint(torch.arange(4.0))
    b = _checkpoint(torch.arange(4.0), cpu_seconds={"td_updates": 9.0}, critic_seconds=2.0,
                    rows=[{"step": 0, "loss": math.nan, "cpu_seconds": 2.0}],
                    config={"out": "/b", "seed": 0})
    assert module.first_difference(a, b) is None


def test_the_first_difference_is_named_down_to_its_key():
    module = load_benchmark("same_bits")
    a = _checkpoint(torch.arange(4.0))
    last_bit = torch.arange(4.0)
    last_bit[3] = torch.nextafter(last_bit[3], torch.tensor(9.0))
    assert module.first_difference(a, _checkpoint(last_bit)) == (
        "checkpoint['learner']['online']['w']: tensors differ")
    assert "['replay']['priorities']" in module.first_difference(
        a, _checkpoint(torch.arange(4.0), replay={"priorities": np.array([0.5, 0.7])}))
    assert module.first_difference(
        a, _checkpoint(torch.arange(4.0), config={"out": "/a", "seed": 1})) == (
        "checkpoint['config']['seed']: 0 against 1")
    assert "1 against 2 items" in module.first_difference(
        a, _checkpoint(torch.arange(4.0), rows=[{"step": 0}, {"step": 1}]))
