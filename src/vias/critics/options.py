"""The options a user may give a critic (``--critic-option KEY=VALUE``, a sweep's ``[critic]``).

Each kind of critic has its own table of :class:`Option`: the key, its type and range, what it
means, and whether it changes the answers. Options that change the answers (the model's
sampling, the prompt) are part of the cache key and of the run's identity; the others (where
the server is, how long to wait, what it costs) are not, so a cache filled with one server or
one concurrency answers for another.

:func:`check_options` turns raw values (strings from the command line, typed values from a
TOML or YAML file) into typed ones, or raises :class:`CriticOptionError`, one line that names
the bad key or value and lists the valid keys. :func:`constructor_options` maps the checked
options onto the critic's constructor. The API key itself is never an option: ``api_key_env``
names the environment variable that holds it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from vias.critics.base import CriticError
from vias.critics.prompt import FEW_SHOT_SETS

__all__ = [
    "CriticOptionError",
    "Option",
    "answer_options",
    "check_options",
    "constructor_options",
    "describe_options",
    "has_prices",
    "options_of",
    "parse_pairs",
]

HELP_KEY = "help"


class CriticOptionError(CriticError, ValueError):
    """An option that the critic does not know, or a value it cannot take."""


@dataclass(frozen=True)
class Option:
    key: str
    kind: type  # str, int, float or bool
    help: str
    answers: bool  # changes the answers: part of the cache key and of the run's identity
    choices: tuple[str, ...] = ()
    low: float | None = None  # inclusive bounds of a number
    high: float | None = None
    positive: bool = False  # a number > 0
    nullable: bool = False  # "none" allowed (the critic's own default)
    pattern: str | None = None  # a str must match it

    def convert(self, value: Any) -> Any:
        """``value`` as this option's type; ValueError naming what is expected."""
        if self.nullable and (value is None or (isinstance(value, str)
                                                and value.strip().lower() in ("none", ""))):
            return None
        converted = self._typed(value)
        if isinstance(converted, float) and not math.isfinite(converted):
            raise ValueError(self.expected())
        if self.choices and converted not in self.choices:
            raise ValueError(self.expected())
        number = isinstance(converted, int | float) and not isinstance(converted, bool)
        if number and ((self.low is not None and converted < self.low)
                       or (self.high is not None and converted > self.high)
                       or (self.positive and converted <= 0)):
            raise ValueError(self.expected())
        if self.pattern and not re.fullmatch(self.pattern, converted):
            raise ValueError(self.expected())
        return converted

    def _typed(self, value: Any) -> Any:
        text = value.strip() if isinstance(value, str) else None
        if self.kind is bool:
            if isinstance(value, bool):
                return value
            if text is not None and text.lower() in ("true", "yes", "1", "false", "no", "0"):
                return text.lower() in ("true", "yes", "1")
            raise ValueError(self.expected())
        if isinstance(value, bool):
            raise ValueError(self.expected())
        try:
            if self.kind is int:
                if isinstance(value, float) and not value.is_integer():
                    raise ValueError
                return int(text if text is not None else value)
            if self.kind is float:
                return float(text if text is not None else value)
        except (TypeError, ValueError):
            raise ValueError(self.expected()) from None
        if text is None:
            raise ValueError(self.expected())
        return text.lower() if self.choices else text

    def expected(self) -> str:
        if self.choices:
            return "one of " + ", ".join(self.choices)
        if self.kind is bool:
            return "true or false"
        if self.kind is str:
            return _PATTERN_NAMES.get(self.pattern, "a text")
        what = "a whole number" if self.kind is int else "a number"
        if self.positive:
            what += " > 0"
        if self.low is not None and self.high is not None:
            what += f" in [{self.low:g}, {self.high:g}]"
        elif self.low is not None:
            what += f" >= {self.low:g}"
        if self.nullable:
            what += " or none"
        return what


_URL = r"https?://\S+"
_ENV_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_PATTERN_NAMES = {_URL: "an http(s) URL", _ENV_NAME: "a variable name"}

_SAMPLING = (
    Option("mode", str, "json: the few-shot Q-value prompt, one request per observation; "
           "yesno: one request per action, P(yes) from the first token's log-probabilities "
           "(for small local models)", answers=True, choices=("json", "yesno")),
    Option("temperature", float, "sampling temperature (0: the most likely answer)",
           answers=True, low=0.0, high=2.0),
    Option("max_tokens", int, "the most tokens of an answer (none: the server's limit)",
           answers=True, low=1, nullable=True),
    Option("few_shot", str, "the worked examples of the json prompt: paper (the paper's "
           "three household examples; text games get three of their own) or none "
           "(zero-shot)", answers=True, choices=FEW_SHOT_SETS),
)
_REQUESTS = (
    Option("timeout_s", float, "seconds one request may take", answers=False, positive=True),
    Option("max_retries", int, "retries of a failed request (timeouts, 429, 5xx)",
           answers=False, low=0, high=20),
)

