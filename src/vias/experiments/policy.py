"""A learned policy outside training: choose actions for given text, export programs.

``LoadedPolicy.from_run(folder)`` loads the checkpoint of a run folder (networks, tokenizer,
config) and answers ``act(goal, observation, admissible)`` with the greedy action, its Q and
the Q of every alternative, as the policy acted in evaluation.

Actions given as text are mapped to the agent's id triples with the vocabulary of the
run's environment (``HouseholdEnv`` of its task and scene): the text must be a template
(``walk to OBJ``, ``grab OBJ``, ``put OBJ on OBJ``, ...) whose ``OBJ`` slots are object
names the environment knows (``the plate``, ``the plate 2``, ``the kitchen``; the article is
optional), exactly as the environment renders admissible actions.

For a robot (the paper's Section 5.6), a *skill map* renames actions into the robot's
skills, ``{"walk to": "move to"}``: keys are the words of a template before its first
object (``walk to``, ``grab``, ``put``, ``switch on``, ...) or a VirtualHome verb (``walk``,
``putback``, ``switchon``, ...). The skill words are also accepted in requests (in the
admissible actions and the observation) and read back as the template's words, so a robot
that describes its own moves as "move to" still talks to the policy in its training words.

``greedy_episode`` plays the policy on an environment instance and ``program_text``
writes it as a VirtualHome program, one line per step (``[walk] <kitchentable> (226)``)
after ``#`` comment lines; ``replay_program`` executes such a program in the environment.
"""

from __future__ import annotations

import dataclasses
import json
import re
import threading
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vias.home.actions import TEMPLATES
from vias.home.text import observation_text

PROGRAM_LINE = re.compile(r"^\[\w+\]( <[\w ]+> \(\d+\))*$")
PROGRAM_LINE_NAMES = re.compile(r"^\[\w+\]( <[\w ]+>( \(\d+\))?)*$")
ARTICLES = ("the", "a", "an", "some")
_NUMBERED = re.compile(r"^(.*\S) (\d+)$")


class PolicyError(ValueError):
    """A request the policy cannot answer: the message says what to fix."""


def template_prefix(index: int) -> str:
    """The words of a template before its first object: ``put OBJ on OBJ`` -> ``put``."""
    words = TEMPLATES[index].text.split()
    head = words[: words.index("OBJ")] if "OBJ" in words else words
    return " ".join(head)


def class_of(name: str) -> str:
    """The class of a display name: ``plate 2`` -> ``plate``."""
    match = _NUMBERED.match(name)
    return match[1] if match else name


# -- skill maps -------------------------------------------------------------------------
@dataclass
class SkillMap:
    """Renames template words into a robot's skill names."""

    names: dict[str, str] = field(default_factory=dict)  # key (prefix or verb) -> skill name

    def __post_init__(self):
        valid = _skill_keys()
        unknown = sorted(k for k in self.names if k not in valid)
        if unknown:
            raise PolicyError(
                f"skill map: unknown key(s) {', '.join(map(repr, unknown))}; keys are template "
                f"words ({', '.join(sorted({template_prefix(i) for i in range(len(TEMPLATES))}))})"
                f" or VirtualHome verbs ({', '.join(t.verb for t in TEMPLATES)})"
            )
        for key, value in self.names.items():
            if not isinstance(value, str) or not value.strip():
                raise PolicyError(f"skill map: {key!r} must map to a non-empty skill name")

    @classmethod
    def load(cls, path: str | Path) -> SkillMap:
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as error:
            raise PolicyError(f"skill map {path}: {error.strerror or error}") from None
        toml = path.suffix.lower() == ".toml"
        try:
            data = tomllib.loads(text) if toml else json.loads(text)
        except (ValueError, tomllib.TOMLDecodeError) as error:
            raise PolicyError(
                f"skill map {path}: not valid {'TOML' if toml else 'JSON'} ({error}); a skill "
                'map is a JSON (or .toml) mapping such as {"walk to": "move to"}'
            ) from None
        if not isinstance(data, dict):
            raise PolicyError(f"skill map {path}: expected a mapping such as "
                              '{"walk to": "move to"}')
        return cls({str(k).strip().lower(): v for k, v in data.items()})

    def skill_name(self, template: int) -> str:
        verb, prefix = TEMPLATES[template].verb, template_prefix(template)
        return self.names.get(verb) or self.names.get(prefix) or prefix

    def rename(self, template: int, text: str) -> str:
        """The action text with the template's words replaced by the skill name."""
        prefix = template_prefix(template)
        rest = text[len(prefix):] if text.startswith(prefix) else text
        return self.skill_name(template) + rest

    def to_template_words(self, text: str) -> str:
        """The inverse renaming, for text that uses the skill names."""
        for template in range(len(TEMPLATES)):
            skill, prefix = self.skill_name(template), template_prefix(template)
            if skill != prefix:
                text = re.sub(rf"\b{re.escape(skill)}\b", prefix, text, flags=re.IGNORECASE)
        return text


