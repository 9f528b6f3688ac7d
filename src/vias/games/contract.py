"""The one contract between a text environment and the agent, the critics and the methods.

Anything that implements :class:`TextEnv` trains with ``vias train``: the household
simulator (``vias.home.env.HouseholdEnv``) and TextWorld games
(``vias.games.tw.env.TextWorldEnv``) do; a third environment (ScienceWorld, a Jericho game, one of
your own) needs an adapter of its own, registered with ``vias.games.register`` (see
docs/guide/adding-an-environment.md). ``vias.games.checker.check_env`` plays a few
steps and raises ``ContractError`` naming the first promise an environment breaks.

What an environment promises, in the order a run uses it:

* **Grammar** (fixed for the environment's life, so that TDQN's heads have a fixed size):
  ``templates``, the action templates with ``OBJ`` for each object slot ("put OBJ on
  OBJ"); ``template_arity``, the number of slots of each; ``object_vocabulary``, the names
  an argument head ranges over (id 0: no object); ``vocabulary_words()``, every word an
  observation or action text can contain (the tokenizer's vocabulary).
* **Episodes**: ``reset(seed=None, options=None)`` returns ``(observation, info)``;
  ``options={"instance_seed": k}`` plays instance ``k`` of the split (evaluation plays
  0, 1, ...). ``step(action)`` takes an admissible action's text or its id triple and
  returns ``(observation, reward, terminated, truncated, info)``: reward 1.0 when the goal
  is reached (which terminates), 0.0 otherwise; ``truncated`` at the step limit. An action
  that is not admissible is a no-op that costs a step (``info["invalid_action"]``).
* **Observation text**: one string that carries the goal, what the agent perceives,
  what it holds and its previous action: ``Goal: ... Obs: ... You hold ... Previous
  action: ...`` (the marker words ``obs``, ``hold``, ``previous`` are what the agent's
  mention features look for).
* **info** (and the same as attributes, ``admissible_texts`` / ``admissible_ids``):
  ``admissible`` (texts), ``admissible_ids`` (int64 array [n, 3] of (template, arg0, arg1)
  over the grammar; every row renders to the text at the same position), ``success``,
  ``steps``, ``max_steps``, ``goal``, ``invalid_action``, ``feedback``, ``program`` (a
  robot program line where the environment has one, else None) and ``instance``: a dict
  with ``optimal_length`` (the length of the optimal plan, or of a plan that bounds it
  from above, from the episode's start: the VAS query interval is derived from it) and
  whatever describes the instance.
* **Checkpoints**: ``snapshot()`` returns plain, picklable data and ``restore(snapshot)``
  continues from it, returning the ``(observation, info)`` of that moment; the steps
  after a restore are the steps that would have followed the snapshot.
* **Critics**: ``domain`` (``"household"`` or ``"text-game"``: the chat critics write
  their few-shot prompt for it), ``goal_text`` and ``oracle_context()``, an
  :class:`ActionValueOracle` for the current state: ``action_values(gamma)`` values every
  admissible action (in the order of ``admissible_texts``) as the discounted return of
  taking it, then following the environment's own plan: 1.0 for an action that reaches
  the goal, ``gamma ** n`` when the plan needs ``n`` more steps after it, 0.0 when the
  goal can no longer be reached, NaN when the environment cannot tell.
  ``best_action_index()`` is the plan's next step.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["ActionValueOracle", "ContractError", "GameError", "ObjectNames", "TextEnv",
           "conformance_problems"]


class GameError(ValueError):
    """A game that cannot be played as asked: a missing or corrupt game file, a generator
    that failed, text the tokenizer cannot cover. The message names the file and the fix."""


class ContractError(GameError):
    """An environment that breaks the contract; the message names the broken promise."""


@runtime_checkable
class ObjectNames(Protocol):
    """The object vocabulary of the argument heads: ``names[0] == ""`` is the empty slot."""

    names: tuple[str, ...]

    def __len__(self) -> int: ...

    def id_of(self, name: str) -> int: ...


@runtime_checkable
class ActionValueOracle(Protocol):
    """What an oracle critic needs beside the text: values of the admissible actions."""

    def action_values(self, gamma: float) -> np.ndarray: ...

    def best_action_index(self) -> int | None: ...


@runtime_checkable
class TextEnv(Protocol):
    """A text environment as the agent, the critics and the methods see it."""

    domain: str
    templates: tuple[str, ...]
    template_arity: Sequence[int]
    object_vocabulary: ObjectNames
    split: str
    max_steps: int
    steps: int
    previous_action: str | None
    admissible_texts: list[str]
    admissible_ids: np.ndarray

    def vocabulary_words(self) -> list[str]: ...

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[str, dict[str, Any]]: ...

    def step(self, action) -> tuple[str, float, bool, bool, dict[str, Any]]: ...

    def snapshot(self) -> dict[str, Any]: ...

    def restore(self, snapshot: dict[str, Any]) -> tuple[str, dict[str, Any]]: ...

    @property
    def goal_text(self) -> str: ...

    def oracle_context(self) -> ActionValueOracle: ...

    def render(self) -> str: ...

    def close(self) -> None: ...


INFO_KEYS = ("admissible", "admissible_ids", "success", "steps", "max_steps", "goal",
             "invalid_action", "feedback", "program", "instance")


def conformance_problems(env: TextEnv, info: dict[str, Any]) -> list[str]:
    """What an environment (just reset or stepped, ``info`` its last info) breaks of the
    contract; empty when it conforms. Used by the tests of every adapter."""
    problems = []
    if not isinstance(env, TextEnv):
        problems.append(f"{type(env).__name__} lacks part of the TextEnv protocol")
    problems += [f"info lacks {key!r}" for key in INFO_KEYS if key not in info]
    if problems:
        return problems
    if len(env.templates) != len(env.template_arity):
        problems.append("templates and template_arity differ in length")
    for text, arity in zip(env.templates, env.template_arity, strict=False):
        if text.split().count("OBJ") != arity:
            problems.append(f"template {text!r} does not have {arity} OBJ slots")
    if env.object_vocabulary.names[0] != "":
        problems.append("object id 0 must be the empty slot")
    ids = np.asarray(info["admissible_ids"])
    if ids.shape != (len(info["admissible"]), 3):
        problems.append(f"admissible_ids has shape {ids.shape}, expected "
                        f"({len(info['admissible'])}, 3)")
    if "optimal_length" not in info["instance"]:
        problems.append("info['instance'] lacks 'optimal_length'")
    if list(info["admissible"]) != list(env.admissible_texts):
        problems.append("info['admissible'] differs from env.admissible_texts")
    return problems
