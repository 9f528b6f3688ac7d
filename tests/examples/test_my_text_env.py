"""examples/my_text_env: the plug-in's game plays to its goal, its oracle serves vias's oracle
critic, and installed into a fresh virtual environment it trains with `vias train`."""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from vias.critics.oracle import OracleCritic
from vias.games import registry
from vias.methods.vis import critic_query

REPO = Path(__file__).parents[2]
EXAMPLE = REPO / "examples" / "my_text_env"


@pytest.fixture(scope="module")
def example():
    sys.path.insert(0, str(EXAMPLE / "src"))
    try:
        import my_text_env
    finally:
        sys.path.remove(str(EXAMPLE / "src"))
    return my_text_env


@pytest.mark.parametrize("instance", range(6))
def test_the_oracle_plan_opens_the_door_in_the_optimal_length(example, instance):
    env = example.make_env(example.TASK, "test")
    _, info = env.reset(options={"instance_seed": instance})
    for _ in range(info["instance"]["optimal_length"]):
        best = env.oracle_context().best_action_index()
        _, reward, terminated, _, info = env.step(info["admissible"][best])
    assert terminated and reward == 1.0 and info["success"]


def test_the_oracle_critic_values_the_game_by_its_oracle(example):
    env = example.make_env(example.TASK, "train")
    observation, _ = env.reset(options={"instance_seed": 2})
    query = critic_query(env, observation)
    (values,) = OracleCritic(gamma=0.9).score([query])
    np.testing.assert_array_equal(values, env.oracle_context().action_values(0.9))
    assert query.domain == "text-game" and values.max() == pytest.approx(0.9 ** 4)


def test_registered_it_is_made_by_vias_and_by_gymnasium(example, monkeypatch):
    monkeypatch.setattr(registry, "_REGISTRY", registry._Registry())
    monkeypatch.setattr(registry, "_CHECKED", set())
    example.register()
    try:
        env = gym.make(example.GYM_ID, split="test", max_steps=4)
        observation, _ = env.reset(seed=0, options={"instance_seed": 1})
        assert observation.startswith("Goal: find the key")
        assert env.unwrapped.max_steps == 4
    finally:
        gym.envs.registration.registry.pop(example.GYM_ID, None)
    assert registry.task_title(example.TASK) == "Key and door (three rooms)"


def run(command, env, cwd):
    done = subprocess.run(command, env=env, cwd=cwd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{command}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done.stdout


@pytest.mark.slow
def test_installed_in_a_fresh_venv_it_lists_and_trains(tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = Path(run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                    None, tmp_path).strip())
    # this interpreter's packages (torch, gymnasium, pip, setuptools...) without downloading
    parents = dict.fromkeys([sysconfig.get_path("purelib"), sysconfig.get_path("platlib")])
    (site / "parent_site.pth").write_text(
        "".join(f"import site; site.addsitedir({path!r})\n" for path in parents))
    sources = tmp_path / "sources"
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "build")
    for part in ("src", "pyproject.toml", "README.md", "LICENSE"):
        copy = shutil.copytree if (REPO / part).is_dir() else shutil.copy
        copy(REPO / part, sources / "vias" / part, **({"ignore": ignore}
                                                     if (REPO / part).is_dir() else {}))
    shutil.copytree(EXAMPLE, sources / "my_text_env", ignore=ignore)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["VIAS_CACHE_DIR"] = str(tmp_path / "cache")
    pip = [str(python), "-m", "pip", "install", "--no-deps", "--no-build-isolation",
           "--no-index", "--quiet"]
    run([*pip, "-e", str(sources / "vias")], env, tmp_path)
    run([*pip, str(sources / "my_text_env")], env, tmp_path)
    vias = str(venv / "bin" / "vias")
    where = run([str(python), "-c", "import vias; print(vias.__file__)"], env, tmp_path)
    assert where.startswith(str(sources / "vias"))
    listed = json.loads(run([vias, "tasks", "--list", "--json"], env, tmp_path))
    (row,) = [r for r in listed["tasks"] if r["name"] == "key-door"]
    assert row["package"] == "my-text-env" and listed["failed_plugins"] == []
    out = tmp_path / "run"
    run([vias, "train", "--out", str(out), "--task", "key-door", "--method", "tdqn-vias",
         "--critic", "minilm", "--steps", "200", "--eval-every", "100", "--eval-episodes", "3",
         "--learning-starts", "50", "--vis-observations", "40", "--vis-updates", "40",
         "--vis-rounds", "1", "--quiet"], env, tmp_path)
    rows = (out / "metrics.csv").read_text().splitlines()
    assert rows[0].startswith("step,") and rows[-1].startswith("200,")
    assert json.loads((out / "config.json").read_text())["task"] == "key-door"
