"""Sweep grids: seeds, names, expansion into run folders, config files, shipped configs."""

from __future__ import annotations

import shlex

import pytest

from vias.agent.config import AgentConfig
from vias.cli import UsageError, build_parser
from vias.cli.sweep import parts_from_args, spec_from_args
from vias.experiments.grid import (
    SweepError,
    SweepSpec,
    critic_folder,
    expand_parts,
    format_seeds,
    load_sweep_file,
    load_sweep_parts,
    parse_seeds,
    shipped_configs,
)
from vias.home.tasks import TASKS
from vias.methods import METHODS, PAPER_METHODS


@pytest.mark.parametrize(
    ("text", "seeds"),
    [("0-9", list(range(10))), ("3", [3]), ("0,2,5-7", [0, 2, 5, 6, 7]), ([4, 1, 1], [1, 4]),
     (2, [2]), (" 1 - 3 ", [1, 2, 3])],
)
def test_parse_seeds(text, seeds):
    assert parse_seeds(text) == seeds
    assert parse_seeds(format_seeds(seeds)) == seeds


@pytest.mark.parametrize("bad", ["", "a", "5-2", "1-", [True], "-1", None])
def test_bad_seeds(bad):
    with pytest.raises(SweepError):
        parse_seeds(bad)


def test_format_seeds_compresses_ranges():
    assert format_seeds([0, 1, 2, 5, 7, 8]) == "0-2,5,7-8"


def test_critic_folder_names():
    assert critic_folder("oracle:0.2") == "oracle-0.2"
    assert critic_folder("openai:gpt-4o") == "openai-gpt-4o"
    assert critic_folder("minilm") == "minilm"
    assert critic_folder(None) == "none"


def test_expansion_and_folders():
    spec = SweepSpec.create(tasks="all", methods="tdqn,tdqn-vias", critics="minilm,oracle:0.2",
                            seeds="0-1", steps=300, overrides={"eval_every": 100})
    runs = spec.expand()
    # TDQN uses no critic: one run per task and seed, not one per critic
    assert len(runs) == len(TASKS) * 2 * (1 + 2)
    paths = {run.path for run in runs}
    assert len(paths) == len(runs)
    assert "setup-table/tdqn/none/seed0" in paths
    assert "turn-on-tv/tdqn-vias/oracle-0.2/seed1" in paths
    assert "prepare-food/tdqn-vias/minilm/seed0" in paths
    run = next(r for r in runs if r.path == "turn-on-tv/tdqn-vias/oracle-0.2/seed1")
    assert (run.config.task, run.config.method, run.config.critic, run.config.seed) == (
        "turn-on-tv", "tdqn-vias", "oracle:0.2", 1)
    assert run.config.steps == 300 and run.config.eval_every == 100
    # seed-major order: every run of seed 0 comes before those of seed 1
    seeds = [r.seed for r in runs]
    assert seeds == sorted(seeds)


def test_method_aliases():
    assert SweepSpec.create(methods="paper").methods == list(PAPER_METHODS)
    assert SweepSpec.create(methods="all").methods == list(METHODS)


def test_overrides_reach_every_section():
    spec = SweepSpec.create(tasks="setup-table", methods="tdqn-vias", seeds="0", steps=10,
                            overrides={"hidden_size": 32, "vis_updates": 7, "vas_lambda": 2,
                                       "query_every": "auto", "eval_episodes": 4,
                                       "shaping": {"rs_eta": 0.5}})
    config = spec.expand()[0].config
    assert config.agent.hidden_size == 32
    assert config.agent.vas_lambda == 2.0 and isinstance(config.agent.vas_lambda, float)
    assert config.shaping.vis_updates == 7 and config.shaping.rs_eta == 0.5
    assert config.shaping.query_every is None
    assert config.eval_episodes == 4


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"tasks": "cook-dinner"}, "unknown task"),
        ({"methods": "dqn"}, "unknown method"),
        ({"critics": "gpt5"}, "unknown critic"),
        ({"overrides": {"no_such_field": 1}}, "unknown config field"),
        ({"overrides": {"seed": 3}}, "set by the sweep grid"),
        ({"overrides": {"hidden_size": "big"}}, "hidden_size"),
        ({"overrides": {"hidden_size": 0}}, "hidden_size"),
        ({"overrides": {"policy": "random"}}, "policy"),
        ({"vary": {"vas_lambda": []}}, "no value"),
        ({"name": "a/b"}, "name"),
    ],
)
def test_bad_grids_fail_before_running(kwargs, message):
    with pytest.raises(SweepError, match=message):
        SweepSpec.create(**{"seeds": "0", "steps": 10, **kwargs})


