"""Training episodes acted by the evaluation's greedy policy (``greedy_episode_every``)."""

import numpy as np

from vias.train.loop import Trainer


def acted_greedily(tmp_path, config) -> dict[int, list[bool]]:
    """For each training episode, whether each of its steps took the action that the
    evaluation's greedy policy (argmax of the averaged weights' Q) takes in that state."""
    trainer = Trainer(config, tmp_path / "run", quiet=True)
    steps: dict[int, list[bool]] = {}
    store = trainer._store_step

    def recording(env, chosen, tokens, admissible, *rest):
        q = trainer.learner.policy_q_values([tokens], [admissible])[0]
        steps.setdefault(trainer.episodes, []).append(chosen == int(np.argmax(q)))
        store(env, chosen, tokens, admissible, *rest)

    trainer._store_step = recording
    trainer.run()
    return steps


def test_every_third_episode_is_the_greedy_policy_and_the_others_explore(tmp_path, tiny):
    config = tiny(steps=400)
    config.agent.greedy_episode_every = 3
    steps = acted_greedily(tmp_path, config)
    greedy = [e for e in steps if e % 3 == 2]
    assert len(greedy) >= 2
    assert all(all(steps[e]) for e in greedy)
    assert not all(all(steps[e]) for e in steps if e % 3 != 2)  # softmax strays somewhere


def test_without_greedy_episodes_no_episode_is_wholly_greedy(tmp_path, tiny):
    steps = acted_greedily(tmp_path, tiny(steps=400))
    assert sum(all(flags) for flags in steps.values()) < len(steps) / 3
