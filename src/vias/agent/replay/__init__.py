"""Replay buffers: prioritized (default), uniform, and TDQN's reward split.

All share one interface (``ReplayBuffer``): add, sample(batch_size, rng) -> Batch,
update_priorities, len, state_dict / load_state_dict (plain data: lists, dicts, numpy).
"""

from vias.agent.replay.base import Batch, ReplayBuffer, Transition, collate
from vias.agent.replay.prioritized import PrioritizedReplay
from vias.agent.replay.reward_split import RewardSplitReplay
from vias.agent.replay.sumtree import SumTree
from vias.agent.replay.uniform import UniformReplay

__all__ = [
    "Batch",
    "PrioritizedReplay",
    "ReplayBuffer",
    "RewardSplitReplay",
    "SumTree",
    "Transition",
    "UniformReplay",
    "collate",
]
