"""Every `vias` subcommand, walked through bad input: one line on stderr, exit code 2, no
traceback. Bugs (unexpected errors) keep their traceback; --debug shows it for bad input too.

To cover a new subcommand (or a new kind of input, such as a TextWorld game), add rows to
ROWS: `test_every_subcommand_has_rows` fails until every registered subcommand has some.
"""

from __future__ import annotations

import argparse
import errno
import os
import shlex
import socket
import sqlite3
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import torch

from vias.agent.config import AgentConfig
from vias.cli import build_parser, main
from vias.critics.cache import CriticCache
from vias.train.config import RunConfig, ShapingConfig
from vias.train.folder import RunFolder
from vias.train.loop import train


@dataclass(frozen=True)
class Row:
    command: str  # the subcommand as typed: "train", "cache stats"
    args: str  # the rest of the line; {name} stands for a file of `bad_files`
    expect: str  # what the error line must say (the file, option or name at fault)
    env: dict[str, str] = field(default_factory=dict)  # {port}: a port nothing listens on
    block: tuple[str, ...] = ()  # modules made unimportable (a missing optional dependency)
    fault: str | None = None  # a fault of FAULTS the command meets (a full disk)

    @property
    def id(self) -> str:
        return f"{self.command} {self.args}"


# The train command whose config `damaged_run` holds (the same flags resume that run).
SMALL_TRAIN = "--method tdqn --steps 20 --eval-episodes 1 --quiet"

