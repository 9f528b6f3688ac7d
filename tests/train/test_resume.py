"""Determinism and bit-exact resume, the second after a SIGKILL in a subprocess."""

import json
import os
import subprocess
import sys

from kill_testlib import RESUME_ENV, kill_mid_training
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


def _cli(out, config):
    return [
        sys.executable,
        "-m",
        "vias",
        "train",
        "--out",
        str(out),
        "--quiet",
        "--task",
        config.task,
        "--method",
        config.method,
        "--critic",
        config.critic,
        "--steps",
        str(config.steps),
        "--eval-every",
        str(config.eval_every),
        "--eval-episodes",
        str(config.eval_episodes),
        "--checkpoint-every",
        str(config.checkpoint_every),
        "--hidden-size",
        str(config.agent.hidden_size),
        "--embedding-dim",
        str(config.agent.embedding_dim),
        "--batch-size",
        str(config.agent.batch_size),
        "--learning-starts",
        str(config.agent.learning_starts),
        "--target-sync-every",
        str(config.agent.target_sync_every),
        "--buffer-size",
        str(config.agent.buffer_size),
        "--per-beta-steps",
        str(config.agent.per_beta_steps),
        "--vis-observations",
        str(config.shaping.vis_observations),
        "--vis-updates",
        str(config.shaping.vis_updates),
        "--vis-batch",
        str(config.shaping.vis_batch),
        "--vis-round-observations",
        str(config.shaping.vis_round_observations),
    ]


def test_resume_after_sigkill_gives_the_same_metrics(tmp_path, tiny):
    config = tiny(
        method="tdqn-vias", critic="oracle:0.1", steps=400, checkpoint_every=60, eval_every=100
    )
    reference = tmp_path / "reference"
    train(config, reference, quiet=True)

    out = tmp_path / "killed"
    kill_mid_training(_cli(out, config), out)

    resumed = subprocess.run(_cli(out, config), env=RESUME_ENV, capture_output=True, text=True)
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
