"""End to end on a toy chain task: replay + learner + policy learn the right values."""

from __future__ import annotations

import numpy as np
import pytest

from vias.agent import AgentConfig, Policy, TDQNLearner, Transition, make_replay

# 3 states; in state i the right action is template i (arity 0) -> state i+1, reward 1 at the
# end; the other actions (a wrong template, or "walk to" object i+1) end the episode with 0.
ARITY = [0, 0, 0, 1]
OBS = [np.array([2, 3 + i, 9]) for i in range(4)]  # state 3: terminal
ADM = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 1, 0], [3, 2, 0]])


def step(state: int, action: np.ndarray) -> tuple[int, float, bool]:
    if action[0] == state:
        return state + 1, float(state == 2), state == 2
    return 3, 0.0, True


@pytest.mark.parametrize("replay", ["prioritized", "uniform", "reward_split"])
def test_learns_optimal_values_on_chain(replay):
    cfg = AgentConfig(
        gamma=0.9,
        lr=3e-3,
        batch_size=32,
        embedding_dim=8,
        hidden_size=32,
        target_sync_every=25,
        replay=replay,
        buffer_size=500,
        per_beta_steps=300,
    )
    learner = TDQNLearner(cfg, vocab_size=12, n_templates=4, n_objects=4, template_arity=ARITY)
    buffer = make_replay(cfg)
    explore = Policy("epsilon_greedy", epsilon=1.0, seed=0)
    rng = np.random.default_rng(0)
    state = 0
    for t in range(600):
        (q,) = learner.q_values([OBS[state]], [ADM])
        a = ADM[explore.select(q)]
        nxt, r, done = step(state, a)
        buffer.add(Transition(OBS[state], tuple(a), r, OBS[nxt], done, ADM, admissible=ADM))
        state = 0 if done else nxt
        if t >= 50:
            batch = buffer.sample(cfg.batch_size, rng)
            buffer.update_priorities(batch.indices, learner.update(batch)["td_errors"])
    q_states = learner.q_values(OBS[:3], [ADM] * 3)
    for i, q in enumerate(q_states):
        assert int(np.argmax(q)) == i
        assert q[i] == pytest.approx(0.9 ** (2 - i), abs=0.15)