def _skill_keys() -> set[str]:
    keys = {template_prefix(i) for i in range(len(TEMPLATES))}
    return keys | {t.verb for t in TEMPLATES}


# -- text to ids ------------------------------------------------------------------------
class ActionParser:
    """Maps action texts to (template, arg0, arg1) ids over an environment's vocabulary."""

    def __init__(self, object_names: Sequence[str], vocabulary_words: Sequence[str]):
        self.object_ids = {name: k for k, name in enumerate(object_names) if name}
        self.words = set(vocabulary_words)
        self.templates = [(k, t.text.split()) for k, t in enumerate(TEMPLATES)]

    def parse(self, text: str) -> tuple[int, int, int]:
        words = " ".join(str(text).lower().split()).split()
        for index, pattern in self.templates:
            ids = self._match(pattern, words)
            if ids is not None:
                return (index, *ids)
        raise PolicyError(self._explain(text, words))

    def _match(self, pattern: list[str], words: list[str]) -> tuple[int, int] | None:
        slots: list[int] = []

        def walk(p: int, w: int) -> bool:
            if p == len(pattern):
                return w == len(words)
            token = pattern[p]
            if token != "OBJ":
                return w < len(words) and words[w] == token and walk(p + 1, w + 1)
            start = w + 1 if w < len(words) and words[w] in ARTICLES else w
            for stop in range(len(words), start, -1):
                name = " ".join(words[start:stop])
                if name in self.object_ids:
                    slots.append(self.object_ids[name])
                    if walk(p + 1, stop):
                        return True
                    slots.pop()
            if start != w:  # an object may itself begin with an article-like word
                for stop in range(len(words), w, -1):
                    name = " ".join(words[w:stop])
                    if name in self.object_ids:
                        slots.append(self.object_ids[name])
                        if walk(p + 1, stop):
                            return True
                        slots.pop()
            return False

        if not walk(0, 0):
            return None
        slots += [0, 0]
        return slots[0], slots[1]

    def _explain(self, text: str, words: list[str]) -> str:
        if not words:
            return "an admissible action is empty"
        unknown = [w for w in words if w not in self.words and not w.isdigit()]
        if unknown:
            return (f"unknown action word(s) {', '.join(map(repr, dict.fromkeys(unknown)))} in "
                    f"{text!r}: not in the policy's vocabulary")
        return (f"cannot read {text!r} as an action: use a template ("
                + "; ".join(t.text for t in TEMPLATES)
                + ") with object names the environment knows")


# -- the policy -------------------------------------------------------------------------
@dataclass
class Decision:
    index: int
    action: str
    q: float
    ids: tuple[int, int, int]
    order: list[int]  # every admissible index, best first
    values: np.ndarray


