"""One VIS pre-training for the runs that would repeat it exactly.

TDQN+VIS and TDQN+VIAS of the same task, critic and seed begin with the same pre-training:
the same collection, the same critic answers, the same updates from the same initial
network. The first run to get there saves what VIS leaves behind (the networks and their
optimizer, D_init, the VIS random generator, the critic's counters); the others load it and
go on exactly as if they had computed it, so their metrics are the same either way.

Files live in one folder (a sweep uses ``<root>/vis-share``), named by a hash of every
setting that VIS depends on. A run that finds another one computing the same VIS waits for
it; a lock left by a process that no longer runs is taken over.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import time
from pathlib import Path
from typing import Any

from vias.train import checkpoint as ckpt
from vias.train.config import RunConfig

FORMAT = 1
WAIT_SECONDS = 2.0
MAX_WAIT_SECONDS = 3600.0
SHAPING_FIELDS = ("vis_observations", "vis_epsilon", "vis_episode_steps", "vis_updates",
                  "vis_batch", "vis_rounds", "vis_round_observations", "vis_round_epsilon",
                  "demos")
# in the key only where VIS stops early, so keys made before these fields existed still hold
STOP_FIELDS = ("vis_patience", "vis_holdout", "vis_check_every", "vis_collect_patience")


def vis_key(config: RunConfig) -> str:
    """A hash of what the outcome of VIS depends on (not the method, nor the training)."""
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
        "agent": config.agent.to_dict(),
        "shaping": {name: getattr(shaping, name) for name in SHAPING_FIELDS + (
            STOP_FIELDS if shaping.vis_patience or shaping.vis_collect_patience else ())},
        "demos_sha256": hashlib.sha256(demos).hexdigest(),
    }
    text = json.dumps(payload, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


class VisShare:
    def __init__(self, folder: str | Path, key: str):
        self.folder = Path(folder)
        self.path = self.folder / f"{key}.pt"
        self.lock = self.folder / f"{key}.lock"

    def acquire(self) -> dict[str, Any] | None:
        """The saved VIS if there is one (waiting for a run computing it); else None, and
        this process now holds the lock and must ``save`` (or ``release``)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        waited = 0.0
        while True:
            if self.path.is_file():
                return ckpt.load(self.path)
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
            if self.path.is_file():  # saved between our check and our lock
                self.release()
                return ckpt.load(self.path)
            return None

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
