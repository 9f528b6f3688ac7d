"""Key and door: three rooms (a hall between a kitchen and a study), a key in one of the
side rooms, a locked door in the hall. Take the key, unlock the door with it, open it.

The environment keeps vias's contract (``vias.games.contract.TextEnv``): a fixed grammar of
templates and object names, admissible actions as texts and as (template, arg0, arg1) id
triples, reward 1.0 when the door opens (which terminates), truncation at the step limit,
``optimal_length`` in ``info["instance"]``, checkpoints, and an oracle (breadth-first search
over the game's few hundred states) for vias's oracle critic.
"""

from __future__ import annotations

import functools
import random
import string
from collections import deque
from typing import Any, ClassVar, NamedTuple

import gymnasium as gym
import numpy as np

GOAL = "find the key, unlock the door and open it"
ROOMS = ("hall", "kitchen", "study")
EXITS = {"hall": ("kitchen", "study"), "kitchen": ("hall",), "study": ("hall",)}
ITEMS = ("key", "book", "cup")
HELD = "held"
TEMPLATES = ("go to OBJ", "take OBJ", "drop OBJ", "unlock OBJ with OBJ", "open OBJ")
GO, TAKE, DROP, UNLOCK, OPEN = range(len(TEMPLATES))
OBJECTS = ("", *sorted({*ROOMS, *ITEMS, "door"}))  # id 0: the empty slot
OBJECT_ID = {name: k for k, name in enumerate(OBJECTS)}
TEST_SEED_OFFSET = 100_000  # test instance k is drawn from seed 100_000 + k
DEFAULT_STEP_LIMIT = 15
CHARSET = string.ascii_letters + string.digits + " .,:;()'-_"
# every word the observation and the action texts can hold (the agent's vocabulary)
TEXT = ("goal obs you are in the see a door locked unlocked open exits hold nothing "
        "previous action none and it find unlock with go to take drop " + GOAL)


class State(NamedTuple):
    room: str
    key: str  # a room, or HELD
    book: str
    cup: str
    door: str  # locked | unlocked | open

    def where(self, item: str) -> str:
        return getattr(self, item)


class Objects:
    """The object names of the argument heads (vias.games.contract.ObjectNames)."""

    names = OBJECTS

    def __len__(self) -> int:
        return len(self.names)

    def id_of(self, name: str) -> int:
        return OBJECT_ID[name]


Action = tuple[int, str, str]  # (template, arg0, arg1); "" for an unused slot


def admissible(state: State) -> list[Action]:
    actions: list[Action] = [(GO, room, "") for room in EXITS[state.room]]
    actions += [(TAKE, item, "") for item in ITEMS if state.where(item) == state.room]
    actions += [(DROP, item, "") for item in ITEMS if state.where(item) == HELD]
    if state.room == "hall" and state.door == "locked" and state.key == HELD:
        actions.append((UNLOCK, "door", "key"))
    if state.room == "hall" and state.door == "unlocked":
        actions.append((OPEN, "door", ""))
    return actions


def apply(state: State, action: Action) -> State:
    template, arg0, _ = action
    if template == GO:
        return state._replace(room=arg0)
    if template == TAKE:
        return state._replace(**{arg0: HELD})
    if template == DROP:
        return state._replace(**{arg0: state.room})
    return state._replace(door="unlocked" if template == UNLOCK else "open")


def text_of(action: Action) -> str:
    template, *args = action
    names = iter(a for a in args if a)
    return " ".join(next(names) if w == "OBJ" else w for w in TEMPLATES[template].split())


@functools.lru_cache(maxsize=4096)
def steps_to_goal(state: State) -> int | None:
    """The fewest actions from ``state`` to an open door (None: never; it always opens)."""
    seen, frontier = {state}, deque([(state, 0)])
    while frontier:
        current, depth = frontier.popleft()
        if current.door == "open":
            return depth
        for action in admissible(current):
            after = apply(current, action)
            if after not in seen:
                seen.add(after)
                frontier.append((after, depth + 1))
    return None


class KeyDoorOracle:
    """Values of the admissible actions (vias.games.contract.ActionValueOracle): an action
    after which the door opens in n more steps is worth gamma ** n."""

    def __init__(self, state: State, actions: list[Action]):
        self.left = [steps_to_goal(apply(state, a)) for a in actions]

    def action_values(self, gamma: float) -> np.ndarray:
        return np.array([0.0 if n is None else gamma ** n for n in self.left])

    def best_action_index(self) -> int | None:
        known = [(n, k) for k, n in enumerate(self.left) if n is not None]
        return min(known)[1] if known else None


def draw_instance(seed: int) -> State:
    rng = random.Random(seed)
    return State(room=rng.choice(ROOMS), key=rng.choice(("kitchen", "study")),
                 book=rng.choice(ROOMS), cup=rng.choice(ROOMS), door="locked")


