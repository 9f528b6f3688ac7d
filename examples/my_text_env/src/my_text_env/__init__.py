"""A three-room text game for vias: find the key, unlock and open the door.

``register()`` is this package's ``vias.envs`` entry point (see pyproject.toml): vias calls
it the first time it looks a task name up, and from then on ``vias train --task key-door``
plays ``KeyDoorEnv``.
"""

from my_text_env.env import KeyDoorEnv

TASK = "key-door"
GYM_ID = "my_text_env/KeyDoor-v0"


def make_env(task: str, split: str = "train", *, max_steps: int | None = None) -> KeyDoorEnv:
    """The factory vias calls: ``(task, split)`` and the keywords it takes (here only
    ``max_steps``; a scene or a household protocol does not apply to this game)."""
    return KeyDoorEnv(split, max_steps=max_steps)


def register() -> None:
    from vias.games import register as register_env

    register_env(TASK, make_env, title="Key and door (three rooms)", gym_id=GYM_ID)


__all__ = ["GYM_ID", "TASK", "KeyDoorEnv", "make_env", "register"]
