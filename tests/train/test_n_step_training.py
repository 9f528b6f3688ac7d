"""A run with multi-step TD targets (``n_step``): every step reaches the replay buffer once,
folded with the steps after it in its own episode."""

import math

import numpy as np

from vias.train.loop import Trainer


def test_every_step_is_stored_once_folded_with_the_next_steps_of_its_episode(tmp_path, tiny):
    # RS: the critic's rating shapes every step's reward, so the sums are not all 0
    config = tiny(method="tdqn-rs", critic="oracle:0.1", steps=240)
    config.agent.n_step = 3
    trainer = Trainer(config, tmp_path / "run", quiet=True)
    pushed, ends = [], []
    push = trainer.n_step.push

    def recording(step, episode_over):
        pushed.append(step)
        ends.append(episode_over)
        return push(step, episode_over)

    trainer.n_step.push = recording
    trainer.run()

    stored = trainer.replay.storage.gather(np.arange(len(trainer.replay)))
    assert len(pushed) == config.steps and sum(ends) == trainer.episodes >= 2
    assert len(stored) + len(trainer.n_step.pending) == config.steps
    assert {t.bootstrap_steps for t in stored} == {1, 2, 3}
    assert any(t.reward != 0 for t in stored)
    gamma = config.agent.gamma
    for i, t in enumerate(stored):  # the replay keeps the order of the steps
        k = t.bootstrap_steps
        window = pushed[i:i + k]
        assert np.array_equal(t.obs, pushed[i].obs) and t.action == pushed[i].action
        assert np.array_equal(t.next_obs, window[-1].next_obs)
        assert math.isclose(t.reward, sum(gamma ** j * s.reward for j, s in enumerate(window)),
                            rel_tol=1e-9, abs_tol=1e-12)
        assert not any(ends[i:i + k - 1])  # never across an episode's end
        assert k == 3 or ends[i + k - 1]  # cut short only by one
