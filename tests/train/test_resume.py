"""Determinism and bit-exact resume, the second after a SIGKILL in a subprocess."""

import json
import os
import subprocess

import pytest

from kill_testlib import RESUME_ENV, kill_mid_training, train_command
from vias.train.folder import NONDETERMINISTIC_COLUMNS, RunFolder
from vias.train.loop import train


def comparable(out):
    rows = RunFolder(out).read_metrics()
    return [{k: v for k, v in row.items() if k not in NONDETERMINISTIC_COLUMNS} for row in rows]


def test_same_seed_same_metrics(tmp_path, tiny):
    train(tiny(), tmp_path / "a", quiet=True)
    train(tiny(), tmp_path / "b", quiet=True)
    a, b = comparable(tmp_path / "a"), comparable(tmp_path / "b")
    assert a == b
    assert len(a) == 4 and a[-1]["loss"] != ""


def test_other_seed_other_metrics(tmp_path, tiny):
    train(tiny(), tmp_path / "a", quiet=True)
    train(tiny(seed=1), tmp_path / "b", quiet=True)
    assert comparable(tmp_path / "a") != comparable(tmp_path / "b")


@pytest.mark.parametrize(("critic_decay", "greedy_every", "n_step", "trust"),
                         [("constant", 0, 1, "consistency"), ("visits", 0, 1, "consistency"),
                          ("visits", 3, 1, "consistency"), ("constant", 0, 3, "consistency"),
                          ("constant", 0, 1, "agreement")])
def test_resume_after_sigkill_gives_the_same_metrics(tmp_path, tiny, critic_decay,
                                                     greedy_every, n_step, trust):
    # "visits": the agent's own counts n(o, a), which weigh the critic, are in the checkpoint;
    # greedy episodes: a run killed inside one goes on acting greedily; n_step: the steps
    # not yet folded into an N-step transition are in the checkpoint; "agreement": the
    # (f, return) pairs so far and the open episode's steps are in the checkpoint
    config = tiny(
        method="tdqn-vias", critic="oracle:0.1", steps=400, checkpoint_every=60, eval_every=100
    )
    config.agent.critic_decay = critic_decay
    config.agent.greedy_episode_every = greedy_every
    config.agent.n_step = n_step
    config.agent.critic_trust = trust
    reference = tmp_path / "reference"
    train(config, reference, quiet=True)

    out = tmp_path / "killed"
    command = [*train_command(out, config), "--critic-decay", critic_decay,
               "--greedy-episode-every", str(greedy_every), "--n-step", str(n_step),
               "--critic-trust", trust]
    kill_mid_training(command, out)

    resumed = subprocess.run(command, env=RESUME_ENV, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert comparable(out) == comparable(reference)
    saved = json.loads((out / "config.json").read_text())
    assert saved["method"] == "tdqn-vias"


def test_a_damaged_latest_checkpoint_resumes_from_the_previous_one(tmp_path, tiny, capsys):
    """The issue's case: the latest checkpoint overwritten with noise, result.json removed,
    the same command again. The run goes on from the checkpoint before, to the same metrics
    as a run that was never interrupted."""
    config = tiny(method="tdqn-vias", critic="oracle:0.1", steps=240, checkpoint_every=80)
    reference = tmp_path / "reference"
    train(config, reference, quiet=True)

    out = tmp_path / "damaged"
    train(config, out, quiet=True)
    folder = RunFolder(out)
    folder.result_path.unlink()
    folder.checkpoint_path.write_bytes(os.urandom(100))
    capsys.readouterr()

    result = train(config, out, quiet=True)

    warning = capsys.readouterr().err.strip()
    assert warning.startswith(f"warning: {folder.checkpoint_path} cannot be read")
    assert "(step 160)" in warning and len(warning.splitlines()) == 1
    assert result.resumed_from == 160
    assert comparable(out) == comparable(reference)
    assert folder.finished
