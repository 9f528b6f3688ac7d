"""vias's own environments, registered like any other (``vias.games.register``): the three
household tasks and the TextWorld games.

vias's ``pyproject.toml`` declares these functions in the ``vias.envs`` entry-point group;
the registry also calls ``register_builtins`` itself, so that they work from a source
checkout whose entry points were never installed (registering twice from one package is
harmless). Nothing here imports TextWorld or builds a home until a task is made.
"""

from __future__ import annotations

from vias.games.registry import BUILTIN_PACKAGE, register
from vias.home import ENV_IDS
from vias.home.tasks import HELDOUT, TASKS, get_task


def make_household_env(task: str, split: str = "train", *, max_steps: int | None = None,
                       protocol: str = HELDOUT, home_seed: int = 0, scene=None):
    from vias.home.env import HouseholdEnv

    return HouseholdEnv(task, split, scene, max_steps, protocol=protocol, home_seed=home_seed)


def make_textworld_env(task: str, split: str = "train", *, max_steps: int | None = None):
    from vias.games.tw.env import TextWorldEnv

    return TextWorldEnv(task, split, max_steps=max_steps)


def check_game_task(task: str) -> None:
    """Parse a game task; check the game file a user brings (no TextWorld needed)."""
    from vias.games.tw.generate import check_game_file
    from vias.games.tw.spec import parse_game_task

    spec = parse_game_task(task)
    if spec.path is not None:
        check_game_file(spec.path)


def game_title(task: str) -> str:
    from vias.games.tw.spec import parse_game_task

    return parse_game_task(task).title


def register_household() -> None:
    for name, task in TASKS.items():
        register(name, make_household_env, title=task.title, check=get_task,
                 gym_id=ENV_IDS.get(name), package=BUILTIN_PACKAGE, household=True)


def register_textworld() -> None:
    register("tw-", make_textworld_env, title=game_title, check=check_game_task,
             forms=("tw-coin:LEVEL", "tw-treasure:LEVEL", "tw-cooking:LEVEL"),
             package=BUILTIN_PACKAGE)
    register("textworld:", make_textworld_env, title=game_title, check=check_game_task,
             forms=("textworld:PATH.z8",), package=BUILTIN_PACKAGE)


def register_builtins() -> None:
    register_household()
    register_textworld()
