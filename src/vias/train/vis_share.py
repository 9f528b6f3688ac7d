"""One VIS pre-training for the runs that would repeat it exactly.

TDQN+VIS and TDQN+VIAS of the same task, critic and seed begin with the same pre-training:
the same collection, the same critic answers, the same updates from the same initial
network. The first run to get there saves what VIS leaves behind (the networks and their
optimizer, D_init, the VIS random generator, the critic's counters); the others load it and
go on exactly as if they had computed it, so their metrics are the same either way.

Files live in one folder (a sweep uses ``<root>/vis-share``), named by a hash of every
setting that VIS depends on. A run that finds another one computing the same VIS waits for
it; a lock left by a process that no longer runs is taken over. A saved file that cannot be
read (or is not a VIS pre-training) is moved aside to ``NAME.damaged-<timestamp>``, with one
warning line on stderr, and VIS is computed again.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from vias.agent.config import training_only_fields
from vias.train import checkpoint as ckpt
from vias.train.config import RunConfig

FORMAT = 2  # 2: the training-only agent fields left out of the key
WAIT_SECONDS = 2.0
MAX_WAIT_SECONDS = 3600.0
SHAPING_FIELDS = ("vis_observations", "vis_epsilon", "vis_episode_steps", "vis_updates",
                  "vis_batch", "vis_rounds", "vis_round_observations", "vis_round_epsilon",
                  "vis_trust", "demos")
# in the key only where VIS stops early, so keys made before these fields existed still hold
STOP_FIELDS = ("vis_patience", "vis_holdout", "vis_check_every", "vis_min_improvement",
               "vis_collect_patience")
AVERAGING_FIELDS = ("vis_averaging",)  # in the key only where VIS averages its weights
PRIOR_FIELDS = ("vis_prior",)  # in the key only where the fit shrinks to the critic's mean
MEASURE_FIELDS = ("vis_trust_measure",)  # in the key only where it is not the fit's residual


def vis_key(config: RunConfig) -> str:
    """A hash of what the outcome of VIS depends on (not the method, nor the agent's
    training-only fields: runs that differ only in how they train share one VIS)."""
    shaping = config.shaping
    demos = Path(shaping.demos).read_bytes() if shaping.demos else b""
    payload = {
        "format": FORMAT,
        "task": config.task,
        "critic": config.critic,
        "seed": config.seed,
        "scene": config.scene,
        "protocol": config.protocol,
        "home_seed": config.home_seed,
        "max_episode_steps": config.max_episode_steps,
        "agent": {name: value for name, value in config.agent.to_dict().items()
                  if name not in training_only_fields()},
        "shaping": {name: getattr(shaping, name) for name in SHAPING_FIELDS + (
            STOP_FIELDS if shaping.vis_patience or shaping.vis_collect_patience else ()) + (
            AVERAGING_FIELDS if shaping.vis_averaging else ()) + (
            PRIOR_FIELDS if shaping.vis_prior != "network" else ()) + (
            MEASURE_FIELDS if shaping.vis_trust_measure != "fit-consistency" else ())},
        "demos_sha256": hashlib.sha256(demos).hexdigest(),
    }
    # in the key only where given, so keys made before critic options and budgets still hold
    if config.answer_options():
        payload["critic_options"] = config.answer_options()
    for name in ("critic_budget", "critic_cost_budget"):
        if getattr(config, name) is not None:
            payload[name] = getattr(config, name)
    text = json.dumps(payload, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


SAVED_KEYS = ("learner", "init_buffer", "vis_rng", "vis_summary", "critic_stats")


class VisShare:
    def __init__(self, folder: str | Path, key: str,
                 warn: Callable[[str], None] | None = None):
        self.folder = Path(folder)
        self.path = self.folder / f"{key}.pt"
        self.lock = self.folder / f"{key}.lock"
        self.warn = warn or _warn

    def acquire(self) -> dict[str, Any] | None:
        """The saved VIS if there is one (waiting for a run computing it); else None, and
        this process now holds the lock and must ``save`` (or ``release``)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        waited = 0.0
        while True:
            if self.path.is_file():
                saved, _ = self._read()
                if saved is not None:
                    return saved
                # damaged: moved aside below, under the lock, so that a file that another
                # run has just saved in its place is never the one moved
            try:
                fd = os.open(self.lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                if self._stale() or waited > MAX_WAIT_SECONDS:
                    self.lock.unlink(missing_ok=True)
                    continue
                time.sleep(WAIT_SECONDS)
                waited += WAIT_SECONDS
                continue
            with os.fdopen(fd, "w") as handle:
                handle.write(f"{socket.gethostname()} {os.getpid()}")
            if self.path.is_file():  # saved between our check and our lock, or damaged
                saved, problem = self._read()
                if saved is not None:
                    self.release()
                    return saved
                self._move_aside(problem)
            return None

    def _read(self) -> tuple[dict[str, Any] | None, str]:
        """The saved VIS, or None and what is wrong with the file."""
        try:
            saved = ckpt.load(self.path)
        except FileNotFoundError:
            return None, "missing"
        except Exception as error:  # damaged bytes can fail unpickling in any way
            return None, f"cannot be read ({ckpt.first_sentence(error)})"
        if not isinstance(saved, dict) or any(key not in saved for key in SAVED_KEYS):
            return None, "is not a VIS pre-training"
        return saved, ""

    def _move_aside(self, problem: str) -> None:
        base = f"{self.path.name}.damaged-{time.strftime('%Y%m%d-%H%M%S')}"
        target, number = self.path.with_name(base), 1
        while target.exists():
            number += 1
            target = self.path.with_name(f"{base}-{number}")
        os.replace(self.path, target)
        self.warn(f"warning: the shared VIS pre-training {self.path} {problem}; moved to "
                  f"{target.name}, computing VIS again")

    def save(self, payload: dict[str, Any]) -> None:
        ckpt.save_atomic(payload, self.path)
        self.release()

    def release(self) -> None:
        self.lock.unlink(missing_ok=True)

    def _stale(self) -> bool:
        """The lock's owner runs on this host and is gone."""
        try:
            host, pid = self.lock.read_text().split()
        except (OSError, ValueError):
            return False  # being written right now
        if host != socket.gethostname():
            return False
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            return True
        except (PermissionError, ValueError):
            return False
        return False


def _warn(line: str) -> None:
    print(line, file=sys.stderr, flush=True)
