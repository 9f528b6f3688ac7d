"""Process-level torch settings for running the agent on a CPU."""

from __future__ import annotations

import torch


def torch_setup(num_threads: int = 1) -> None:
    """Use ``num_threads`` torch intra-op threads (default 1); call early in a process that trains.

    The agent's matrices are small: more threads than cores (several runs per machine, each
    with torch's default of one thread per core) make it many times slower, not faster.
    """
    if num_threads < 1:
        raise ValueError(f"num_threads must be >= 1, got {num_threads}")
    if torch.get_num_threads() != num_threads:
        torch.set_num_threads(num_threads)