OPTIONS: dict[str, tuple[Option, ...]] = {
    "openai": (
        Option("base_url", str, "the server's OpenAI-compatible address, e.g. "
               "http://127.0.0.1:8080/v1 (default: $VIAS_OPENAI_BASE_URL, $OPENAI_BASE_URL, "
               "else https://api.openai.com/v1)", answers=False, pattern=_URL),
        Option("api_key_env", str, "the NAME of the environment variable that holds the API "
               "key (default: VIAS_OPENAI_API_KEY, else OPENAI_API_KEY); servers on local "
               "addresses need none", answers=False, pattern=_ENV_NAME),
        *_SAMPLING,
        Option("max_concurrency", int, "requests in flight at a time (default 4)",
               answers=False, low=1, high=64),
        *_REQUESTS,
        Option("price_input", float, "price per million prompt tokens (your currency; with "
               "price_output; default: vias's approximate USD list prices, 0 for unknown "
               "models and local servers)", answers=False, low=0.0),
        Option("price_output", float, "price per million completion tokens (with "
               "price_input)", answers=False, low=0.0),
    ),
    "llamacpp": (
        *_SAMPLING,
        *_REQUESTS,
        Option("n_ctx", int, "the server's context length in tokens", answers=False, low=256),
        Option("n_threads", int, "the server's CPU threads", answers=False, low=1),
        Option("n_parallel", int, "the server's parallel slots (and requests in flight)",
               answers=False, low=1, high=64),
    ),
    "minilm": (
        Option("tau", float, "softmax temperature of the similarity formula", answers=True,
               positive=True),
        Option("q_lo", float, "the lowest value of the formula", answers=True, low=0.0,
               high=1.0),
        Option("q_hi", float, "the highest value of the formula", answers=True, low=0.0,
               high=1.0),
        Option("obs_weight", float, "weight of the observation beside the goal", answers=True,
               low=0.0),
    ),
    "oracle": (),
    "random": (),
    "constant": (),
}


def _kind(spec: str) -> str:
    from vias.critics.spec import parse_spec

    return parse_spec(spec)[0]


def options_of(spec: str) -> tuple[Option, ...]:
    """The options the critic of ``spec`` takes (CriticUnavailable for an unknown spec)."""
    return OPTIONS[_kind(spec)]


def _valid_keys(spec: str) -> str:
    keys = [o.key for o in options_of(spec)]
    return ", ".join(keys) if keys else "none (this critic takes no options)"


def parse_pairs(pairs: list[str] | tuple[str, ...]) -> dict[str, str]:
    """``["mode=yesno", "temperature=0.2"]`` -> ``{"mode": "yesno", "temperature": "0.2"}``."""
    out: dict[str, str] = {}
    for text in pairs:
        key, sep, value = text.partition("=")
        if not sep or not key.strip():
            raise CriticOptionError(f"--critic-option: expected KEY=VALUE, got {text!r}")
        out[key.strip().lower()] = value.strip()
    return out


def check_options(spec: str, options: Mapping[str, Any] | None) -> dict[str, Any]:
    """The options of ``spec`` converted to their types; :class:`CriticOptionError` for an
    unknown key or a bad value (naming the valid keys)."""
    table = {o.key: o for o in options_of(spec)}
    checked: dict[str, Any] = {}
    for key, value in (options or {}).items():
        option = table.get(str(key))
        if key == "api_key":
            raise CriticOptionError(
                f"critic option api_key: keys are never options (they would end up in "
                f"configs and logs); put the key in an environment variable and name it with "
                f"api_key_env=NAME; valid keys for {spec}: {_valid_keys(spec)}")
        if option is None:
            raise CriticOptionError(f"unknown critic option {key!r} for {spec}; valid keys: "
                                    f"{_valid_keys(spec)}")
        try:
            checked[option.key] = option.convert(value)
        except ValueError as error:
            raise CriticOptionError(f"critic option {key}={value!r} for {spec}: expected "
                                    f"{error}; valid keys: {_valid_keys(spec)}") from None
    if ("price_input" in checked) != ("price_output" in checked):
        raise CriticOptionError(f"critic options price_input and price_output go together "
                                f"(per million prompt and completion tokens) for {spec}")
    low, high = checked.get("q_lo"), checked.get("q_hi")
    if low is not None and high is not None and low > high:
        raise CriticOptionError(f"critic options for {spec}: need q_lo <= q_hi")
    return dict(sorted(checked.items()))


def answer_options(spec: str, options: Mapping[str, Any] | None) -> dict[str, Any]:
    """The checked options that change the answers (for a run's identity)."""
    answers = {o.key for o in options_of(spec) if o.answers}
    return {k: v for k, v in check_options(spec, options).items() if k in answers}


def constructor_options(spec: str, options: Mapping[str, Any] | None) -> dict[str, Any]:
    """The checked options as keyword arguments of the critic's constructor."""
    out = check_options(spec, options)
    if "price_input" in out:
        out["price_per_1m"] = (out.pop("price_input"), out.pop("price_output"))
    return out


def has_prices(spec: str, options: Mapping[str, Any] | None) -> bool:
    """Whether queries of this critic have a known price (a cost budget needs one)."""
    from vias.critics.openai_compat import DEFAULT_BASE_URL, PRICES_PER_1M, is_local_url

    kind = _kind(spec)
    if kind != "openai":
        return False
    checked = check_options(spec, options)
    if "price_input" in checked:
        return True
    if is_local_url(checked.get("base_url", DEFAULT_BASE_URL)):
        return False
    model = spec.partition(":")[2].strip()
    return any(model.startswith(prefix) for prefix in PRICES_PER_1M)


def describe_options(spec: str) -> str:
    """The option table of ``spec``'s critic, one line per key (``--critic-option help=1``)."""
    options = options_of(spec)
    if not options:
        return f"{spec} takes no options"
    lines = [f"options of {spec} (--critic-option KEY=VALUE; * changes the answers and the "
             "cache key):"]
    for option in options:
        mark = "*" if option.answers else " "
        lines.append(f"  {mark} {option.key:<16} {option.expected():<30} {option.help}")
    return "\n".join(lines)
