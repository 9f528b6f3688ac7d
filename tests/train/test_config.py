import dataclasses

import pytest

from vias.cli import main
from vias.cli.options import dataclass_from_args
from vias.cli.train import register
from vias.train.config import RunConfig


def parse(argv):
    import argparse

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    return parser.parse_args(["train", *argv])


def test_cli_defaults_are_the_dataclass_defaults():
    config = dataclass_from_args(RunConfig, parse(["--out", "x"]))
    assert config == RunConfig()


def test_cli_flags_reach_nested_configs():
    args = parse(
        ["--out", "x", "--gamma", "0.5", "--query-every", "3", "--steps", "7", "--critic-offline"]
    )
    config = dataclass_from_args(RunConfig, args)
    assert config.agent.gamma == 0.5
    assert config.shaping.query_every == 3
    assert config.steps == 7
    assert config.critic_offline is True
    assert dataclasses.replace(config, steps=20_000) != RunConfig()


def test_an_optional_default_is_turned_off_with_none():
    args = parse(["--out", "x", "--vis-collect-patience", "none"])
    assert dataclass_from_args(RunConfig, args).shaping.vis_collect_patience is None
    args = parse(["--out", "x", "--vis-collect-patience", "250"])
    assert dataclass_from_args(RunConfig, args).shaping.vis_collect_patience == 250


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--steps", "-5"], "steps must be >= 0"),
        (["--gamma", "1.5"], "gamma"),
        (["--batch-size", "0"], "batch_size"),
        (["--task", "cook-dinner"], "unknown task"),
        (["--method", "dqn++"], "unknown method"),
        (["--eval-every", "0"], "eval_every"),
        (["--beta-schedule", "sometimes"], "beta_schedule"),
        (["--vis-patience", "0"], "vis_patience"),
        (["--vis-holdout", "0.9"], "vis_holdout"),
        (["--vis-collect-patience", "-1"], "vis_collect_patience"),
    ],
)
def test_bad_input_fails_before_any_work(tmp_path, capsys, flags, message):
    out = tmp_path / "run"
    code = main(["train", "--out", str(out), "--quiet", *flags])
    assert code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_config_round_trips_through_json():
    config = RunConfig(task="turn-on-tv", method="tdqn-vias", seed=3)
    import json

    assert RunConfig.from_dict(json.loads(config.to_json())) == config


def test_protocol_flags_and_the_protocol_of_older_runs(tmp_path, capsys):
    config = dataclass_from_args(RunConfig, parse(["--out", "x", "--protocol", "heldout",
                                                   "--home-seed", "3"]))
    assert (config.protocol, config.home_seed) == ("heldout", 3)
    assert RunConfig().protocol == "paper"
    env = config.make_env("test")
    assert (env.protocol, env.home_seed) == ("heldout", 3)
    # a config written before protocols existed was a held-out run
    older = RunConfig().to_dict()
    del older["protocol"]
    assert RunConfig.from_dict(older).protocol == "heldout"
    out = tmp_path / "run"
    assert main(["train", "--out", str(out), "--quiet", "--protocol", "fixed"]) == 2
    assert "unknown protocol 'fixed'" in capsys.readouterr().err and not out.exists()


def test_vis_fields_are_part_of_a_runs_identity_only_where_it_runs_vis():
    import json

    for method, counts in (("tdqn", False), ("tdqn-vas", False), ("tdqn-rs", False),
                           ("llm-greedy", False), ("tdqn-vis", True), ("tdqn-vias", True)):
        config = RunConfig(method=method)
        other = dataclasses.replace(config, shaping=dataclasses.replace(
            config.shaping, vis_trust=False, vis_rounds=5, vis_updates=99))
        assert (config.identity() != other.identity()) is counts, method
        if not counts:  # what the method does read still counts
            changed = dataclasses.replace(config, shaping=dataclasses.replace(
                config.shaping, rs_eta=0.5), agent=dataclasses.replace(config.agent, lr=0.5))
            assert config.identity() != changed.identity()
    # a run saved before vis_trust existed fitted f as it was
    older = json.loads(RunConfig(method="tdqn-vias").to_json())
    del older["shaping"]["vis_trust"]
    assert RunConfig.from_dict(older).shaping.vis_trust is False
    assert "vis_trust" not in older["shaping"]  # the caller's dict is left as it was
    assert RunConfig().shaping.vis_trust is True
    # and before vis_averaging existed, VIS ended with its last weights
    del older["shaping"]["vis_averaging"]
    assert RunConfig.from_dict(older).shaping.vis_averaging == 0.0
    assert RunConfig().shaping.vis_averaging == 0.01
    # and before vis_collect_patience existed, a collection walked its whole budget
    del older["shaping"]["vis_collect_patience"]
    assert RunConfig.from_dict(older).shaping.vis_collect_patience is None
    assert RunConfig().shaping.vis_collect_patience == 1000
    # and before vis_prior existed, the fit shrank towards the fresh network's values
    del older["shaping"]["vis_prior"]
    assert RunConfig.from_dict(older).shaping.vis_prior == "network"
    assert RunConfig().shaping.vis_prior == "critic"
