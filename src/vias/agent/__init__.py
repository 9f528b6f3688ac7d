"""Template-DQN agent core: tokenizer, network, action selection, replay buffers, learner.

No environment dependency: observations are text, actions are (template, arg0, arg1) id
triples, admissible actions an int array [N, 3], and ``template_arity`` says how many object
slots each template uses (0, 1 or 2; object id 0 = no object).
"""

from vias.agent.config import AgentConfig
from vias.agent.learner import TDQNLearner
from vias.agent.network import Heads, TDQNNetwork, action_values, head_values
from vias.agent.policy import Policy, linear_schedule, score_actions
from vias.agent.replay import (
    Batch,
    PrioritizedReplay,
    ReplayBuffer,
    RewardSplitReplay,
    SumTree,
    Transition,
    UniformReplay,
    collate,
)
from vias.agent.runtime import torch_setup
from vias.agent.tokenizer import Tokenizer


def make_replay(config: AgentConfig) -> ReplayBuffer:
    """The replay buffer that ``config.replay`` names, sized and parameterised by the config."""
    if config.replay == "prioritized":
        return PrioritizedReplay(
            config.buffer_size,
            alpha=config.per_alpha,
            beta_start=config.per_beta_start,
            beta_steps=config.per_beta_steps,
            eps=config.per_eps,
        )
    if config.replay == "reward_split":
        return RewardSplitReplay(config.buffer_size, positive_fraction=config.positive_fraction)
    return UniformReplay(config.buffer_size)


def make_policy(config: AgentConfig, seed: int | None = None, greedy: bool = False) -> Policy:
    """The training policy of the config (or the greedy evaluation policy)."""
    if greedy:
        return Policy("greedy", seed=seed)
    return Policy(config.policy, config.temperature, config.epsilon_start, seed=seed)


__all__ = [
    "AgentConfig",
    "Batch",
    "Heads",
    "Policy",
    "PrioritizedReplay",
    "ReplayBuffer",
    "RewardSplitReplay",
    "SumTree",
    "TDQNLearner",
    "TDQNNetwork",
    "Tokenizer",
    "Transition",
    "UniformReplay",
    "action_values",
    "collate",
    "head_values",
    "linear_schedule",
    "make_policy",
    "make_replay",
    "score_actions",
    "torch_setup",
]