ROWS = [
    # tasks
    Row("tasks", "--task nowhere", "unknown task 'nowhere'"),
    Row("tasks", "--episodes 0", "--episodes"),
    Row("tasks", "--episodes many", "--episodes"),
    Row("tasks", "--protocol fixed", "--protocol"),
    # plan
    Row("plan", "--task nowhere", "unknown task 'nowhere'"),
    Row("plan", "--task setup-table --scene {garbage}", "garbage.txt: not valid JSON"),
    Row("plan", "--task setup-table --scene {empty}", "empty.json: not valid JSON"),
    Row("plan", "--task setup-table --scene {list_json}", "list.json: not a VirtualHome scene"),
    Row("plan", "--task setup-table --scene {folder}", "folder is a folder"),
    Row("plan", "--task setup-table --scene {missing}", "missing"),
    Row("plan", "--task setup-table --seed one", "--seed"),
    Row("plan", "--seed 3", "--task"),
    # play
    Row("play", "", "--task is required"),
    Row("play", "--task nowhere", "unknown task 'nowhere'"),
    Row("play", "--task setup-table --scene {garbage}", "garbage.txt: not valid JSON"),
    Row("play", "--checkpoint {missing}", "holds no checkpoint"),
    Row("play", "--checkpoint {garbage}", "holds no checkpoint"),
    Row("play", "--checkpoint {damaged_run}", "no checkpoint of"),
    Row("play", "--checkpoint {good_run} --task nowhere", "unknown task 'nowhere'"),
    Row("play", "--task setup-table --split validation", "--split"),
    # train
    Row("train", "--out {run} --scene {garbage} " + SMALL_TRAIN, "garbage.txt: not valid JSON"),
    Row("train", "--out {run} --method tdqn-vas --critic random --critic-cache {garbage} "
        "--quiet", "vias cache repair --cache"),
    Row("train", "--out {run} --method tdqn-vas --critic random --critic-cache {truncated_cache}"
        " --quiet", "truncated.sqlite"),
    Row("train", "--out {run} --method tdqn-vas --critic random --critic-cache {foreign_db} "
        "--quiet", "foreign.sqlite"),
    Row("train", "--out {run} --method tdqn-vas --critic random --critic-cache {folder} "
        "--quiet", "is a folder"),
    Row("train", "--out {run} --method tdqn-vias --critic crystal-ball", "unknown critic"),
    Row("train", "--out {run} --method tdqn-vas --critic openai:some-model --quiet",
        "127.0.0.1", env={"VIAS_OPENAI_BASE_URL": "http://127.0.0.1:{port}/v1",
                          "VIAS_OPENAI_API_KEY": "sk-test"}),
    Row("train", "--out {run} --steps -5", "steps"),
    Row("train", "--out {run} --steps five", "--steps"),
    Row("train", "--out {run} --task nowhere", "nowhere"),
    Row("train", "--out {run} --method tdqn-vis --critic oracle --demos {garbage} "
        + SMALL_TRAIN.replace("--method tdqn ", ""), "garbage.txt"),
    Row("train", "--out {garbage} " + SMALL_TRAIN, "garbage.txt exists and is not a folder"),
    Row("train", "--out {damaged_run} " + SMALL_TRAIN, "delete"),
    Row("train", "--out {bad_config_run} " + SMALL_TRAIN, "config.json cannot be read"),
    Row("train", "--out {folder} --resume", "--resume"),
    Row("train", "--quiet", "--out"),
    # TextWorld games (`--task textworld:PATH.z8`, `tw-FAMILY:LEVEL`): a missing .z8, a file
    # that is not a game, an unknown family or level
    Row("train", "--out {run} --task textworld:{missing}.z8 --quiet", "missing.z8"),
    Row("train", "--out {run} --task textworld:{garbage_game} --quiet", "not-a-game.z8"),
    Row("train", "--out {run} --task tw-nowhere:1 --quiet", "tw-nowhere"),
    Row("play", "--task textworld:{garbage_game}", "not-a-game.z8"),
    Row("plan", "--task textworld:{missing}.z8", "missing.z8"),
    Row("critic-eval", "--critic oracle --task textworld:{garbage_game}", "not-a-game.z8"),
    Row("train", "--out {run} --device cuda:x --quiet", "AgentConfig.device"),
    # critic-eval
    Row("critic-eval", "--critic crystal-ball", "unknown critic 'crystal-ball'"),
    Row("critic-eval", "--critic oracle:abc", "oracle:abc"),
    Row("critic-eval", "--critic oracle:-1", "oracle:-1"),
    Row("critic-eval", "--critic oracle --states 0", "--states"),
    Row("critic-eval", "--critic oracle --task nowhere", "unknown task 'nowhere'"),
    Row("critic-eval", "--critic random --states 1 --cache {garbage}", "garbage.txt"),
    Row("critic-eval", "--critic random --states 1 --cache {folder}", "is a folder"),
    Row("critic-eval", "--critic oracle --curve {missing}", "missing"),
    Row("critic-eval", "--critic oracle --curve {garbage}", "garbage.txt"),
    Row("critic-eval", "--critic oracle --gamma high", "--gamma"),
    Row("critic-eval", "--critic openai:some-model --states 1", "127.0.0.1",
        env={"VIAS_OPENAI_BASE_URL": "http://127.0.0.1:{port}/v1",
             "VIAS_OPENAI_API_KEY": "sk-test"}),
    Row("critic-eval", "--critic llamacpp --states 1", "xllamacpp", block=("xllamacpp",)),
    # cache
    Row("cache", "", "choose an action"),
    Row("cache", "frob", "invalid choice"),
    Row("cache stats", "--cache {garbage}", "vias cache repair --cache"),
    Row("cache stats", "--cache {foreign_db}", "foreign.sqlite"),
    Row("cache stats", "--cache {folder}", "is a folder"),
    Row("cache clear", "--cache {missing} --yes", "no critic cache at"),
    Row("cache clear", "--cache {garbage} --yes", "garbage.txt"),
    Row("cache clear", "--cache {truncated_cache} --yes", "truncated.sqlite"),
    Row("cache repair", "--cache {folder}", "is a folder"),
    Row("cache repair", "--cache {missing}", "no critic cache at"),
    # sweep
    Row("sweep", "--config {garbage} --out {run} --dry-run", "garbage.txt"),
    Row("sweep", "--config {missing}.toml --out {run} --dry-run", "not found"),
    Row("sweep", "--config nonesuch --out {run} --dry-run", "nonesuch"),
    Row("sweep", "--config {list_json} --out {run} --dry-run", "list.json"),
    Row("sweep", "--seeds x-y --out {run} --dry-run", "x-y"),
    Row("sweep", "--steps -5 --out {run} --dry-run", "steps"),
    Row("sweep", "--set nonsense --out {run} --dry-run", "FIELD=VALUE"),
    Row("sweep", "--set bogus=3 --out {run} --dry-run", "bogus"),
    Row("sweep", "--methods magic --out {run} --dry-run", "magic"),
    Row("sweep", "--workers 0 --out {run}", "--workers"),
    Row("sweep", "--dry-run", "--out"),
    Row("sweep", "--out {garbage} --tasks setup-table --methods tdqn --seeds 0 --steps 1 --quiet",
        "garbage.txt"),
    Row("sweep", "--out {run} --tasks setup-table --methods tdqn --seeds 0 --steps 1 --backend "
        "ray", "pip install", block=("ray",)),
    # report
    Row("report", "{missing}", "is not a folder"),
    Row("report", "{garbage}", "is not a folder"),
    Row("report", "{folder} --out {garbage}", "garbage.txt"),
    Row("report", "", "runs"),
    # serve and export
    Row("serve", "--checkpoint {missing}", "holds no checkpoint"),
    Row("serve", "--checkpoint {damaged_run}", "no checkpoint of"),
    Row("serve", "--checkpoint {good_run} --skill-map {garbage}", "skill map"),
    Row("serve", "--checkpoint {good_run} --skill-map {missing}", "skill map"),
    Row("serve", "--checkpoint {good_run} --task nowhere", "unknown task 'nowhere'"),
    Row("serve", "--checkpoint {good_run} --port 99999", "--port"),
    Row("serve", "--checkpoint {good_run} --port http", "--port"),
    Row("export", "--checkpoint {missing}", "holds no checkpoint"),
    Row("export", "--checkpoint {damaged_run}", "no checkpoint of"),
    Row("export", "--checkpoint {good_run} --out {missing}/sub/episode.txt", "no such file"),
    Row("export", "--checkpoint {good_run} --out {folder}", "is a folder"),
    # one writer per run folder: {held_run} is being trained by another process
    Row("train", "--out {held_run} " + SMALL_TRAIN, "is being trained by another process (pid "),
    Row("train", "--out {held_run} --resume --quiet", "wait for it to end or stop it"),
    # damaged run folders: named, never counted; no readable run is an error
    Row("report", "{damaged_runs}", "none of the 1 run folder(s)"),
    Row("report", "{folder}", "no run folder (with a config.json)"),
    Row("critic-eval", "--critic oracle --curve {damaged_runs}", "cannot be read"),
    # a full disk: one line that says so, whichever write meets it
    Row("train", "--out {run} " + SMALL_TRAIN, "the disk is full (writing", fault="disk full"),
    Row("train", "--out {run} " + SMALL_TRAIN, "checkpoint.pt: no space left on the device",
        fault="disk full at checkpoints"),
    Row("train", "--out {run} --method tdqn-vas --critic random --critic-cache {new_cache} "
        "--quiet", "new.sqlite: no space left on the device", fault="critic cache full"),
    Row("critic-eval", "--critic random --states 1 --cache {new_cache}",
        "the disk is full (writing", fault="critic cache full"),
    Row("cache repair", "--cache {garbage}", "the disk is full", fault="critic cache full"),
    Row("sweep", "--out {run} --tasks setup-table --methods tdqn --seeds 0 --steps 1 --quiet",
        "sweep.json: no space left on the device", fault="disk full"),
    Row("export", "--checkpoint {good_run} --out /dev/full", "the disk is full",
        fault="a device that is full"),
    # reproduce
    Row("reproduce", "--quick --critic crystal-ball --out {run}", "crystal-ball"),
    Row("reproduce", "--quick --workers 0 --out {run}", "--workers"),
    Row("reproduce", "--quick --out {garbage}", "garbage.txt"),
    Row("reproduce", "--protocol fixed", "--protocol"),
]


