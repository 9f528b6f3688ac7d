"""Prompts of the chat critics and the parsing of their answers.

Three questions are asked of chat models:

* **Q-values** (the paper's Section 5.2 few-shot prompt, :func:`score_messages`):
  the system message explains the Q-value (expected cumulative discounted
  reward, +1 at success, discount gamma, values in 0..1), then three worked
  household examples (goal, observation, numbered admissible actions and a JSON
  answer) are given as earlier chat turns, then the current observation with
  its numbered admissible actions. The model answers one JSON object mapping
  action numbers to values; :func:`parse_values` accepts numbers or action
  texts as keys, a list of values, code fences and text around the object.
* **Rating** (:func:`rate_messages`, for the reward-shaping baseline): is the
  executed action good, neutral or bad?
* **Yes / no** (:func:`yesno_messages`, for small local models scored by the
  log-probabilities of their first answer token): is this action a useful next
  step toward the goal?

Each question has a household form (the paper's) and a text-game form (TextWorld and
other interactive fiction: rooms, doors, containers, keys, a quest stated by the game),
chosen by the query's ``domain``. The text-game examples are vias's own, written in the
observation format of ``vias.games.tw.text``.

Changing any text here changes the answers: bump the matching version
constant, which is part of the cache key (the household versions through the critic's
identity, the text-game ones through ``DOMAIN_PROMPT_VERSIONS``).
"""

from __future__ import annotations

import json
import math
import re
from typing import Any

import numpy as np

from vias.critics.base import TEXT_GAME, CriticQuery

__all__ = [
    "DOMAIN_PROMPT_VERSIONS",
    "FEW_SHOT_SETS",
    "PROMPT_VERSION",
    "RATE_PROMPT_VERSION",
    "YESNO_PROMPT_VERSION",
    "goal_text",
    "parse_rating",
    "parse_values",
    "rate_messages",
    "repair_message",
    "score_messages",
    "yesno_messages",
]

PROMPT_VERSION = "vias-qvalue-fewshot-v2"
RATE_PROMPT_VERSION = "vias-rating-v1"
YESNO_PROMPT_VERSION = "vias-yesno-goal-v1"
TEXT_GAME_PROMPT_VERSION = "vias-textgame-qvalue-fewshot-v1"
TEXT_GAME_RATE_PROMPT_VERSION = "vias-textgame-rating-v1"
DOMAIN_PROMPT_VERSIONS = {
    TEXT_GAME: {"score": TEXT_GAME_PROMPT_VERSION, "rate": TEXT_GAME_RATE_PROMPT_VERSION},
}
"""The prompt versions of every domain but the household one (part of the cache key of a
query of that domain)."""

FEW_SHOT_SETS = ("paper", "none")
"""The worked examples of the Q-value prompt: ``paper`` (three per domain, the paper's
household ones) or ``none`` (zero-shot). Part of the cache key where it is not ``paper``."""

Message = dict[str, str]


def _system_q(gamma: float) -> str:
    return (
        "You are the critic of a reinforcement-learning agent that carries out household tasks "
        "in a text world. For each admissible action you estimate its Q-value: the expected "
        "cumulative discounted reward the agent will collect if it takes that action now and "
        "then goes on acting sensibly.\n"
        f"The only reward is +1, received when the goal is reached. Rewards are discounted by "
        f"gamma = {gamma:g} per step, so an action that reaches the goal is worth 1.0, an action "
        f"after which the goal is n steps away is worth about {gamma:g}^n, an action that does "
        "not bring the goal closer is worth clearly less than one that does, and an action that "
        "has nothing to do with the goal is worth close to 0. Every value lies between 0 and 1.\n"
        "Think about which objects the goal needs, where they probably are (food is often in "
        "the fridge, closed containers hide their contents), and what must happen first. "
        "Answer with a single JSON object that maps the number of every admissible action to "
        "its Q-value, and nothing else."
    )


