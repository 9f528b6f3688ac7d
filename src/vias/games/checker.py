"""``check_env``: play a few steps of an environment and raise ``ContractError`` naming the
first promise of the contract (``vias.games.contract``) it breaks.

It checks, in the order a run meets them: the grammar (templates, their ``OBJ`` slots, the
empty object slot, the vocabulary), a reset (its observation text and the marker words the
agent reads, its info, every admissible action's id triple rendering back to its text),
steps (reward in [0, 1] and 1.0 exactly on success, success terminates, truncation at and
only at the step limit, an inadmissible action a no-op that costs a step), a checkpoint's
restore, and the oracle's action values. The first episode follows the oracle's plan
where it has one (so success is met), the others act at random (so the limit is met).
"""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np

from vias.agent.mentions import MARKERS
from vias.agent.tokenizer import split_words
from vias.games.contract import INFO_KEYS, ContractError

CHECK_STEPS = 12
DOMAINS = ("household", "text-game")
ARTICLES = frozenset({"a", "an", "the", "some"})  # an action text may add them to a render
BEFORE_RESET = ("domain", "templates", "template_arity", "object_vocabulary")
AFTER_RESET = ("split", "max_steps", "steps", "previous_action", "admissible_texts",
               "admissible_ids")
METHODS = ("vocabulary_words", "reset", "step", "snapshot", "restore", "oracle_context",
           "render", "close")
NOT_AN_ACTION = "xyzzy plugh frotz"  # no environment admits it


def check_env(env, steps: int = CHECK_STEPS, *, seed: int = 0, gamma: float = 0.9,
              close: bool = False) -> None:
    """Play ``steps`` steps of ``env`` (instances 0, 1, ...); ``ContractError`` on the
    first broken promise. ``close``: close the environment afterwards."""
    try:
        _Checker(env, gamma).run(steps, seed)
    finally:
        if close:
            env.close()


def render(templates, names, triple) -> str:
    """The text of an id triple over a grammar (``OBJ`` slots filled in order)."""
    template, *args = (int(x) for x in triple)
    fill = iter(names[a] for a in args if a)
    return " ".join(next(fill, "OBJ") if w == "OBJ" else w for w in templates[template].split())


