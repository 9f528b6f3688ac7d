"""benchmarks/same_bits.py: where two checkpoints first differ."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import torch

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def _load():
    sys.path.insert(0, str(BENCHMARKS))  # it imports grid_speed, as a script beside it does
    try:
        spec = importlib.util.spec_from_file_location("same_bits", BENCHMARKS / "same_bits.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    finally:
        sys.path.remove(str(BENCHMARKS))


def _checkpoint(weight: torch.Tensor, **changes):
    state = {"learner": {"online": {"w": weight, "b": torch.tensor([math.nan, 1.0])}},
             "replay": {"priorities": np.array([0.5, math.nan])},
             "rows": [{"step": 0, "loss": math.nan, "cpu_seconds": 1.0}],
             "cpu_seconds": {"td_updates": 3.0}, "critic_seconds": 1.0,
             "config": {"out": "/a", "seed": 0}}
    state.update(changes)
    return state


def test_equal_checkpoints_differ_nowhere_but_in_clocks_and_folders():
    module = _load()
    a = _checkpoint(torch.arange(4.0))
    b = _checkpoint(torch.arange(4.0), cpu_seconds={"td_updates": 9.0}, critic_seconds=2.0,
                    rows=[{"step": 0, "loss": math.nan, "cpu_seconds": 2.0}],
                    config={"out": "/b", "seed": 0})
    assert module.first_difference(a, b) is None


def test_the_first_difference_is_named_down_to_its_key():
    module = _load()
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