def _system_q_text_game(gamma: float) -> str:
    return (
        "You are the critic of a reinforcement-learning agent that plays a text adventure "
        "game. Each turn the game describes the room the agent is in, what it carries and "
        "what its last command did, and lists the commands it accepts now. For each "
        "admissible command you estimate its Q-value: the expected cumulative discounted "
        "reward the agent will collect if it types that command now and then goes on "
        "playing well.\n"
        f"The only reward is +1, received when the game's quest is completed. Rewards are "
        f"discounted by gamma = {gamma:g} per command, so a command that completes the quest "
        f"is worth 1.0, a command after which the quest needs n more commands is worth about "
        f"{gamma:g}^n, a command that leads away from the quest (a dead-end room, an object "
        "the quest does not need) is worth clearly less than one that leads towards it, "
        "commands that change nothing (look, inventory, examine) are worth less than the "
        "step that makes progress, and a command that makes the quest impossible (eating "
        "an ingredient the recipe needs, burning it) is worth 0. Every value lies between "
        "0 and 1.\n"
        "Follow the quest's instructions in order: go where it says, open closed doors and "
        "containers before going through or looking inside, take what it asks for. Answer "
        "with a single JSON object that maps the number of every admissible command to its "
        "Q-value, and nothing else."
    )


def _describe(goal: str, observation: str, actions: tuple[str, ...]) -> str:
    lines = []
    if goal and goal not in observation:
        lines.append(f"Goal: {goal}")
    lines.append(f"Observation: {observation}")
    lines.append("Admissible actions:")
    lines.extend(f"{i}. {a}" for i, a in enumerate(actions, start=1))
    return "\n".join(lines)


def _ask_q(n: int) -> str:
    return (
        f"Give the Q-value of each of the {n} actions as a JSON object, "
        '{"1": value, "2": value, ...}.'
    )


_EXAMPLES: tuple[tuple[str, str, tuple[str, ...], tuple[float, ...]], ...] = (
    (
        "put the plate on the kitchentable",
        "Goal: put the plate on the kitchentable. Obs: You are in the kitchen. You see a "
        "kitchentable, a kitchencounter with a plate and a wineglass on it, a fridge (closed). "
        "You hold nothing. Previous action: walk to the kitchen.",
        (
            "grab the plate",
            "grab the wineglass",
            "walk to the kitchencounter",
            "open the fridge",
            "walk to the bedroom",
        ),
        (0.9, 0.3, 0.75, 0.15, 0.05),
    ),
    (
        "put the cupcake on the kitchentable",
        "Goal: put the cupcake on the kitchentable. Obs: You are in the kitchen. You see a "
        "kitchentable, a stove, a fridge (closed). You hold nothing. Previous action: walk to "
        "the kitchen.",
        (
            "open the fridge",
            "switch on the stove",
            "walk to the kitchentable",
            "walk to the bathroom",
        ),
        (0.8, 0.05, 0.3, 0.05),
    ),
    (
        "turn on the tv",
        "Goal: turn on the tv. Obs: You are in the livingroom. You see a sofa, a tv (off), a "
        "coffeetable. You hold the remotecontrol. Previous action: grab the remotecontrol.",
        # the tv switches on only close to it, remote or not (as VirtualHome)
        ("walk to the tv", "put the remotecontrol on the sofa", "walk to the kitchen"),
        (0.9, 0.2, 0.05),
    ),
)


_TEXT_GAME_EXAMPLES: tuple[tuple[str, str, tuple[str, ...], tuple[float, ...]], ...] = (
    (
        "Walk east, then north, and pick up the coin in the attic.",
        "Goal: Walk east, then north, and pick up the coin in the attic. Obs: In the pantry. "
        "A narrow pantry with bare shelves. There are exits to the east and to the west. "
        "You hold nothing. Previous action: none.",
        ("go east", "go west", "look", "inventory"),
        (0.81, 0.66, 0.73, 0.73),
    ),
    (
        "Find the brass key in the study and take it.",
        "Goal: Find the brass key in the study and take it. Obs: In the study. A quiet "
        "study. You see a desk and a chest, which is closed. There is an exit to the south. "
        "You hold nothing. Previous action: go north.",
        ("open chest", "examine desk", "go south"),
        (0.9, 0.81, 0.73),
    ),
    (
        "Cook the meal from the recipe in the cookbook, then eat it.",
        "Goal: Cook the meal from the recipe in the cookbook, then eat it. Obs: You slice "
        "the yellow pepper. In the kitchen. You see a counter with a knife on it and a "
        "stove. You hold a sliced yellow pepper. Previous action: slice yellow pepper with "
        "knife.",
        ("prepare meal", "eat yellow pepper", "drop yellow pepper", "examine stove"),
        (0.9, 0.0, 0.73, 0.81),
    ),
)


