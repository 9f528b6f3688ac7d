"""Text environments behind one contract (``vias.games.contract``), and the registry of the
task names that make them (``vias.games.registry``).

``make_env(task, split, ...)`` is the one factory the trainer, the critics' evaluation and
the CLI use. It looks the task up among the registered environments: the household tasks
(``setup-table``: ``vias.home.env.HouseholdEnv``) and the TextWorld games (``tw-coin:5``,
``tw-treasure:3``, ``tw-cooking:2``, ``textworld:PATH.z8``: ``vias.games.tw``) register
through ``vias.games.builtin``; any other package with ``register(...)``, called from an
entry point of the group ``vias.envs``. ``check_env`` plays a few steps of an environment
and names what it breaks of the contract. Nothing here imports TextWorld until a game task
is made.
"""

from vias.games.checker import check_env
from vias.games.contract import ActionValueOracle, ContractError, GameError, TextEnv
from vias.games.registry import (
    ENTRY_POINT_GROUP,
    GAME_TASK_FORMS,
    EnvEntry,
    RegistryError,
    UnknownTaskError,
    check_task,
    find_entry,
    is_game_task,
    is_registered_task,
    make_env,
    plugin_failures,
    register,
    registered_tasks,
    task_forms,
    task_title,
    unregister,
)

__all__ = [
    "ENTRY_POINT_GROUP",
    "GAME_TASK_FORMS",
    "ActionValueOracle",
    "ContractError",
    "EnvEntry",
    "GameError",
    "RegistryError",
    "TextEnv",
    "UnknownTaskError",
    "check_env",
    "check_task",
    "find_entry",
    "is_game_task",
    "is_registered_task",
    "make_env",
    "plugin_failures",
    "register",
    "registered_tasks",
    "task_forms",
    "task_title",
    "unregister",
]