class LoadedPolicy:
    """The greedy policy of a run's checkpoint, for one environment vocabulary."""

    def __init__(self, folder: str | Path, *, task: str | None = None, split: str = "test",
                 scene: str | None = None, device: str | None = None):
        from vias.agent import Tokenizer, torch_setup
        from vias.home.env import HouseholdEnv
        from vias.methods import get_method
        from vias.train.build import build_learner
        from vias.train.config import RunConfig
        from vias.train.folder import RunFolder

        run = RunFolder(folder)
        if not run.has_checkpoint:
            raise PolicyError(f"{folder} holds no checkpoint (train a run there first)")
        saved = run.load_checkpoint()  # CheckpointError when none can be read
        self.folder = Path(folder)
        self.config = RunConfig.from_dict(saved["config"])
        self.step = int(saved["step"])
        if not get_method(self.config.method).learns:
            raise PolicyError(f"{folder} is a {self.config.method} run: it learns no policy")
        torch_setup(1)
        self.task = task or self.config.task
        self.env = HouseholdEnv(self.task, split=split, scene=scene or self.config.scene,
                                protocol=self.config.protocol, home_seed=self.config.home_seed)
        self.tokenizer = Tokenizer.from_dict(saved["tokenizer"])
        agent = self.config.agent
        if device is not None:  # serve where asked, whatever device the run trained on
            agent = dataclasses.replace(agent, device=device)
        self.learner = build_learner(agent, self.tokenizer, self.env)
        self.learner.load_state_dict(saved["learner"])
        self.parser = ActionParser(self.env.object_vocabulary.names,
                                   self.env.vocabulary_words())
        self._lock = threading.Lock()

    @classmethod
    def from_run(cls, folder: str | Path, **kwargs) -> LoadedPolicy:
        return cls(folder, **kwargs)

    def describe(self) -> dict[str, Any]:
        return {"run": str(self.folder), "task": self.task, "method": self.config.method,
                "critic": self.config.critic if self.config.uses_critic else None,
                "seed": self.config.seed, "step": self.step}

    def decide(self, observation: str, admissible: Sequence[str],
               admissible_ids: np.ndarray) -> Decision:
        tokens = self.tokenizer.encode(observation)
        with self._lock:
            values = np.asarray(self.learner.policy_q_values([tokens], [admissible_ids])[0],
                                dtype=float)
        order = [int(k) for k in np.argsort(-values, kind="stable")]
        best = order[0]
        ids = tuple(int(x) for x in admissible_ids[best])
        return Decision(best, admissible[best], float(values[best]), ids, order, values)

    def ids_of(self, texts: Sequence[str], skills: SkillMap | None = None) -> np.ndarray:
        rows = []
        for text in texts:
            try:
                rows.append(self.parser.parse(text))
            except PolicyError:
                if skills is None or not skills.names:
                    raise
                rows.append(self.parser.parse(skills.to_template_words(text)))
        return np.array(rows, dtype=np.int64).reshape(-1, 3)

    def check_ids(self, ids: Any, count: int) -> np.ndarray:
        try:
            array = np.array(ids, dtype=np.int64)
        except (TypeError, ValueError, OverflowError):
            raise PolicyError("admissible_ids must be a list of [template, arg0, arg1] "
                              "integer triples") from None
        if array.shape != (count, 3):
            raise PolicyError(f"admissible_ids must hold {count} triples (one per admissible "
                              f"action), got shape {list(array.shape)}")
        templates, objects = len(self.env.templates), len(self.env.object_vocabulary)
        if (array[:, 0] < 0).any() or (array[:, 0] >= templates).any():
            raise PolicyError(f"admissible_ids: template ids must be in 0..{templates - 1}")
        if (array[:, 1:] < 0).any() or (array[:, 1:] >= objects).any():
            raise PolicyError(f"admissible_ids: object ids must be in 0..{objects - 1}")
        return array