def score_messages(query: CriticQuery, *, gamma: float = 0.9,
                   few_shot: str = "paper") -> list[Message]:
    """The Q-value prompt for one query (in its domain's form), with the worked examples of
    ``few_shot`` (one of :data:`FEW_SHOT_SETS`)."""
    if few_shot not in FEW_SHOT_SETS:
        raise ValueError(f"unknown few-shot set {few_shot!r}: use {', '.join(FEW_SHOT_SETS)}")
    text_game = query.domain == TEXT_GAME
    system = _system_q_text_game(gamma) if text_game else _system_q(gamma)
    examples = () if few_shot == "none" else _TEXT_GAME_EXAMPLES if text_game else _EXAMPLES
    messages: list[Message] = [{"role": "system", "content": system}]
    for goal, observation, actions, values in examples:
        messages.append(
            {
                "role": "user",
                "content": _describe(goal, observation, actions) + "\n" + _ask_q(len(actions)),
            }
        )
        answer = {str(i): v for i, v in enumerate(values, start=1)}
        messages.append({"role": "assistant", "content": json.dumps(answer)})
    content = (
        _describe(query.goal, query.observation, query.actions) + "\n" + _ask_q(len(query.actions))
    )
    messages.append({"role": "user", "content": content})
    return messages


def repair_message(n: int) -> Message:
    """The follow-up after an answer that was not valid JSON."""
    return {
        "role": "user",
        "content": (
            "Your answer was not a valid JSON object. Reply again with only a JSON object that "
            f"maps every action number from 1 to {n} to its Q-value between 0 and 1, for example "
            '{"1": 0.8, "2": 0.1}.'
        ),
    }


# -- parsing -------------------------------------------------------------------------------

_FENCE_RE = re.compile(r"```(?:json|JSON)?\s*(.*?)```", re.S)
_NUMBER_KEY_RE = re.compile(r"^\s*(?:action\s*)?#?\s*(\d+)\s*[.):]?\s*(.*)$", re.I)


def _json_candidates(text: str) -> list[str]:
    out = [text.strip()]
    out.extend(m.group(1).strip() for m in _FENCE_RE.finditer(text))
    for opener, closer in (("{", "}"), ("[", "]")):
        start, end = text.find(opener), text.rfind(closer)
        if 0 <= start < end:
            out.append(text[start : end + 1])
    return out


_PAIR_RE = re.compile(r'"([^"{}]{1,200})"\s*:\s*(-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)\s*[,}]')


def _load_json(text: str) -> Any:
    for candidate in _json_candidates(text):
        try:
            return json.loads(candidate)
        except (ValueError, RecursionError):
            continue
    # an object cut off by the token limit: keep its complete "key": number pairs
    start = text.find("{")
    if start >= 0:
        pairs = dict(_PAIR_RE.findall(text[start:] + "}"))
        if pairs:
            return {k: float(v) for k, v in pairs.items()}
    return None


def _number(value: Any) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value.strip().rstrip("%")) / (
                100.0 if value.strip().endswith("%") else 1.0
            )
        except ValueError:
            return None
    if isinstance(value, dict):
        for k in ("value", "q", "q_value", "Q", "score"):
            if k in value:
                return _number(value[k])
    return None


def _norm(text: str) -> str:
    return " ".join(text.lower().strip().strip(".\"'").split())


def _index_of(key: str, actions: tuple[str, ...], lookup: dict[str, int]) -> int | None:
    match = _NUMBER_KEY_RE.match(key)
    if match:
        i = int(match.group(1)) - 1
        rest = _norm(match.group(2))
        if 0 <= i < len(actions) and (not rest or rest == _norm(actions[i])):
            return i
    return lookup.get(_norm(key))