class KeyDoorEnv(gym.Env):
    metadata: ClassVar[dict] = {"render_modes": ["ansi"], "render_fps": None}
    domain: ClassVar[str] = "text-game"  # the chat critics' few-shot prompt for text games
    templates = TEMPLATES
    template_arity = tuple(t.split().count("OBJ") for t in TEMPLATES)

    def __init__(self, split: str = "train", max_steps: int | None = None):
        if split not in ("train", "test"):
            raise ValueError(f"unknown split {split!r}: use 'train' or 'test'")
        if max_steps is not None and max_steps < 1:
            raise ValueError(f"max_steps must be positive, got {max_steps}")
        self.split = split
        self.max_steps = max_steps or DEFAULT_STEP_LIMIT
        self.object_vocabulary = Objects()
        self.observation_space = gym.spaces.Text(1000, charset=CHARSET)
        self.action_space = gym.spaces.Text(100, charset=CHARSET)
        self.state: State | None = None
        self.steps = 0
        self.previous_action: str | None = None

    def vocabulary_words(self) -> list[str]:
        words = set(TEXT.replace(",", " ").split()) | set(ROOMS) | set(ITEMS)
        for template in TEMPLATES:
            words.update(w for w in template.split() if w != "OBJ")
        return sorted(words)

    @property
    def goal_text(self) -> str:
        return GOAL

    # -- episode ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        instance_seed = (options or {}).get("instance_seed")
        if instance_seed is None:
            instance_seed = int(self.np_random.integers(0, 2**31 - 1))
        self.instance_seed = int(instance_seed)
        offset = TEST_SEED_OFFSET if self.split == "test" else 0
        self.state = draw_instance(offset + self.instance_seed)
        self.instance = {"instance_seed": self.instance_seed, "split": self.split,
                         "start_room": self.state.room, "key_room": self.state.key,
                         "optimal_length": steps_to_goal(self.state)}
        self.steps = 0
        self.previous_action = None
        self._refresh()
        return self.observation, self._info(invalid=False, feedback="")

    def step(self, action):
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        chosen = self._resolve(action)
        self.steps += 1
        feedback = ""
        if chosen is None:
            feedback = f"'{action}' is not possible now."
        else:
            self.state = apply(self.state, chosen)
            self.previous_action = text_of(chosen)
        self._refresh()
        success = self.state.door == "open"
        truncated = not success and self.steps >= self.max_steps
        return (self.observation, float(success), success, truncated,
                self._info(invalid=chosen is None, feedback=feedback))

    # -- checkpoints -----------------------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        return {"instance_seed": self.instance_seed, "state": tuple(self.state),
                "steps": self.steps, "previous_action": self.previous_action,
                "np_random": self.np_random.bit_generator.state}

    def restore(self, snapshot: dict[str, Any]):
        self.reset(options={"instance_seed": snapshot["instance_seed"]})
        self.np_random.bit_generator.state = snapshot["np_random"]
        self.state = State(*snapshot["state"])
        self.steps = snapshot["steps"]
        self.previous_action = snapshot["previous_action"]
        self._refresh()
        return self.observation, self._info(invalid=False, feedback="")

    # -- critics ---------------------------------------------------------------------------
    def oracle_context(self) -> KeyDoorOracle:
        if self.state is None:
            raise RuntimeError("call reset() before oracle_context()")
        return KeyDoorOracle(self.state, self._actions)

    def render(self) -> str:
        choices = "\n".join(f"  {k}. {t}" for k, t in enumerate(self.admissible_texts, 1))
        return f"{self.observation}\n{choices}"

    def close(self) -> None:
        pass

    # -- helpers ---------------------------------------------------------------------------
    def _refresh(self) -> None:
        state = self.state
        self._actions = [] if state.door == "open" else admissible(state)
        self.admissible_texts = [text_of(a) for a in self._actions]
        self.admissible_ids = np.array(
            [(t, OBJECT_ID[a0], OBJECT_ID[a1]) for t, a0, a1 in self._actions], dtype=np.int64
        ).reshape(-1, 3)
        seen = [f"a {item}" for item in ITEMS if state.where(item) == state.room]
        if state.room == "hall":
            seen.insert(0, f"a door ({state.door})")
        held = [f"a {item}" for item in ITEMS if state.where(item) == HELD]
        self.observation = (
            f"Goal: {GOAL}. Obs: You are in the {state.room}. "
            f"You see {', '.join(seen) or 'nothing'}. Exits: {', '.join(EXITS[state.room])}. "
            f"You hold {', '.join(held) or 'nothing'}. "
            f"Previous action: {self.previous_action or 'none'}."
        )

    def _resolve(self, action) -> Action | None:
        if isinstance(action, str):
            text = " ".join(action.lower().split())
            matches = [a for a, t in zip(self._actions, self.admissible_texts, strict=True)
                       if t == text]
        else:
            try:
                triple = [int(x) for x in action]
            except (TypeError, ValueError):
                return None
            matches = [a for a, ids in zip(self._actions, self.admissible_ids.tolist(),
                                           strict=True) if ids == triple]
        return matches[0] if matches else None

    def _info(self, invalid: bool, feedback: str) -> dict[str, Any]:
        return {
            "admissible": list(self.admissible_texts),
            "admissible_ids": self.admissible_ids.copy(),
            "success": self.state.door == "open",
            "steps": self.steps,
            "max_steps": self.max_steps,
            "goal": GOAL,
            "invalid_action": invalid,
            "feedback": feedback,
            "program": None,
            "instance": dict(self.instance),
        }
