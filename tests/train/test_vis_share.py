"""Runs that share one VIS pre-training end with the metrics they would have alone."""

from __future__ import annotations

import multiprocessing
import os
import socket

from vias.train.folder import NONDETERMINISTIC_COLUMNS, RunFolder
from vias.train.loop import train
from vias.train.vis_share import VisShare, vis_key


def _metrics(out):
    rows = RunFolder(out).read_metrics()
    return [{k: v for k, v in row.items() if k not in NONDETERMINISTIC_COLUMNS} for row in rows]


def _train(config, out):
    train(config, out, quiet=True)


def test_a_shared_vis_gives_the_metrics_of_a_run_alone(tmp_path, tiny):
    alone = tiny(method="tdqn-vias")
    train(alone, tmp_path / "alone", quiet=True)

    share = tmp_path / "share"
    train(tiny(method="tdqn-vis", vis_share=str(share)), tmp_path / "vis", quiet=True)
    saved = list(share.glob("*.pt"))
    assert len(saved) == 1 and not list(share.glob("*.lock"))
    shared = tiny(method="tdqn-vias", vis_share=str(share))
    before = saved[0].stat().st_mtime_ns
    train(shared, tmp_path / "shared", quiet=True)
    assert saved[0].stat().st_mtime_ns == before  # loaded, not computed again
    assert _metrics(tmp_path / "shared") == _metrics(tmp_path / "alone")


def test_runs_started_together_wait_for_one_vis(tmp_path, tiny):
    share = tmp_path / "share"
    spawn = multiprocessing.get_context("spawn")
    jobs = [spawn.Process(target=_train, args=(tiny(method=m, vis_share=str(share)),
                                               tmp_path / m))
            for m in ("tdqn-vis", "tdqn-vias")]
    for job in jobs:
        job.start()
    for job in jobs:
        job.join(timeout=600)
        assert job.exitcode == 0
    train(tiny(method="tdqn-vias"), tmp_path / "alone", quiet=True)
    assert _metrics(tmp_path / "tdqn-vias") == _metrics(tmp_path / "alone")
    assert len(list(share.glob("*.pt"))) == 1


def test_the_key_follows_what_vis_depends_on_and_a_dead_lock_is_taken_over(tmp_path, tiny):
    base = tiny(method="tdqn-vis")
    assert vis_key(base) == vis_key(tiny(method="tdqn-vias", steps=999))
    assert vis_key(base) != vis_key(tiny(method="tdqn-vis", seed=1))
    assert vis_key(base) != vis_key(tiny(method="tdqn-vis", critic="oracle:0.05"))
    other = tiny(method="tdqn-vis")
    other.shaping.vis_updates += 1
    assert vis_key(base) != vis_key(other)
    early = tiny(method="tdqn-vis")
    early.shaping.vis_patience = 50
    later = tiny(method="tdqn-vis")
    later.shaping.vis_patience, later.shaping.vis_holdout = 50, 0.2
    assert len({vis_key(base), vis_key(early), vis_key(later)}) == 3

    share = VisShare(tmp_path, "k")
    dead = multiprocessing.get_context("spawn").Process(target=os.getpid)
    dead.start()
    dead.join()
    share.lock.write_text(f"{socket.gethostname()} {dead.pid}")
    assert share.acquire() is None  # the lock of a process that is gone is taken over
    assert share.lock.read_text().endswith(str(os.getpid()))
    share.save({"x": 1})
    assert share.acquire() == {"x": 1} and not share.lock.exists()