def parse_values(text: str, actions: tuple[str, ...]) -> tuple[np.ndarray, bool]:
    """Values of ``actions`` from a model's answer, and whether the answer was usable.

    Out-of-range values are clipped to [0, 1]; missing actions are NaN. An object cut off
    by the token limit keeps its complete ``"key": number`` pairs. The answer is unusable
    (second element False) when it holds no JSON or no value for any action.
    """
    n = len(actions)
    values = np.full(n, np.nan, dtype=np.float64)
    data = _load_json(text)
    if isinstance(data, dict) and len(data) == 1:
        (only,) = data.values()
        if isinstance(only, dict | list) and not _looks_like_entry(data):
            data = only
    lookup = {_norm(a): i for i, a in enumerate(actions)}
    if isinstance(data, dict):
        for key, raw in data.items():
            i = _index_of(str(key), actions, lookup)
            v = _number(raw)
            if i is not None and v is not None and math.isfinite(v):
                values[i] = v
    elif isinstance(data, list):
        if (
            len(data) == n
            and all(_number(x) is not None for x in data)
            and not any(isinstance(x, dict) for x in data)
        ):
            for i, raw in enumerate(data):
                v = _number(raw)
                if v is not None and math.isfinite(v):
                    values[i] = v
        else:
            for item in data:
                if not isinstance(item, dict):
                    continue
                key = item.get("action", item.get("id", item.get("number")))
                v = _number(item)
                i = None if key is None else _index_of(str(key), actions, lookup)
                if i is not None and v is not None and math.isfinite(v):
                    values[i] = v
    else:
        return values, False
    usable = bool(np.isfinite(values).any()) or n == 0
    with np.errstate(invalid="ignore"):
        return np.clip(values, 0.0, 1.0), usable


def _looks_like_entry(data: dict[str, Any]) -> bool:
    (key,) = data.keys()
    return _NUMBER_KEY_RE.match(str(key)) is not None


# -- rating --------------------------------------------------------------------------------

_RATE_SYSTEM = (
    "You judge the actions of an agent that carries out household tasks in a text world. The "
    "agent receives reward +1 when its goal is reached and nothing otherwise. Rate the action "
    "the agent has just taken in the situation shown: good if it brings the agent closer to "
    "the goal, neutral if it neither helps nor hurts, bad if it is irrelevant to the goal, "
    "wastes steps or makes the goal harder to reach. Answer with exactly one word: good, "
    "neutral or bad."
)
_RATING_RE = re.compile(r"\b(good|neutral|bad)\b", re.I)
RATINGS = {"good": 1, "neutral": 0, "bad": -1}


_RATE_SYSTEM_TEXT_GAME = (
    "You judge the commands of an agent that plays a text adventure game. The agent "
    "receives reward +1 when the game's quest is completed and nothing otherwise. Rate the "
    "command the agent has just typed in the situation shown: good if it brings the agent "
    "closer to completing the quest, neutral if it neither helps nor hurts, bad if it leads "
    "away from the quest, wastes turns or makes the quest harder or impossible. Answer with "
    "exactly one word: good, neutral or bad."
)


def rate_messages(query: CriticQuery, executed_action: str) -> list[Message]:
    content = (
        _describe(query.goal, query.observation, query.actions)
        + f"\nThe agent took the action: {executed_action}\n"
        "Was this action good, neutral or bad? Answer with one word."
    )
    system = _RATE_SYSTEM_TEXT_GAME if query.domain == TEXT_GAME else _RATE_SYSTEM
    return [{"role": "system", "content": system}, {"role": "user", "content": content}]


def rate_repair_message() -> Message:
    return {
        "role": "user",
        "content": "Your answer did not say good, neutral or bad. Answer with exactly one of "
        "these words.",
    }


def parse_rating(text: str) -> int | None:
    """+1 / 0 / -1 from an answer naming good / neutral / bad (first one named), else None."""
    match = _RATING_RE.search(text or "")
    return RATINGS[match.group(1).lower()] if match else None


# -- yes / no ------------------------------------------------------------------------------


def goal_text(query: CriticQuery) -> str:
    """The goal of a query: its ``goal`` field, else the observation's ``Goal:`` sentence."""
    if query.goal.strip():
        return query.goal.strip()
    match = _GOAL_RE.search(query.observation)
    return match.group(1).strip().rstrip(".") if match else query.observation


_GOAL_RE = re.compile(r"Goal:\s*(.*?)\.?\s*(?=Obs:|$)", re.S)


def yesno_messages(query: CriticQuery, action: str) -> list[Message]:
    """One action's yes / no question: is ``action`` a step toward the goal?

    Only the goal and the action are shown. With the default 135M-parameter model the
    observation made the answers worse (it drowns the goal; measured on hand-written
    states: top-1 agreement 0.3 with the observation, 0.5 without); larger local models
    should use the few-shot Q-value prompt (``mode="json"``) instead.
    """
    goal = goal_text(query).rstrip(".")
    content = (
        f"Goal: {goal}.\nAction: {action}.\n"
        "Does this action help achieve the goal? Answer yes or no."
    )
    return [{"role": "user", "content": content}]