def test_variants_and_baselines():
    spec = SweepSpec.create(tasks="setup-table", methods="tdqn-vias", baselines="tdqn",
                            critics="minilm", seeds="0-1", steps=10,
                            vary={"vas_lambda": [0.0, 0.5], "beta_schedule": ["constant",
                                                                             "adaptive"]})
    runs = spec.expand()
    assert len(runs) == 2 * (4 + 1)
    paths = {run.path for run in runs}
    assert "vas_lambda-0.5__beta_schedule-adaptive/setup-table/tdqn-vias/minilm/seed1" in paths
    assert "baseline/setup-table/tdqn/none/seed0" in paths
    run = next(r for r in runs if r.path.startswith("vas_lambda-0.0__beta_schedule-adaptive"))
    assert run.config.agent.vas_lambda == 0.0
    assert run.config.agent.beta_schedule == "adaptive"
    baseline = next(r for r in runs if r.baseline)
    assert baseline.config.agent.vas_lambda == AgentConfig().vas_lambda  # not a variant


SWEEP_TOML = """\
name = "my-sweep"
tasks = ["setup-table", "turn-on-tv"]
methods = "tdqn,tdqn-vias"
critics = ["oracle:0.1"]
seeds = "0-2"
steps = 500

[overrides]
eval_every = 100
hidden_size = 32

[overrides.shaping]
vis_updates = 50

[vary]
vas_lambda = [0.5, 1.0]
"""

SWEEP_YAML = """\
name: my-sweep
tasks: [setup-table, turn-on-tv]
methods: tdqn,tdqn-vias
critics: [oracle:0.1]
seeds: 0-2
steps: 500
overrides:
  eval_every: 100
  hidden_size: 32
  shaping:
    vis_updates: 50
vary:
  vas_lambda: [0.5, 1.0]
"""


def test_toml_and_yaml_give_the_same_grid(tmp_path):
    (tmp_path / "sweep.toml").write_text(SWEEP_TOML)
    (tmp_path / "sweep.yaml").write_text(SWEEP_YAML)
    from_toml = load_sweep_file(tmp_path / "sweep.toml")
    from_yaml = load_sweep_file(tmp_path / "sweep.yaml")
    assert from_toml.to_dict() == from_yaml.to_dict()
    toml_runs, yaml_runs = from_toml.expand(), from_yaml.expand()
    assert [r.path for r in toml_runs] == [r.path for r in yaml_runs]
    assert [r.config.to_dict() for r in toml_runs] == [r.config.to_dict() for r in yaml_runs]
    assert len(toml_runs) == 3 * 2 * 2 * 2  # seeds x tasks x (tdqn vs vias) x lambdas
    assert toml_runs[0].config.shaping.vis_updates == 50


def test_bad_config_files(tmp_path):
    (tmp_path / "typo.toml").write_text('taks = "all"\n')
    with pytest.raises(SweepError, match="unknown sweep key"):
        load_sweep_file(tmp_path / "typo.toml")
    (tmp_path / "broken.yaml").write_text("tasks: [unclosed\n")
    with pytest.raises(SweepError, match=r"broken\.yaml"):
        load_sweep_file(tmp_path / "broken.yaml")
    with pytest.raises(SweepError, match="not found"):
        load_sweep_file(tmp_path / "absent.toml")


def test_shipped_configs_load():
    configs = shipped_configs()
    for name in ("ablation-beta", "ablation-query-every", "critic-quality",
                 "ablation-beta-schedule", "paper-figure2", "heldout"):
        assert name in configs
        spec = load_sweep_file(name)
        assert spec.expand()
    quality = load_sweep_file("critic-quality")
    assert quality.critics == ["oracle:0", "oracle:0.02", "oracle:0.05", "oracle:0.1",
                               "oracle:0.2", "oracle:0.3", "random", "minilm"]
    assert quality.overrides["protocol"] == "paper"
    assert all(run.config.protocol == "paper" for run in quality.expand())
    assert load_sweep_file("ablation-beta-schedule").vary == {
        "beta_schedule": ["constant", "adaptive"]}
    assert None in load_sweep_file("ablation-query-every").vary["query_every"]
    assert load_sweep_file("ablation-beta").name == "ablation-beta"
    paper = load_sweep_file("paper-figure2")
    assert len(paper.expand()) == 3 * 10 * 6
    heldout = load_sweep_file("heldout").expand()
    cells = {(run.method, run.critic) for run in heldout}
    assert cells == {("tdqn", None), ("tdqn-vias", "minilm"), ("tdqn-vias", "oracle:0.05")}
    assert len(heldout) == 3 * 10 * len(cells)
    assert {(run.config.protocol, run.config.eval_episodes) for run in heldout} == {
        ("heldout", 30)}


def test_command_line_round_trip(tmp_path):
    (tmp_path / "sweep.toml").write_text(SWEEP_TOML)
    spec = load_sweep_file(tmp_path / "sweep.toml")
    words = shlex.split(spec.command(tmp_path / "runs"))
    assert words[:2] == ["vias", "sweep"]
    args = build_parser().parse_args(words[1:])
    again, _ = spec_from_args(args)
    assert again.to_dict() == spec.to_dict()
    assert [r.config.to_dict() for r in again.expand()] == [
        r.config.to_dict() for r in spec.expand()]


