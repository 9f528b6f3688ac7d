"""A run on a TextWorld game: deterministic, and a killed run resumes to the same metrics."""

import subprocess

from tw_testlib import COIN, needs_textworld

from kill_testlib import RESUME_ENV, kill_mid_training, train_command
from vias.train.folder import NONDETERMINISTIC_COLUMNS, RunFolder
from vias.train.loop import train

pytestmark = needs_textworld


def comparable(out):
    rows = RunFolder(out).read_metrics()
    return [{k: v for k, v in row.items() if k not in NONDETERMINISTIC_COLUMNS} for row in rows]


def game_config(tiny, **overrides):
    values = dict(task=COIN, method="tdqn-vias", critic="oracle:0.1", steps=200,
                  eval_every=100, eval_episodes=2, checkpoint_every=50)
    values.update(overrides)
    return tiny(**values)


def test_a_text_game_run_learns_and_repeats_itself_exactly(tmp_path, tiny):
    first = train(game_config(tiny), tmp_path / "a", quiet=True)
    train(game_config(tiny), tmp_path / "b", quiet=True)
    assert comparable(tmp_path / "a") == comparable(tmp_path / "b")
    assert [row["step"] for row in first.metrics] == [0, 100, 200]
    assert first.metrics[-1]["critic_queries"] > 0 and first.metrics[-1]["loss"] is not None


def test_a_killed_text_game_run_resumes_to_the_same_metrics(tmp_path, tiny):
    config = game_config(tiny)
    reference = tmp_path / "reference"
    train(config, reference, quiet=True)

    out = tmp_path / "killed"
    kill_mid_training(train_command(out, config), out)

    resumed = subprocess.run(train_command(out, config), env=RESUME_ENV, capture_output=True,
                             text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert comparable(out) == comparable(reference)
