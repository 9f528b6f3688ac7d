"""A sweep's grid: tasks x methods x critics x seeds (x variants), and where each run lives.

A sweep is given by flags or by a TOML / YAML file with these keys::

    name = "ablation-beta"        # optional: the runs go under OUT/<name>/
    tasks = "all"                 # or a list / comma list of task names
    methods = ["tdqn-vias"]       # "all" (every method), "paper" (the paper's five)
    baselines = ["tdqn"]          # optional: methods run once, without the variants
    critics = ["minilm"]          # critic specs; ignored by methods without a critic
    seeds = "0-9"                 # "0-9", "0,2,5-7", a list, or one number
    steps = 20000
    [overrides]                   # any RunConfig / AgentConfig / ShapingConfig field
    eval_every = 1000
    critic_budget = 5000          # e.g. the most critic queries of each run
    [critic]                      # optional: options of every critic of the grid
    base_url = "http://127.0.0.1:8080/v1"
    mode = "yesno"
    [vary]                        # optional: one run per value (several keys: every combination)
    vas_lambda = [0.0, 0.3, 1.0]

A grid of several sweeps into one folder (other methods with other critics) gives each its
own ``[[part]]`` table: a part's keys replace the top-level ones (``overrides`` are merged,
the part's winning), and the parts run as one job, seed-major across the parts::

    tasks = "all"
    seeds = "0-9"
    [[part]]
    methods = ["paper", "llm-greedy"]
    critics = ["minilm"]
    [[part]]
    methods = ["tdqn-vias", "llm-greedy"]
    critics = ["oracle:0.05", "random"]

Run folders, relative to the sweep's root (OUT, or OUT/<name>)::

    [<variant>/]<task>/<method>/<critic>/seed<N>

``<critic>`` is the spec made safe for a folder name (``oracle:0.2`` -> ``oracle-0.2``) and
``none`` for methods that use no critic; ``<variant>`` is ``field-value`` (``vas_lambda-0.3``,
several joined by ``__``) and ``baseline`` for the baselines of a sweep that varies fields.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import re
import tomllib
import typing
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from vias.agent.config import AgentConfig
from vias.games import check_task, is_registered_task, task_forms
from vias.home.tasks import TASKS
from vias.methods import METHODS, PAPER_METHODS, get_method
from vias.train.config import RunConfig, ShapingConfig, field_type

NO_CRITIC = "none"
BASELINE = "baseline"
FILE_KEYS = ("name", "tasks", "methods", "baselines", "critics", "seeds", "steps", "overrides",
             "vary", "critic")
PART_KEY = "part"  # a file's [[part]] tables: several sweeps into one folder
AXES = ("task", "method", "critic", "seed", "steps",  # set by the grid, not by overrides
        "critic_options")
_NONE_WORDS = ("auto", "none", "default", "null", "")
_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


class SweepError(ValueError):
    """A sweep that cannot be expanded: unknown names, bad seeds, unknown fields."""


# -- names --------------------------------------------------------------------------------
def safe_name(text: Any) -> str:
    """A folder-safe form of a value: ``oracle:0.2`` -> ``oracle-0.2``."""
    if isinstance(text, float) and text.is_integer():
        text = f"{text:.1f}"
    name = _SAFE.sub("-", str(text)).strip("-")
    return name or "empty"


def critic_folder(critic: str | None) -> str:
    return NO_CRITIC if critic is None else safe_name(critic)


def variant_label(variant: Sequence[tuple[str, Any]]) -> str:
    """``vas_lambda-0.3``; ``""`` for no variant."""
    return "__".join(f"{name}-{safe_name(_show(value))}" for name, value in variant)


def variant_title(variant: Sequence[tuple[str, Any]]) -> str:
    """``vas_lambda=0.3`` (for tables and legends)."""
    return ", ".join(f"{name}={_show(value)}" for name, value in variant)


def _show(value: Any) -> str:
    if value is None:
        return "auto"
    if isinstance(value, bool):
        return str(value).lower()
    return str(value)


# -- seeds --------------------------------------------------------------------------------
def parse_seeds(value: Any) -> list[int]:
    """``"0-9"``, ``"0,2,5-7"``, ``[0, 1]`` or ``3`` (the single seed 3) -> sorted unique seeds."""
    if isinstance(value, bool):
        raise SweepError(f"seeds: expected numbers or ranges, got {value!r}")
    if isinstance(value, int):
        items: list[Any] = [value]
    elif isinstance(value, str):
        items = [part.strip() for part in value.split(",") if part.strip()]
    elif isinstance(value, Iterable):
        items = list(value)
    else:
        raise SweepError(f"seeds: expected numbers or ranges, got {value!r}")
    seeds: set[int] = set()
    for item in items:
        if isinstance(item, bool):
            raise SweepError(f"seeds: bad seed {item!r}")
        if isinstance(item, int):
            seeds.add(item)
            continue
        text = str(item).strip()
        match = re.fullmatch(r"(\d+)\s*-\s*(\d+)", text)
        if match:
            low, high = int(match[1]), int(match[2])
            if high < low:
                raise SweepError(f"seeds: empty range {text!r}")
            seeds.update(range(low, high + 1))
        elif text.isdigit():
            seeds.add(int(text))
        else:
            raise SweepError(f"seeds: bad seed or range {text!r} (use e.g. 0-9 or 0,3,5-7)")
    if not seeds:
        raise SweepError("seeds: no seed given")
    if min(seeds) < 0:
        raise SweepError("seeds must be >= 0")
    return sorted(seeds)


def format_seeds(seeds: Sequence[int]) -> str:
    """[0, 1, 2, 5] -> ``"0-2,5"`` (the inverse of ``parse_seeds``)."""
    parts, ordered = [], sorted(set(seeds))
    for _, group in itertools.groupby(enumerate(ordered), key=lambda p: p[1] - p[0]):
        values = [v for _, v in group]
        parts.append(str(values[0]) if len(values) == 1 else f"{values[0]}-{values[-1]}")
    return ",".join(parts)


# -- names of tasks, methods, critics ----------------------------------------------------
def _as_list(value: Any, what: str) -> list[str]:
    if value is None:
        return []
    if isinstance(value, str):
        items = [part.strip() for part in value.split(",")]
    elif isinstance(value, Iterable):
        items = [str(part).strip() for part in value]
    else:
        raise SweepError(f"{what}: expected a list or a comma-separated string, got {value!r}")
    return [item for item in items if item]


def parse_tasks(value: Any) -> list[str]:
    items = _as_list(value, "tasks")
    if items == ["all"]:
        return list(TASKS)
    unknown = [t for t in items if not is_registered_task(t)]
    if unknown:
        raise SweepError(f"unknown task(s) {', '.join(unknown)}: use all, or one of "
                         f"{', '.join(task_forms())}")
    for task in items:
        try:
            check_task(task)
        except ValueError as error:
            raise SweepError(str(error)) from None
    if not items:
        raise SweepError("tasks: no task given")
    return list(dict.fromkeys(items))


def parse_methods(value: Any, what: str = "methods", allow_empty: bool = False) -> list[str]:
    items = _as_list(value, what)
    expanded: list[str] = []
    for item in items:
        if item == "all":
            expanded += list(METHODS)
        elif item == "paper":
            expanded += list(PAPER_METHODS)
        elif item in METHODS:
            expanded.append(item)
        else:
            raise SweepError(
                f"unknown method {item!r}: use all, paper or {', '.join(METHODS)}"
            )
    if not expanded and not allow_empty:
        raise SweepError(f"{what}: no method given")
    return list(dict.fromkeys(expanded))


def parse_critics(value: Any) -> list[str]:
    from vias.critics.base import CriticError
    from vias.critics.spec import parse_spec

    items = _as_list(value, "critics")
    for spec in items:
        try:
            parse_spec(spec)
        except CriticError as error:
            raise SweepError(str(error)) from None
    return list(dict.fromkeys(items))


def is_language_model(critic: str | None) -> bool:
    """Whether a critic spec names a language model (the oracle is a planner stand-in, the
    random critic a floor, the constant critic a control)."""
    if critic is None:
        return False
    return critic.strip().partition(":")[0].lower() not in ("oracle", "random", "constant")


# -- config fields --------------------------------------------------------------------------
def _field_table() -> dict[str, tuple[str | None, type, bool]]:
    """field name -> (section: None / "agent" / "shaping", type, None allowed)."""
    table: dict[str, tuple[str | None, type, bool]] = {}
    for section, cls in ((None, RunConfig), ("agent", AgentConfig), ("shaping", ShapingConfig)):
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            kind, optional = field_type(hints[f.name])
            if dataclasses.is_dataclass(kind):
                continue
            table.setdefault(f.name, (section, kind, optional))
    return table




FIELDS = _field_table()


def coerce_field(name: str, value: Any) -> Any:
    """``value`` converted to the type of config field ``name`` (SweepError if it cannot be)."""
    if name == "critic_options":
        raise SweepError("critic options go in the [critic] table or --critic-option "
                         "KEY=VALUE, not in overrides")
    if name in AXES:
        raise SweepError(f"{name} is set by the sweep grid (tasks, methods, critics, seeds, "
                         "steps), not by overrides")
    if name not in FIELDS:
        raise SweepError(f"unknown config field {name!r} (fields of RunConfig, AgentConfig, "
                         "ShapingConfig)")
    _, kind, optional = FIELDS[name]
    if optional and (value is None or (isinstance(value, str) and value.lower() in _NONE_WORDS)):
        return None
    try:
        if kind is bool:
            if isinstance(value, str) and value.lower() in ("true", "false", "yes", "no"):
                return value.lower() in ("true", "yes")
            if not isinstance(value, bool):
                raise TypeError
            return value
        if kind is int:
            if isinstance(value, bool):
                raise TypeError
            if isinstance(value, float) and not value.is_integer():
                raise TypeError
            return int(value)
        if kind is float:
            if isinstance(value, bool):
                raise TypeError
            return float(value)
        if kind is str:
            if not isinstance(value, str | int | float) or isinstance(value, bool):
                raise TypeError
            return str(value)
    except (TypeError, ValueError):
        pass
    else:
        return value
    raise SweepError(f"{name}: expected {kind.__name__}, got {value!r}")


def flatten_overrides(overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    """Flat ``{field: value}`` from flat keys and/or ``agent`` / ``shaping`` sub-tables."""
    flat: dict[str, Any] = {}
    for key, value in (overrides or {}).items():
        if key in ("agent", "shaping") and isinstance(value, Mapping):
            for sub, subvalue in value.items():
                if FIELDS.get(sub, (None,))[0] != key:
                    raise SweepError(f"overrides.{key}: unknown field {sub!r}")
                flat[sub] = coerce_field(sub, subvalue)
        else:
            flat[key] = coerce_field(key, value)
    return flat


def parse_critic_options(critics: Sequence[str], options: Any) -> dict[str, Any]:
    """The ``[critic]`` table, checked against every critic of the grid."""
    from vias.critics.base import CriticError
    from vias.critics.options import check_options

    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise SweepError(f"critic: expected a table of critic options, got {options!r}")
    checked: dict[str, Any] = dict(options)
    for spec in critics:
        try:
            checked = {**checked, **check_options(spec, options)}
        except CriticError as error:
            raise SweepError(f"[critic] table: {error}") from None
    return dict(sorted(checked.items()))


def build_config(
    task: str, method: str, critic: str, seed: int, steps: int, overrides: Mapping[str, Any],
    critic_options: Mapping[str, Any] | None = None,
) -> RunConfig:
    data = RunConfig(task=task, method=method, critic=critic, seed=seed, steps=steps,
                     critic_options=dict(critic_options or {})).to_dict()
    for name, value in overrides.items():
        section = FIELDS[name][0]
        (data if section is None else data[section])[name] = value
    try:
        return RunConfig.from_dict(data)
    except (TypeError, ValueError) as error:
        raise SweepError(f"bad overrides: {error}") from None


# -- the grid -------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its config and its folder relative to the sweep's root."""

    task: str
    method: str
    critic: str | None  # None: the method uses no critic
    seed: int
    variant: tuple[tuple[str, Any], ...]
    baseline: bool
    config: RunConfig = field(compare=False, hash=False)

    @property
    def path(self) -> str:
        parts = []
        if self.baseline:
            parts.append(BASELINE)
        elif self.variant:
            parts.append(variant_label(self.variant))
        parts += [safe_name(self.task), self.method, critic_folder(self.critic), f"seed{self.seed}"]
        return "/".join(parts)

    def describe(self) -> dict[str, Any]:
        return {
            "path": self.path,
            "task": self.task,
            "method": self.method,
            "critic": self.critic,
            "seed": self.seed,
            "variant": {name: value for name, value in self.variant},
            "baseline": self.baseline,
        }


