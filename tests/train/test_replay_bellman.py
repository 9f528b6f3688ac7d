"""What the training loop stores is what happened: transitions from the replay buffer of a
real run, checked against the planner.

For every stored (o, a, r, o', admissible(o'), terminated, f) the true states s and s' are
recorded while the run plays. The stored action decoded in s, the stored next actions decoded
in s', and the reward must satisfy Q*(s, a) = r + gamma (1 - terminated) max_a' Q*(s', a')
(exact up to rounding); o' must be the text of s', and f (oracle:0) must be Q*(s, a). A
transition stored with the wrong state, action or next actions breaks one of these.
"""

from __future__ import annotations

import numpy as np
import pytest

from vias.home.planner import q_star
from vias.train.loop import Trainer

GAMMA = 0.9


def _record_steps(env):
    """Wrap env.step so that each call records the states and action id maps around it."""
    log = []
    step = env.step

    def ids_to_actions():
        return {tuple(int(v) for v in ids): a
                for a, ids in zip(env.admissible, env.admissible_ids, strict=True)}

    def recording_step(action):
        before = (env.instance, env.state, ids_to_actions())
        out = step(action)
        log.append((*before, env.state, ids_to_actions(), out[0]))
        return out

    env.step = recording_step
    return log


@pytest.mark.parametrize("task", ["setup-table", "prepare-food", "turn-on-tv"])
def test_stored_transitions_satisfy_bellman_with_the_planner(tmp_path, tiny, task):
    config = tiny(task=task, method="tdqn-vas", critic="oracle", steps=300, eval_episodes=1)
    config.shaping.query_every = 2  # f known on half the transitions, unknown on the rest
    trainer = Trainer(config, tmp_path / task, quiet=True)
    log = _record_steps(trainer.env)
    trainer.run()
    stored = trainer.replay.storage.items
    assert len(stored) == len(log) == 300
    checked_f = 0
    for t, (instance, state, actions, next_state, next_actions, next_text) in zip(
        stored, log, strict=True
    ):
        action = actions[t.action]  # KeyError: the stored action was not admissible in s
        assert instance.world.apply(state, action) == next_state
        assert np.array_equal(t.next_obs, trainer.tokenizer.encode(next_text))
        next_ids = [tuple(int(v) for v in ids) for ids in t.next_admissible]
        assert sorted(next_ids) == sorted(next_actions)
        success = instance.satisfied(next_state)
        assert t.terminated == success and t.reward == float(success)
        (q_sa,) = q_star(instance, state, [action], GAMMA)
        best_next = (
            max(q_star(instance, next_state, [next_actions[i] for i in next_ids], GAMMA))
            if next_ids else 0.0
        )
        assert abs(q_sa - (t.reward + GAMMA * (1.0 - t.terminated) * best_next)) <= 1e-12
        if not np.isnan(t.f):
            checked_f += 1
            assert t.f == pytest.approx(q_sa, abs=1e-12)
            admissible = [actions[tuple(int(v) for v in ids)] for ids in t.admissible]
            np.testing.assert_allclose(
                t.f_admissible, q_star(instance, state, admissible, GAMMA), atol=1e-12
            )
    assert checked_f > 50
