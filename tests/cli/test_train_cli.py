"""`vias train` and `vias play --checkpoint` from the command line."""

import json
import socket

from vias.cli import main
from vias.home.env import HouseholdEnv
from vias.home.planner import plan


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unknown_critic_fails_before_training(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["train", "--out", str(out), "--method", "tdqn-vias", "--critic", "crystal-ball",
                 "--quiet"])
    assert code == 2
    assert "unknown critic" in capsys.readouterr().err
    assert not (out / "checkpoint.pt").exists()


def test_an_unreachable_server_fails_before_training(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("VIAS_OPENAI_BASE_URL", f"http://127.0.0.1:{_free_port()}/v1")
    out = tmp_path / "run"
    code = main(["train", "--out", str(out), "--method", "tdqn-vas", "--critic",
                 "openai:some-model", "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert "127.0.0.1" in err and not (out / "checkpoint.pt").exists()


def test_a_missing_key_fails_before_training(tmp_path, capsys, monkeypatch):
    for name in ("VIAS_OPENAI_API_KEY", "OPENAI_API_KEY", "VIAS_OPENAI_BASE_URL",
                 "OPENAI_BASE_URL"):
        monkeypatch.delenv(name, raising=False)
    code = main(["train", "--out", str(tmp_path / "run"), "--method", "tdqn-rs", "--critic",
                 "openai:gpt-4o", "--quiet"])
    assert code == 2
    assert "key" in capsys.readouterr().err.lower()


def test_vis_from_demonstration_transcripts(tmp_path):
    env = HouseholdEnv("setup-table", protocol="paper")  # the protocol of `vias train`
    lines = []
    for seed in range(3):
        env.reset(options={"instance_seed": seed})
        steps = plan(env.instance)
        lines.append(json.dumps({"instance_seed": seed,
                                 "actions": [env.instance.world.action_text(a) for a in steps]}))
    demos = tmp_path / "demos.jsonl"
    demos.write_text("\n".join(lines) + "\n")
    out = tmp_path / "run"
    code = main(["train", "--out", str(out), "--method", "tdqn-vis", "--critic", "oracle",
                 "--steps", "0", "--eval-episodes", "2", "--demos", str(demos),
                 "--vis-updates", "5", "--vis-rounds", "1", "--quiet"])
    assert code == 0
    result = json.loads((out / "result.json").read_text())
    assert 3 <= result["vis"]["vis_observations"] <= 18  # the transcripts' own observations


def test_bad_demonstrations_are_named(tmp_path, capsys):
    demos = tmp_path / "demos.jsonl"
    demos.write_text(json.dumps({"instance_seed": 0, "actions": ["dance on the table"]}) + "\n")
    code = main(["train", "--out", str(tmp_path / "run"), "--method", "tdqn-vis", "--critic",
                 "oracle", "--steps", "0", "--demos", str(demos), "--quiet"])
    assert code == 2
    assert "demos.jsonl:1" in capsys.readouterr().err


def test_play_a_checkpoint_shows_choices_alternatives_and_programs(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--out", str(out), "--method", "llm-greedy", "--critic", "oracle",
                 "--eval-episodes", "1", "--quiet"]) == 0
    assert main(["play", "--checkpoint", str(out), "--seed", "2", "--top", "2"]) == 0
    text = capsys.readouterr().out
    assert "Q=" in text and "next best:" in text and "[walk]" in text


def test_a_bad_critic_option_fails_before_training_naming_the_keys(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["train", "--out", str(out), "--method", "tdqn-vias", "--critic",
                 "openai:m", "--critic-option", "temprature=0.2", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "temprature" in err and "valid keys: base_url, api_key_env, mode" in err
    assert not out.exists()


def test_critic_option_help_lists_the_keys(tmp_path, capsys):
    code = main(["train", "--out", str(tmp_path / "run"), "--critic", "minilm",
                 "--critic-option", "help=1"])
    assert code == 0 and "tau" in capsys.readouterr().out


def test_dry_run_prints_the_queries_and_trains_nothing(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["train", "--out", str(out), "--method", "tdqn-vias", "--critic",
                 "openai:my-model", "--critic-option", "base_url=http://127.0.0.1:9/v1",
                 "--critic-option", "price_input=1", "--critic-option", "price_output=4",
                 "--vis-observations", "20", "--vis-rounds", "1", "--steps", "100",
                 "--query-every", "4", "--critic-budget", "30", "--critic-cache",
                 str(tmp_path / "c.sqlite"), "--dry-run"])
    printed = capsys.readouterr().out
    assert code == 0 and not out.exists()
    assert "about 45 (VIS up to 20, training about 25 (every 4 steps))" in printed
    assert "estimated cost" in printed and "at most 30" in printed


def test_critic_options_are_stored_and_kept_on_resume(tmp_path):
    from vias.cli import build_parser
    from vias.cli.train import config_from_args
    from vias.train.config import RunConfig
    from vias.train.folder import RunFolder

    out = tmp_path / "run"
    RunFolder(out).prepare(RunConfig(method="tdqn-vias", critic="minilm",
                                     critic_options={"tau": 0.2}))

    args = build_parser().parse_args(["train", "--out", str(out), "--resume",
                                      "--critic-option", "q_hi=0.9"])
    assert config_from_args(args).critic_options == {"q_hi": 0.9, "tau": 0.2}