@dataclass
class SweepSpec:
    tasks: list[str] = field(default_factory=lambda: list(TASKS))
    methods: list[str] = field(default_factory=lambda: list(PAPER_METHODS))
    critics: list[str] = field(default_factory=lambda: ["minilm"])
    seeds: list[int] = field(default_factory=lambda: list(range(10)))
    steps: int = RunConfig.steps
    overrides: dict[str, Any] = field(default_factory=dict)
    vary: dict[str, list[Any]] = field(default_factory=dict)
    baselines: list[str] = field(default_factory=list)
    name: str | None = None
    critic_options: dict[str, Any] = field(default_factory=dict)  # the file's [critic] table

    @classmethod
    def create(
        cls,
        tasks: Any = "all",
        methods: Any = "paper",
        critics: Any = "minilm",
        seeds: Any = "0-9",
        steps: Any = None,
        overrides: Mapping[str, Any] | None = None,
        vary: Mapping[str, Any] | None = None,
        baselines: Any = None,
        name: str | None = None,
        critic: Mapping[str, Any] | None = None,
    ) -> SweepSpec:
        """A spec from loose values (strings, lists), checked and normalised (``critic``: the
        options of every critic of the grid)."""
        critic_specs = parse_critics(critics)
        spec = cls(
            tasks=parse_tasks(tasks),
            methods=parse_methods(methods),
            critics=critic_specs,
            critic_options=parse_critic_options(critic_specs, critic),
            seeds=parse_seeds(seeds),
            steps=RunConfig.steps if steps is None else _steps(steps),
            overrides=flatten_overrides(overrides),
            vary=_parse_vary(vary),
            baselines=parse_methods(baselines, "baselines", allow_empty=True),
            name=_name(name),
        )
        spec.expand()  # raises SweepError now rather than during the sweep
        return spec

    # -- serialisation ----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {
            "tasks": list(self.tasks),
            "methods": list(self.methods),
            "critics": list(self.critics),
            "seeds": format_seeds(self.seeds),
            "steps": self.steps,
            "overrides": dict(self.overrides),
        }
        if self.vary:
            data["vary"] = {k: list(v) for k, v in self.vary.items()}
        if self.baselines:
            data["baselines"] = list(self.baselines)
        if self.name:
            data["name"] = self.name
        if self.critic_options:
            data["critic"] = dict(self.critic_options)
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SweepSpec:
        unknown = sorted(set(data) - set(FILE_KEYS))
        if unknown:
            raise SweepError(f"unknown sweep key(s) {', '.join(unknown)}; known: "
                             f"{', '.join(FILE_KEYS)}")
        defaults = {"tasks": "all", "methods": "paper", "critics": "minilm", "seeds": "0-9"}
        return cls.create(**{**defaults, **dict(data)})

    def command(self, out: str | Path) -> str:
        """A ``vias sweep`` command line that runs exactly this grid into ``out``."""
        import shlex

        words = ["vias", "sweep", "--tasks", ",".join(self.tasks), "--methods",
                 ",".join(self.methods), "--critics", ",".join(self.critics), "--seeds",
                 format_seeds(self.seeds), "--steps", str(self.steps)]
        for name, value in self.overrides.items():
            words += ["--set", f"{name}={_show(value)}"]
        for name, values in self.vary.items():
            words += ["--vary", f"{name}={','.join(_show(v) for v in values)}"]
        for key, value in self.critic_options.items():
            words += ["--critic-option", f"{key}={_show(value)}"]
        if self.baselines:
            words += ["--baselines", ",".join(self.baselines)]
        if self.name:
            words += ["--name", self.name]
        words += ["--out", str(out)]
        return shlex.join(words)

    # -- expansion --------------------------------------------------------------------------
    def variants(self) -> list[tuple[tuple[str, Any], ...]]:
        if not self.vary:
            return [()]
        names = list(self.vary)
        return [tuple(zip(names, values, strict=True))
                for values in itertools.product(*(self.vary[n] for n in names))]

    def expand(self) -> list[RunSpec]:
        """Every run of the grid, seed-major (all methods of seed 0 first), no duplicates."""
        runs: list[RunSpec] = []
        seen: dict[str, RunSpec] = {}
        plans: list[tuple[str, tuple, bool]] = [
            (m, v, False) for v in self.variants() for m in self.methods
        ]
        if self.vary:
            plans += [(m, (), True) for m in self.baselines]
        elif self.baselines:
            plans += [(m, (), False) for m in self.baselines if m not in self.methods]
        for seed in self.seeds:
            for task in self.tasks:
                for method, variant, baseline in plans:
                    uses_critic = get_method(method).uses_critic
                    if uses_critic and not self.critics:
                        raise SweepError(f"method {method} needs a critic: give critics")
                    for critic in self.critics if uses_critic else [None]:
                        overrides = dict(self.overrides)
                        overrides.update(dict(variant))
                        config = build_config(
                            task, method, critic or (self.critics or ["minilm"])[0], seed,
                            self.steps, overrides, self.critic_options if critic else None,
                        )
                        run = RunSpec(task, method, critic, seed, variant, baseline, config)
                        if run.path in seen:
                            if seen[run.path] != run:
                                raise SweepError(f"two runs of the grid share the folder "
                                                 f"{run.path}; use distinct critic names")
                            continue
                        seen[run.path] = run
                        runs.append(run)
        return runs


