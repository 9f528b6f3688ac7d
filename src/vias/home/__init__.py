"""The household simulator: scenes, actions, observation text, tasks, planner, Gymnasium env."""

from vias.home.actions import TEMPLATES, Action, ObjectVocabulary
from vias.home.graph import SceneFormatError, SceneGraph
from vias.home.tasks import TASKS, TaskError, TaskInstance, get_task
from vias.home.world import State, World

ENV_IDS = {
    "setup-table": "vias/SetupTable-v0",
    "prepare-food": "vias/PrepareFood-v0",
    "turn-on-tv": "vias/TurnOnTV-v0",
}


def register_envs() -> None:
    """Register the three tasks with Gymnasium (done on ``import vias``)."""
    from gymnasium.envs.registration import register, registry

    for task, env_id in ENV_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point="vias.home.env:HouseholdEnv", kwargs={"task": task})


__all__ = [
    "ENV_IDS",
    "TASKS",
    "TEMPLATES",
    "Action",
    "ObjectVocabulary",
    "SceneFormatError",
    "SceneGraph",
    "State",
    "TaskError",
    "TaskInstance",
    "World",
    "get_task",
    "register_envs",
]