class _Checker:
    def __init__(self, env, gamma: float):
        self.env, self.gamma = env, gamma
        self.name = type(env).__name__

    def fail(self, problem: str):
        raise ContractError(f"{self.name}: {problem}")

    def run(self, steps: int, seed: int) -> None:
        self.check_grammar()
        taken, instance = 0, 0
        rng = np.random.default_rng(seed)
        while taken < steps:
            _, info = self.check_reset(seed, instance)
            if instance == 0:
                self.check_invalid_action(info)
                self.check_restore()
                _, info = self.check_reset(seed, instance)
            done = False
            while not done and taken < steps:
                action = self.pick(info, rng, follow_plan=instance == 0)
                done = self.check_step(action, info)
                info = self.last_info
                taken += 1
            instance += 1

    # -- grammar ---------------------------------------------------------------------------
    def check_grammar(self) -> None:
        env = self.env
        missing = [n for n in BEFORE_RESET if not hasattr(env, n)]
        missing += [n for n in METHODS if not callable(getattr(env, n, None))]
        if not hasattr(type(env), "goal_text") and not hasattr(env, "goal_text"):
            missing.append("goal_text")
        if missing:
            self.fail(f"lacks {', '.join(missing)} of the TextEnv protocol")
        if env.domain not in DOMAINS:
            self.fail(f"domain {env.domain!r} is not one of {', '.join(DOMAINS)}")
        templates, arity = tuple(env.templates), tuple(env.template_arity)
        if not templates:
            self.fail("has no action templates")
        if len(templates) != len(arity):
            self.fail(f"has {len(templates)} templates and {len(arity)} template_arity entries")
        for text, slots in zip(templates, arity, strict=True):
            if not isinstance(text, str):
                self.fail(f"template {text!r} is not a str")
            if text.split().count("OBJ") != slots:
                self.fail(f"template {text!r} does not have {slots} OBJ slots")
            if slots > 2:
                self.fail(f"template {text!r} has {slots} OBJ slots: at most 2")
        names = tuple(env.object_vocabulary.names)
        if not names or names[0] != "":
            self.fail("object_vocabulary.names[0] must be '' (the empty slot)")
        words = env.vocabulary_words()
        if not all(isinstance(w, str) for w in words):
            self.fail("vocabulary_words() returns something other than strs")
        self.vocabulary = {w for text in words for w in split_words(text)}
        missing = [m for m in MARKERS if m not in self.vocabulary]
        if missing:
            self.fail(f"vocabulary_words() lacks the marker word(s) {', '.join(missing)}")
        self.templates, self.names = templates, names

    # -- reset -----------------------------------------------------------------------------
    def check_reset(self, seed: int, instance: int):
        result = self.env.reset(seed=seed + instance, options={"instance_seed": instance})
        if not (isinstance(result, tuple) and len(result) == 2):
            self.fail("reset() must return (observation, info)")
        observation, info = result
        missing = [n for n in AFTER_RESET if not hasattr(self.env, n)]
        if missing:
            self.fail(f"lacks {', '.join(missing)} after reset()")
        self.check_state(observation, info, "reset()")
        if info["steps"] != 0 or self.env.steps != 0:
            self.fail(f"reset() leaves steps at {info['steps']}, not 0")
        if info["success"]:
            self.fail("an episode starts with its goal reached")
        length = info["instance"].get("optimal_length")
        if isinstance(length, bool) or not isinstance(length, int | np.integer) or length < 0:
            self.fail(f"info['instance']['optimal_length'] is {length!r}, not an int >= 0")
        if not isinstance(self.env.goal_text, str) or not self.env.goal_text:
            self.fail("goal_text is not a non-empty str")
        self.last_info = info
        return observation, info

    def check_state(self, observation, info, after: str) -> None:
        if not isinstance(observation, str):
            self.fail(f"the observation after {after} is a {type(observation).__name__}, "
                      "not a str")
        if not isinstance(info, dict):
            self.fail(f"info after {after} is not a dict")
        missing = [key for key in INFO_KEYS if key not in info]
        if missing:
            self.fail(f"info after {after} lacks {', '.join(map(repr, missing))}")
        if not isinstance(info["instance"], dict):
            self.fail(f"info['instance'] after {after} is not a dict")
        if not _in_order(MARKERS, split_words(observation)):
            self.fail(f"the observation after {after} lacks the marker words "
                      f"{', '.join(MARKERS)} in this order ('... Obs: ... You hold ... Previous "
                      f"action: ...'): {observation[:120]!r}")
        texts = info["admissible"]
        if not isinstance(texts, list) or not all(isinstance(t, str) for t in texts):
            self.fail(f"info['admissible'] after {after} is not a list of str")
        if list(self.env.admissible_texts) != texts:
            self.fail(f"info['admissible'] after {after} differs from env.admissible_texts")
        ids = np.asarray(info["admissible_ids"])
        if ids.shape != (len(texts), 3) or (ids.size and ids.dtype.kind not in "iu"):
            self.fail(f"admissible_ids after {after} has shape {ids.shape} and dtype "
                      f"{ids.dtype}, expected ({len(texts)}, 3) integers")
        if not np.array_equal(ids, np.asarray(self.env.admissible_ids).reshape(-1, 3)):
            self.fail(f"info['admissible_ids'] after {after} differs from env.admissible_ids")
        if not texts and not (info["success"] or after == "step()"):
            self.fail(f"no admissible action after {after}")
        for text, triple in zip(texts, ids.tolist(), strict=True):
            self.check_action(text, triple)
        if isinstance(info["max_steps"], bool) or not int(info["max_steps"]) >= 1:
            self.fail(f"info['max_steps'] is {info['max_steps']!r}, not a positive int")

    def check_action(self, text: str, triple) -> None:
        template, arg0, arg1 = triple
        if not 0 <= template < len(self.templates):
            self.fail(f"admissible action {text!r} has template id {template}, outside the "
                      f"{len(self.templates)} templates")
        if not (0 <= arg0 < len(self.names) and 0 <= arg1 < len(self.names)):
            self.fail(f"admissible action {text!r} has object ids ({arg0}, {arg1}), outside "
                      f"the {len(self.names)} object names")
        slots = self.templates[template].split().count("OBJ")
        if [arg0 != 0, arg1 != 0] != [k < slots for k in range(2)]:
            self.fail(f"admissible action {text!r}: its ids {tuple(triple)} fill other slots "
                      f"than the {slots} of template {self.templates[template]!r}")
        rendered = render(self.templates, self.names, triple)
        if _content(rendered) != _content(text):
            self.fail(f"admissible action {text!r} is not renderable by the grammar: its ids "
                      f"{tuple(triple)} render {rendered!r}")
        unknown = [w for w in split_words(text) if w not in self.vocabulary]
        if unknown:
            self.fail(f"admissible action {text!r} has words outside vocabulary_words(): "
                      f"{', '.join(unknown)}")

    # -- steps -----------------------------------------------------------------------------
    def pick(self, info, rng, follow_plan: bool):
        texts = info["admissible"]
        if follow_plan:
            best = self.check_oracle(texts)
            if best is not None:
                return texts[best]
        return texts[int(rng.integers(len(texts)))]

    def check_step(self, action: str, before: dict[str, Any]) -> bool:
        env = self.env
        result = env.step(action)
        if not (isinstance(result, tuple) and len(result) == 5):
            self.fail("step() must return (observation, reward, terminated, truncated, info)")
        observation, reward, terminated, truncated, info = result
        self.check_state(observation, info, "step()")
        if not isinstance(reward, int | float | np.floating) or isinstance(reward, bool):
            self.fail(f"reward {reward!r} is not a float")
        if not 0.0 <= float(reward) <= 1.0:
            self.fail(f"reward {float(reward)} outside [0, 1]")
        for flag, value in (("terminated", terminated), ("truncated", truncated)):
            if not isinstance(value, bool | np.bool_):
                self.fail(f"{flag} is a {type(value).__name__}, not a bool")
        if info["success"] != (float(reward) == 1.0):
            self.fail(f"reward {float(reward)} with info['success'] {info['success']}: the "
                      "reward is 1.0 exactly when the goal is reached")
        if info["success"] and not terminated:
            self.fail("the goal was reached but the episode did not terminate")
        if info["steps"] != before["steps"] + 1:
            self.fail(f"info['steps'] went from {before['steps']} to {info['steps']} in one step")
        if info["invalid_action"]:
            self.fail(f"the admissible action {action!r} was refused as invalid")
        limit = int(info["max_steps"])
        if truncated and terminated:
            self.fail("an episode both terminated and truncated")
        if truncated and info["steps"] < limit:
            self.fail(f"truncated before max_steps (step {info['steps']} of {limit})")
        if not terminated and not truncated and info["steps"] >= limit:
            self.fail(f"not truncated at max_steps ({limit})")
        if not terminated and not info["admissible"]:
            self.fail("no admissible action in a state that did not terminate")
        self.last_info = info
        return bool(terminated or truncated)

    def check_invalid_action(self, before: dict[str, Any]) -> None:
        observation, reward, terminated, _, info = self.env.step(NOT_AN_ACTION)
        self.check_state(observation, info, "step()")
        if not info["invalid_action"]:
            self.fail(f"the inadmissible action {NOT_AN_ACTION!r} was not marked "
                      "info['invalid_action']")
        if float(reward) != 0.0 or terminated:
            self.fail("an inadmissible action must be a no-op (reward 0, not terminated)")
        if info["steps"] != before["steps"] + 1:
            self.fail("an inadmissible action must cost a step")
        if info["admissible"] != before["admissible"]:
            self.fail("an inadmissible action changed the admissible actions (it is a no-op)")

    def check_restore(self) -> None:
        env = self.env
        before = env.admissible_texts and env.admissible_texts[0]
        if before:
            env.step(before)
        snapshot = env.snapshot()
        try:
            pickle.dumps(snapshot)
        except Exception as error:
            self.fail(f"snapshot() is not picklable: {type(error).__name__}: {error}")
        expected = (env.admissible_texts[:], env.steps)
        observation, info = env.restore(snapshot)
        self.check_state(observation, info, "restore()")
        if (info["admissible"], info["steps"]) != expected:
            self.fail("restore(snapshot()) does not return to the snapshot's moment (its "
                      "admissible actions or steps differ)")

    # -- critics ---------------------------------------------------------------------------
    def check_oracle(self, texts: list[str]) -> int | None:
        context = self.env.oracle_context()
        for method in ("action_values", "best_action_index"):
            if not callable(getattr(context, method, None)):
                self.fail(f"oracle_context() lacks {method}()")
        values = np.asarray(context.action_values(self.gamma), dtype=np.float64)
        if values.shape != (len(texts),):
            self.fail(f"oracle_context().action_values() has shape {values.shape}, expected "
                      f"({len(texts)},): one value per admissible action")
        known = values[~np.isnan(values)]
        if known.size and not ((known >= 0.0) & (known <= 1.0)).all():
            self.fail(f"oracle action value {known[(known < 0) | (known > 1)][0]} outside "
                      "[0, 1]")
        best = context.best_action_index()
        if best is not None and not 0 <= int(best) < len(texts):
            self.fail(f"oracle_context().best_action_index() is {best}, not an index of the "
                      f"{len(texts)} admissible actions")
        return None if best is None else int(best)


def _in_order(markers, words) -> bool:
    remaining = iter(words)
    return all(marker in remaining for marker in markers)


def _content(text: str) -> list[str]:
    return [w for w in split_words(text) if w not in ARTICLES]