def compose_observation(goal: str, observation: str, previous_action: str | None = None) -> str:
    """The observation text the agent was trained on, from a goal and a description."""
    observation = " ".join(observation.split())
    if observation.lower().startswith("goal:"):
        return observation
    goal = " ".join(goal.split())
    if goal and goal[-1] not in ".!?":
        goal += "."
    if observation.lower().startswith("obs:"):
        observation = observation[4:].strip()
    if "previous action:" in observation.lower():
        return f"Goal: {goal} Obs: {observation}"
    return observation_text(goal, observation, previous_action)


def program_line(template: int, names: Sequence[str], objects: Mapping[str, int] | None) -> str:
    """``[putback] <plate> (257) <kitchentable> (226)``; names only where no id is known."""
    parts = [f"[{TEMPLATES[template].verb}]"]
    for name in names:
        node = None
        if objects:
            node = objects.get(name, objects.get(class_of(name)))
        parts.append(f"<{class_of(name)}> ({int(node)})" if node is not None else f"<{name}>")
    return " ".join(parts)


def action_names(policy: LoadedPolicy, ids: Sequence[int]) -> list[str]:
    names = policy.env.object_vocabulary.names
    arity = TEMPLATES[ids[0]].arity
    return [names[i] for i in ids[1 : 1 + arity]]


# -- episodes and programs --------------------------------------------------------------
@dataclass
class Episode:
    task: str
    split: str
    seed: int
    goal: str
    success: bool
    steps: int
    optimal_length: int
    actions: list[str]
    lines: list[str]
    protocol: str = "heldout"
    home_seed: int = 0


def greedy_episode(policy: LoadedPolicy, seed: int) -> Episode:
    env = policy.env
    observation, info = env.reset(options={"instance_seed": seed})
    actions, lines = [], []
    done = False
    while not done:
        decision = policy.decide(observation, info["admissible"], info["admissible_ids"])
        observation, _, terminated, truncated, info = env.step(decision.action)
        actions.append(decision.action)
        lines.append(info["program"])
        done = terminated or truncated
    return Episode(policy.task, env.split, seed, info["goal"], bool(info["success"]),
                   int(info["steps"]), int(info["instance"]["optimal_length"]), actions, lines,
                   env.protocol, env.home_seed)


def program_text(episode: Episode, source: str = "") -> str:
    from vias.home.tasks import get_task

    outcome = "yes" if episode.success else "no"
    header = [
        f"# vias export{f' of {source}' if source else ''}",
        f"# task: {get_task(episode.task).title} ({episode.task}), {episode.split} instance "
        f"{episode.seed}",
        f"# protocol: {episode.protocol}"
        + (f" (home seed {episode.home_seed})" if episode.protocol == "paper" else ""),
        f"# goal: {episode.goal}",
        f"# success: {outcome} after {episode.steps} steps (optimal {episode.optimal_length})",
    ]
    return "\n".join([*header, *episode.lines]) + "\n"


def parse_program(text: str) -> tuple[dict[str, str], list[str]]:
    """(header fields, program lines) of an exported program."""
    header, lines = {}, []
    for raw in text.splitlines():
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            key, _, value = line[1:].strip().partition(":")
            if value:
                header[key.strip()] = value.strip()
            continue
        lines.append(line)
    return header, lines


def replay_program(env, seed: int, lines: Sequence[str]) -> tuple[bool, int]:
    """Execute program lines in ``env`` from instance ``seed``: (success, steps)."""
    _, info = env.reset(options={"instance_seed": seed})
    for number, line in enumerate(lines, start=1):
        world = env.instance.world
        scripts = [world.action_script(action) for action in env.admissible]
        if line not in scripts:
            raise PolicyError(f"program line {number} ({line!r}) is not possible at that point")
        _, _, terminated, truncated, info = env.step(env.admissible_texts[scripts.index(line)])
        if terminated or truncated:
            if number != len(lines):
                raise PolicyError(f"the episode ended at line {number} of {len(lines)}")
            break
    return bool(info["success"]), int(info["steps"])