def expand_parts(parts: Sequence[SweepSpec]) -> list[RunSpec]:
    """Every run of several sweeps into one folder, seed-major across the parts (seed 0 of
    every part first: a grid stopped after some hours holds whole seeds); a run that two
    parts share is run once."""
    seen: dict[str, RunSpec] = {}
    expanded = [part.expand() for part in parts]
    for seed in sorted({seed for part in parts for seed in part.seeds}):
        for runs in expanded:
            for run in runs:
                if run.seed != seed:
                    continue
                if run.path in seen and seen[run.path].config.identity() != run.config.identity():
                    raise SweepError(f"two parts of the grid give {run.path} different configs")
                seen.setdefault(run.path, run)
    return list(seen.values())


def _steps(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | str):
        raise SweepError(f"steps: expected a whole number, got {value!r}")
    try:
        steps = int(str(value).replace("_", ""))
    except ValueError:
        raise SweepError(f"steps: expected a whole number, got {value!r}") from None
    if steps < 0:
        raise SweepError("steps must be >= 0")
    return steps


def _parse_vary(vary: Mapping[str, Any] | None) -> dict[str, list[Any]]:
    parsed: dict[str, list[Any]] = {}
    for name, values in (vary or {}).items():
        if isinstance(values, str) or not isinstance(values, Sequence):
            values = [values]
        if not values:
            raise SweepError(f"vary.{name}: no value given")
        coerced = [coerce_field(name, v) for v in values]
        parsed[name] = list(dict.fromkeys(coerced))
    return parsed


