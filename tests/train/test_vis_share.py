"""Runs that share one VIS pre-training end with the metrics they would have alone."""

from __future__ import annotations

import json
import multiprocessing
import os
import socket

import torch

from vias.train.folder import NONDETERMINISTIC_COLUMNS, RunFolder
from vias.train.loop import train
from vias.train.vis_share import SAVED_KEYS, VisShare, vis_key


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
    lenient = tiny(method="tdqn-vis")
    lenient.shaping.vis_patience, lenient.shaping.vis_min_improvement = 50, 0.02
    assert len({vis_key(base), vis_key(early), vis_key(later), vis_key(lenient)}) == 4
    last, slower = tiny(method="tdqn-vis"), tiny(method="tdqn-vis")
    last.shaping.vis_averaging, slower.shaping.vis_averaging = 0.0, 0.002
    assert len({vis_key(base), vis_key(last), vis_key(slower)}) == 3

    share = VisShare(tmp_path, "k")
    dead = multiprocessing.get_context("spawn").Process(target=os.getpid)
    dead.start()
    dead.join()
    share.lock.write_text(f"{socket.gethostname()} {dead.pid}")
    assert share.acquire() is None  # the lock of a process that is gone is taken over
    assert share.lock.read_text().endswith(str(os.getpid()))
    payload = dict.fromkeys(SAVED_KEYS, 1)
    share.save(payload)
    assert share.acquire() == payload and not share.lock.exists()


def test_every_vis_setting_is_in_the_key():
    """A VIS setting left out of the key would let two runs share a pre-training that one
    of them would not have computed."""
    from dataclasses import fields

    from vias.train.config import ShapingConfig
    from vias.train.vis_share import (
        AVERAGING_FIELDS,
        MEASURE_FIELDS,
        PRIOR_FIELDS,
        SHAPING_FIELDS,
        STOP_FIELDS,
    )

    vis_settings = {f.name for f in fields(ShapingConfig)
                    if f.name.startswith("vis_") or f.name == "demos"}
    assert vis_settings == (set(SHAPING_FIELDS) | set(STOP_FIELDS) | set(AVERAGING_FIELDS)
                            | set(PRIOR_FIELDS) | set(MEASURE_FIELDS))


def _other_value(name: str, value):
    """A valid value of an AgentConfig field other than ``value``."""
    from vias.agent import config as agent_config

    choices = {"td_fit": agent_config.CRITIC_FITS, "beta_schedule": agent_config.BETA_SCHEDULES,
               "vas_actions": agent_config.VAS_ACTIONS, "critic_trust": agent_config.TRUST_KINDS,
               "policy": agent_config.POLICIES, "replay": agent_config.REPLAY_KINDS,
               "critic_decay": agent_config.CRITIC_DECAYS}
    if name in choices:
        return next(c for c in choices[name] if c != value)
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    return value / 2 if 0 < value <= 1 else value + 0.5


def _vis_outcome(config):
    from vias.train.loop import Trainer

    trainer = Trainer(config, "unused", quiet=True)
    trainer._pretrain_vis()
    network = {k: v.clone() for k, v in trainer.learner.online.state_dict().items()}
    return network, trainer.init_buffer.n_pairs, trainer.vis_summary["vis_loss_last"]


def test_no_training_only_field_changes_what_vis_computes(tiny):
    """Each field the VIS key leaves out, changed alone: the same pre-trained network."""
    from vias.agent.config import training_only_fields

    def config(heads):
        config = tiny(method="tdqn-vias")
        config.shaping.vis_rounds = 2  # the DAgger round acts on the pre-trained Q
        config.agent.heads = heads  # TDQN's validity loss needs independent heads
        return config

    names = training_only_fields()
    assert {"td_fit", "fresh_optimizer", "vas_lambda", "init_weight", "temperature"} <= set(names)
    assert "lr" not in names and "hidden_size" not in names and "critic_fit" not in names
    for heads in ("conditioned", "independent"):
        base = config(heads)
        network, pairs, loss = _vis_outcome(base)
        for name in names if heads == "conditioned" else ["validity_loss_weight"]:
            if name == "validity_loss_weight" and heads == "conditioned":
                continue
            other = config(heads)
            setattr(other.agent, name, _other_value(name, getattr(other.agent, name)))
            other.agent.validate()
            assert vis_key(other) == vis_key(base), name
            other_network, other_pairs, other_loss = _vis_outcome(other)
            assert (other_pairs, other_loss) == (pairs, loss), name
            assert all(torch.equal(other_network[k], network[k]) for k in network), name


def test_a_run_that_trains_otherwise_shares_the_vis_and_keeps_its_own_metrics(tmp_path, tiny):
    other = {"td_fit": "action", "lr_warmup_updates": 10, "critic_trust": "constant"}
    alone = tiny(method="tdqn-vias")
    for name, value in other.items():
        setattr(alone.agent, name, value)
    train(alone, tmp_path / "alone", quiet=True)

    share = tmp_path / "share"
    train(tiny(method="tdqn-vis", vis_share=str(share)), tmp_path / "vis", quiet=True)
    shared = tiny(method="tdqn-vias", vis_share=str(share))
    for name, value in other.items():
        setattr(shared.agent, name, value)
    train(shared, tmp_path / "shared", quiet=True)
    assert len(list(share.glob("*.pt"))) == 1  # loaded, not computed again
    assert _metrics(tmp_path / "shared") == _metrics(tmp_path / "alone")
    result = json.loads((tmp_path / "shared" / "result.json").read_text())
    assert result["vis"]["critic_trust"] == 1.0  # its own trust kind, not the sharer's


def test_a_share_saved_before_the_ranked_share_was_measured_gets_it_from_d_init(tmp_path, tiny):
    """A critic that ranks nothing gets no D_init term under the evidence trust, also when its
    VIS comes from a share that was saved without ``critic_ranked_share``."""
    share = tmp_path / "share"
    config = tiny(method="tdqn-vis", critic="constant:0.25", steps=0, vis_share=str(share))
    train(config, tmp_path / "first", quiet=True)
    (saved,) = share.glob("*.pt")
    payload = torch.load(saved, weights_only=False)
    del payload["vis_summary"]["critic_ranked_share"]
    torch.save(payload, saved)
    train(tiny(method="tdqn-vias", critic="constant:0.25", steps=0, vis_share=str(share)),
          tmp_path / "second", quiet=True)
    vis = json.loads((tmp_path / "second" / "result.json").read_text())["vis"]
    assert vis["critic_ranked_share"] == 0.0 and vis["critic_trust"] == 0.0