def _commands(parser: argparse.ArgumentParser, prefix: str = "") -> set[str]:
    """The registered subcommands as typed, verbs included ("cache stats")."""
    found = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                path = f"{prefix} {name}".strip()
                found |= _commands(sub, path) or {path}
    return found


def test_every_subcommand_has_rows():
    registered = _commands(build_parser())
    covered = {row.command for row in ROWS}
    assert registered - covered == set(), "add bad-input rows for these subcommands"
    assert {c for c in covered if c not in registered} <= {"cache"}  # a typo in ROWS


# -- the files of the rows -------------------------------------------------------------


def _small_run_config(**overrides) -> RunConfig:
    agent = AgentConfig(hidden_size=16, embedding_dim=8, batch_size=8, learning_starts=10,
                        target_sync_every=20, buffer_size=200, per_beta_steps=50)
    shaping = ShapingConfig(vis_observations=10, vis_updates=5, vis_batch=4,
                            vis_round_observations=5)
    values = dict(task="setup-table", method="tdqn", steps=20, eval_every=20, eval_episodes=1,
                  checkpoint_every=20, agent=agent, shaping=shaping)
    return RunConfig(**{**values, **overrides})


@pytest.fixture(scope="module")
def good_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("good") / "run"
    train(_small_run_config(), out, quiet=True)
    return out