def _name(name: Any) -> str | None:
    if name is None or name == "":
        return None
    if not isinstance(name, str) or safe_name(name) != name:
        raise SweepError(f"name: use letters, digits, '.', '_' and '-' only, got {name!r}")
    return name


# -- files ----------------------------------------------------------------------------------
def shipped_configs() -> dict[str, Path]:
    """The sweep configs that ship with vias (``ablation-beta`` -> its TOML file)."""
    folder = resources.files("vias.experiments") / "configs"
    found = {}
    for entry in folder.iterdir():
        if entry.name.endswith((".toml", ".yaml", ".yml")):
            found[entry.name.rsplit(".", 1)[0]] = Path(str(entry))
    return dict(sorted(found.items()))


def resolve_config_path(name: str | Path) -> Path:
    """A sweep file: a path, or the name of a shipped config (``ablation-beta``)."""
    path = Path(name)
    if path.is_file():
        return path
    shipped = shipped_configs()
    if str(name) in shipped:
        return shipped[str(name)]
    raise SweepError(
        f"sweep config {str(name)!r} not found (a TOML/YAML file, or one of the shipped "
        f"configs: {', '.join(shipped)})"
    )


def read_sweep_file(path: str | Path) -> dict[str, Any]:
    """The raw mapping of a TOML or YAML sweep file."""
    path = resolve_config_path(path)
    text = path.read_text(encoding="utf-8")
    suffix = path.suffix.lower()
    try:
        if suffix == ".toml":
            data = tomllib.loads(text)
        elif suffix in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text) or {}
        elif suffix == ".json":
            data = json.loads(text)
        else:
            raise SweepError(f"{path}: use a .toml, .yaml or .json sweep file")
    except SweepError:
        raise
    except Exception as error:  # tomllib / yaml / json parse errors
        raise SweepError(f"{path}: {error}") from None
    if not isinstance(data, dict):
        raise SweepError(f"{path}: expected a mapping of sweep keys")
    return data