def test_flags_override_the_config_file(tmp_path):
    (tmp_path / "sweep.toml").write_text(SWEEP_TOML)
    args = build_parser().parse_args(["sweep", "--config", str(tmp_path / "sweep.toml"),
                                      "--seeds", "4", "--set", "eval_every=50",
                                      "--out", str(tmp_path)])
    spec, path = spec_from_args(args)
    assert spec.seeds == [4]
    assert spec.overrides["eval_every"] == 50 and spec.overrides["hidden_size"] == 32
    assert path == tmp_path / "sweep.toml"


def test_sweep_protocol_flag_sets_every_run():
    args = build_parser().parse_args(["sweep", "--tasks", "setup-table", "--methods", "tdqn",
                                      "--seeds", "0-1", "--protocol", "heldout", "--out", "x"])
    spec, _ = spec_from_args(args)
    assert spec.overrides["protocol"] == "heldout"
    assert {r.config.protocol for r in spec.expand()} == {"heldout"}
    args = build_parser().parse_args(["sweep", "--config", "paper-figure2", "--out", "x"])
    spec, _ = spec_from_args(args)
    assert {r.config.protocol for r in spec.expand()} == {"paper"}


PARTS_TOML = """\
name = "two-parts"
tasks = "setup-table"
seeds = "0-1"
steps = 500
[overrides]
eval_every = 100
hidden_size = 32
[[part]]
methods = ["tdqn", "tdqn-vias"]
critics = ["minilm"]
[[part]]
methods = ["tdqn-vias"]
critics = ["oracle:0.1"]
[part.overrides]
eval_every = 50
"""


def test_a_file_of_parts_is_several_sweeps_into_one_folder(tmp_path):
    (tmp_path / "parts.toml").write_text(PARTS_TOML)
    first, second = load_sweep_parts(tmp_path / "parts.toml")
    assert first.name == second.name == "two-parts"
    assert first.methods == ["tdqn", "tdqn-vias"] and second.critics == ["oracle:0.1"]
    # a part's overrides are merged over the shared ones, the part's winning
    assert first.overrides == {"eval_every": 100, "hidden_size": 32}
    assert second.overrides == {"eval_every": 50, "hidden_size": 32}
    runs = expand_parts([first, second])
    assert [run.seed for run in runs] == [0, 0, 0, 1, 1, 1]  # seed-major across the parts
    assert {run.path: run.config.eval_every for run in runs if run.seed == 0} == {
        "setup-table/tdqn/none/seed0": 100, "setup-table/tdqn-vias/minilm/seed0": 100,
        "setup-table/tdqn-vias/oracle-0.1/seed0": 50}
    with pytest.raises(SweepError, match="holds 2 sweeps"):
        load_sweep_file(tmp_path / "parts.toml")


def test_parts_that_share_a_run_run_it_once_and_clashing_ones_are_refused(tmp_path):
    same = SweepSpec.create(tasks="setup-table", methods="tdqn", seeds="0", steps=100)
    both = SweepSpec.create(tasks="setup-table", methods="tdqn,tdqn-vas", seeds="0", steps=100)
    assert [run.path for run in expand_parts([same, both])] == [
        "setup-table/tdqn/none/seed0", "setup-table/tdqn-vas/minilm/seed0"]
    longer = SweepSpec.create(tasks="setup-table", methods="tdqn", seeds="0", steps=200)
    with pytest.raises(SweepError, match="different configs"):
        expand_parts([same, longer])
    (tmp_path / "named.toml").write_text('[[part]]\nname = "x"\nmethods = ["tdqn"]\n')
    with pytest.raises(SweepError, match="name belongs at the top level"):
        load_sweep_parts(tmp_path / "named.toml")
    (tmp_path / "flat.toml").write_text('part = "tdqn"\n')
    with pytest.raises(SweepError, match=r"\[\[part\]\]"):
        load_sweep_parts(tmp_path / "flat.toml")


def test_flags_override_every_part(tmp_path):
    (tmp_path / "parts.toml").write_text(PARTS_TOML)
    args = build_parser().parse_args(["sweep", "--config", str(tmp_path / "parts.toml"),
                                      "--seeds", "3", "--set", "eval_every=20",
                                      "--out", str(tmp_path)])
    parts, path = parts_from_args(args)
    assert path == tmp_path / "parts.toml" and len(parts) == 2
    assert {run.seed for run in expand_parts(parts)} == {3}
    assert {run.config.eval_every for run in expand_parts(parts)} == {20}
    assert {part.name for part in parts} == {"two-parts"}
    with pytest.raises(UsageError, match="2 sweeps"):
        spec_from_args(args)
