"""Checkpoints that survive a crash: written to a temporary file, then renamed into place.

A rename within one folder is atomic, so a run killed while saving leaves the previous
checkpoint intact; ``latest`` always names a complete file.
"""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

CHECKPOINT_NAME = "checkpoint.pt"


def save_atomic(payload: dict[str, Any], path: Path) -> None:
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(temporary, "wb") as handle:
        torch.save(payload, handle)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)


def load(path: Path) -> dict[str, Any]:
    return torch.load(path, map_location="cpu", weights_only=False)


def write_text_atomic(path: Path, text: str) -> None:
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    temporary.write_text(text, encoding="utf-8")
    os.replace(temporary, path)


def capture_rng(generators: dict[str, np.random.Generator]) -> dict[str, Any]:
    """The state of every random generator a run draws from."""
    return {
        "python": random.getstate(),
        "numpy_global": np.random.get_state(),
        "torch": torch.get_rng_state(),
        "generators": {name: g.bit_generator.state for name, g in generators.items()},
    }


def restore_rng(saved: dict[str, Any], generators: dict[str, np.random.Generator]) -> None:
    random.setstate(saved["python"])
    np.random.set_state(saved["numpy_global"])
    torch.set_rng_state(saved["torch"])
    for name, generator in generators.items():
        generator.bit_generator.state = saved["generators"][name]