def part_mappings(data: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The sweep mapping of each ``[[part]]`` of a file's mapping (the mapping itself when it
    has no parts): the part's keys over the top-level ones, ``overrides`` merged."""
    if PART_KEY not in data:
        return [dict(data)]
    parts = data[PART_KEY]
    if (not isinstance(parts, list) or not parts
            or not all(isinstance(part, Mapping) for part in parts)):
        raise SweepError(f"{PART_KEY}: expected a list of tables ([[{PART_KEY}]] in TOML)")
    shared = {key: value for key, value in data.items() if key != PART_KEY}
    mappings = []
    for number, part in enumerate(parts, 1):
        if "name" in part:
            raise SweepError(f"{PART_KEY} {number}: name belongs at the top level (every part "
                             "runs into the same folder)")
        merged = {**shared, **part}
        if "overrides" in shared or "overrides" in part:
            merged["overrides"] = {**(shared.get("overrides") or {}),
                                   **(part.get("overrides") or {})}
        mappings.append(merged)
    return mappings


def sweep_parts(data: Mapping[str, Any]) -> list[SweepSpec]:
    """The sweeps of a file's mapping, one per ``[[part]]`` (checked to share no folder with
    another config)."""
    parts = [SweepSpec.from_dict(mapping) for mapping in part_mappings(data)]
    expand_parts(parts)
    return parts


def _in_file(path: str | Path, error: SweepError) -> SweepError:
    message = str(error)
    return SweepError(message if message.startswith(str(path)) else f"{path}: {message}")


def load_sweep_parts(path: str | Path) -> list[SweepSpec]:
    """The sweeps of a file: one, or one per ``[[part]]``."""
    try:
        return sweep_parts(read_sweep_file(path))
    except SweepError as error:
        raise _in_file(path, error) from None


def load_sweep_file(path: str | Path) -> SweepSpec:
    """The sweep of a file of one sweep (a file of several parts: ``load_sweep_parts``)."""
    parts = load_sweep_parts(path)
    if len(parts) > 1:
        raise SweepError(f"{path}: holds {len(parts)} sweeps ([[{PART_KEY}]]); read it with "
                         "load_sweep_parts")
    return parts[0]
