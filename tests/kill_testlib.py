"""Kill (or stop) a training process mid-run, after a checkpoint written during training."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

RESUME_ENV = {**os.environ, "PYTHONHASHSEED": "0"}


def train_command(out: Path, config) -> list[str]:
    """The `vias train` command line of a ``tiny`` config (the flags it changes)."""
    agent, shaping = config.agent, config.shaping
    flags = {
        "task": config.task, "method": config.method, "critic": config.critic,
        "steps": config.steps, "eval-every": config.eval_every,
        "eval-episodes": config.eval_episodes, "checkpoint-every": config.checkpoint_every,
        "hidden-size": agent.hidden_size, "embedding-dim": agent.embedding_dim,
        "batch-size": agent.batch_size, "learning-starts": agent.learning_starts,
        "target-sync-every": agent.target_sync_every, "buffer-size": agent.buffer_size,
        "per-beta-steps": agent.per_beta_steps, "vis-observations": shaping.vis_observations,
        "vis-updates": shaping.vis_updates, "vis-batch": shaping.vis_batch,
        "vis-round-observations": shaping.vis_round_observations,
    }
    command = [sys.executable, "-m", "vias", "train", "--out", str(out), "--quiet"]
    for name, value in flags.items():
        command += [f"--{name}", str(value)]
    return command


def wait_for_training_checkpoint(process: subprocess.Popen, out: Path,
                                 timeout: float = 120) -> None:
    """Until the run in ``out`` has written its second checkpoint (one written during
    training, not the step-0 one)."""
    checkpoint = out / "checkpoint.pt"
    deadline = time.monotonic() + timeout
    while not checkpoint.exists():
        assert process.poll() is None, "the run ended before its first checkpoint"
        assert time.monotonic() < deadline, "no checkpoint in time"
        time.sleep(0.05)
    first_checkpoint = checkpoint.stat().st_mtime_ns
    while checkpoint.stat().st_mtime_ns == first_checkpoint:
        assert process.poll() is None, "the run ended before its second checkpoint"
        assert time.monotonic() < deadline, "no second checkpoint in time"
        time.sleep(0.05)


def kill_mid_training(command: list[str], out: Path, timeout: float = 120) -> None:
    """Start ``command`` (a ``vias train --out out ...``), wait for its second checkpoint,
    then SIGKILL it mid-episode."""
    process = subprocess.Popen(command, env=RESUME_ENV)
    wait_for_training_checkpoint(process, out, timeout)
    time.sleep(0.3)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (out / "result.json").exists(), "killed too late: the run had finished"


def stop_mid_training(command: list[str], out: Path, timeout: float = 120) -> subprocess.Popen:
    """Start ``command`` and SIGSTOP it after its second checkpoint: a run that holds its
    folder for as long as the test needs (SIGKILL or SIGCONT it when done)."""
    process = subprocess.Popen(command, env=RESUME_ENV)
    wait_for_training_checkpoint(process, out, timeout)
    process.send_signal(signal.SIGSTOP)
    assert not (out / "result.json").exists(), "stopped too late: the run had finished"
    return process