def _truncated_cache(path: Path) -> None:
    cache = CriticCache(path)
    cache.put_many([(f"key{i}", {"critic": "x"}, "score", "[0.5, 0.25]", 0.01)
                    for i in range(2000)])
    cache.close()
    with open(path, "r+b") as handle:
        handle.truncate(path.stat().st_size // 2)


@pytest.fixture
def bad_files(tmp_path, good_run) -> dict[str, str]:
    files = {
        "garbage": tmp_path / "garbage.txt",
        "empty": tmp_path / "empty.json",
        "list_json": tmp_path / "list.json",
        "folder": tmp_path / "folder",
        "missing": tmp_path / "missing",
        "run": tmp_path / "new-run",
        "foreign_db": tmp_path / "foreign.sqlite",
        "truncated_cache": tmp_path / "truncated.sqlite",
        "damaged_run": tmp_path / "damaged-run",
        "bad_config_run": tmp_path / "bad-config-run",
        "garbage_game": tmp_path / "not-a-game.z8",
        "new_cache": tmp_path / "new.sqlite",
    }
    files["garbage"].write_text("garbage\n")
    files["garbage_game"].write_bytes(b"garbage, not a Z-machine story file\n" * 4)
    files["empty"].write_bytes(b"")
    files["list_json"].write_text("[1, 2]\n")
    files["folder"].mkdir()
    with sqlite3.connect(files["foreign_db"]) as conn:
        conn.execute("CREATE TABLE users (id INTEGER)")
    _truncated_cache(files["truncated_cache"])
    damaged = RunFolder(files["damaged_run"])  # the config of SMALL_TRAIN, no checkpoint left
    damaged.prepare(RunConfig(method="tdqn", steps=20, eval_episodes=1))
    damaged.checkpoint_path.write_bytes(os.urandom(100))
    damaged.previous_checkpoint_path.write_bytes(good_run.joinpath("checkpoint.pt")
                                                 .read_bytes()[:1000])
    files["bad_config_run"].mkdir()
    (files["bad_config_run"] / "config.json").write_text('{"task": ')
    return {**{k: str(v) for k, v in files.items()}, "good_run": str(good_run)}


@pytest.fixture(scope="module")
def held_run(good_run, tmp_path_factory):
    """A run folder (of SMALL_TRAIN's config) whose lock another process holds."""
    folder = tmp_path_factory.mktemp("held") / "run"
    RunFolder(folder).prepare(RunConfig(method="tdqn", steps=20, eval_episodes=1))
    hold = ("import sys; from vias.train.folder import RunFolder; "
            "held = RunFolder(sys.argv[1]).hold(); held.__enter__(); print('held', flush=True); "
            "sys.stdin.read()")
    process = subprocess.Popen([sys.executable, "-c", hold, str(folder)], text=True,
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    assert process.stdout.readline().strip() == "held"
    yield str(folder)
    process.kill()
    process.wait()


@pytest.fixture(scope="module")
def damaged_runs(tmp_path_factory) -> str:
    """A folder whose one run has a config and garbage for metrics and result."""
    root = tmp_path_factory.mktemp("damaged-runs")
    run = RunFolder(root / "setup-table/tdqn/none/seed0")
    run.prepare(_small_run_config())
    run.metrics_path.write_text("garbage\n")
    run.result_path.write_text("garbage\n")
    return str(root)


def _disk_full(monkeypatch) -> None:
    """Every synced write (config, metrics, checkpoints, sweep records) meets a full disk."""
    def fsync(descriptor):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", fsync)


def _disk_full_at_checkpoints(monkeypatch) -> None:
    def save(payload, handle, *args, **kwargs):
        handle.write(b"half a checkpoint")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(torch, "save", save)


def _critic_cache_full(monkeypatch) -> None:
    """SQLite's own SQLITE_FULL: no page may be added to the cache."""
    connect = CriticCache._connect

    def full(self):
        conn = connect(self)
        pages = conn.execute("PRAGMA page_count").fetchone()[0]
        conn.execute(f"PRAGMA max_page_count = {max(pages, 1)}")
        return conn

    monkeypatch.setattr(CriticCache, "_connect", full)


FAULTS = {
    "disk full": _disk_full,
    "disk full at checkpoints": _disk_full_at_checkpoints,
    "critic cache full": _critic_cache_full,
    "a device that is full": lambda monkeypatch: None if Path("/dev/full").exists()
    else pytest.skip("no /dev/full here"),
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("row", ROWS, ids=lambda row: f"{row.id} [{row.fault}]" if row.fault
                         else row.id)
def test_bad_input_ends_in_one_line(row, bad_files, capsys, monkeypatch, request):
    for name in ("held_run", "damaged_runs"):  # made only for the rows that use them
        if "{" + name + "}" in row.args:
            bad_files = {**bad_files, name: request.getfixturevalue(name)}
    if row.fault:
        FAULTS[row.fault](monkeypatch)
    port = _free_port()
    for name, value in row.env.items():
        monkeypatch.setenv(name, value.format(port=port))
    for module in row.block:
        monkeypatch.setitem(sys.modules, module, None)  # `import module` raises ImportError
    monkeypatch.delenv("VIAS_DEBUG", raising=False)
    argv = [*row.command.split(), *shlex.split(row.args.format(**bad_files))]

    code = main(argv)

    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"vias {row.command.split()[0]}"), lines[0]
    assert ": error: " in lines[0]
    assert row.expect in lines[0], lines[0]


# -- --debug, and bugs -----------------------------------------------------------------


def test_debug_shows_the_traceback_of_bad_input(bad_files, capsys):
    code = main(["--debug", "plan", "--task", "setup-table", "--scene", bad_files["garbage"]])
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" in err and "SceneFormatError" in err
    assert err.strip().splitlines()[-1].startswith("vias plan: error: ")


@pytest.mark.parametrize("value, shown", [("1", True), ("yes", True), ("0", False), ("", False)])
def test_the_debug_variable(value, shown, bad_files, capsys, monkeypatch):
    monkeypatch.setenv("VIAS_DEBUG", value)
    assert main(["plan", "--task", "setup-table", "--scene", bad_files["missing"]]) == 2
    assert ("Traceback" in capsys.readouterr().err) is shown


@pytest.mark.parametrize("bug", [
    ZeroDivisionError("division by zero"),
    ValueError("a plain ValueError is a bug, not bad input"),
    KeyError("step"),
    OSError("an OSError about no file"),
])
def test_a_bug_keeps_its_traceback(bug, monkeypatch):
    def broken(args):
        raise bug

    monkeypatch.setattr("vias.cli.tasks.run", broken)
    with pytest.raises(type(bug)):
        main(["tasks"])


def test_help_and_version_return_zero(capsys):
    assert main(["--version"]) == 0
    assert main(["train", "--help"]) == 0
    assert "vias" in capsys.readouterr().out


# -- the real command, in a process of its own ----------------------------------------


def _vias(*argv: str, **env: str) -> subprocess.CompletedProcess:
    environment = {k: v for k, v in os.environ.items() if k != "VIAS_DEBUG"}
    environment.update(env)
    return subprocess.run([sys.executable, "-m", "vias", *argv], capture_output=True, text=True,
                          env=environment, timeout=120)


def test_the_issue_examples_in_a_process(tmp_path):
    cache = tmp_path / "c.sqlite"
    cache.write_text("garbage\n")
    done = _vias("train", "--out", str(tmp_path / "run"), "--method", "tdqn-vas", "--critic",
                 "random", "--critic-cache", str(cache), "--quiet")
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert done.stderr.strip() == (
        f"vias train: error: critic cache {cache} cannot be used (file is not a database); "
        f"`vias cache repair --cache {cache}` moves it aside and starts a new cache there")

    scene = tmp_path / "notes.toml"
    scene.write_text("a = 1\n")
    done = _vias("plan", "--task", "setup-table", "--scene", str(scene), VIAS_DEBUG="1")
    assert done.returncode == 2
    assert "Traceback" in done.stderr  # asked for
    assert done.stderr.strip().splitlines()[-1].startswith(f"vias plan: error: {scene}: not valid")
