"""Critic spec strings: ``make_critic("openai:gpt-4o")``.

Valid forms:

* ``minilm`` - the embedded sentence-embedding critic (offline, CPU).
* ``openai:MODEL`` - any OpenAI-compatible chat server (``openai:gpt-4o``,
  ``openai:gemini-2.0-flash`` with Gemini's base URL, ``openai:llama3`` on Ollama).
* ``llamacpp`` / ``llamacpp:PATH.gguf`` - a llama.cpp server started by vias.
* ``oracle`` / ``oracle:SIGMA`` - the planner's exact Q* with Gaussian noise of
  standard deviation SIGMA (not a language model).
* ``random`` - uniform-random values in [0, 1] (not a language model): the floor of
  critic quality.
* ``constant:C`` - the value C in [0, 1] for every action (not a language model): a
  control that ranks nothing, to tell a critic's level apart from its knowledge.

Every critic made here is wrapped by the answer cache
(:class:`~vias.critics.cache.CachedCritic`). Unless ``offline`` or ``check=False``,
:meth:`~vias.critics.base.Critic.check` runs before the critic is returned, so an
unreachable server or a missing key fails here rather than during training.
"""

from __future__ import annotations

import importlib
import inspect
import os
from collections.abc import Callable
from typing import Any

from vias.critics.base import Critic, CriticError, CriticUnavailable
from vias.critics.budget import QueryBudget
from vias.critics.cache import CachedCritic, CriticCache

__all__ = ["SPEC_FORMS", "make_critic", "make_inner_critic", "parse_spec"]

SPEC_FORMS = ("minilm", "openai:MODEL", "llamacpp", "llamacpp:PATH.gguf", "oracle", "oracle:SIGMA",
              "random", "constant:C")


def _forms() -> str:
    return ", ".join(SPEC_FORMS)


def parse_spec(spec: str) -> tuple[str, str]:
    """``(kind, argument)`` of a spec string; :class:`CriticUnavailable` if malformed."""
    if not isinstance(spec, str) or not spec.strip():
        raise CriticUnavailable(f"empty critic spec; valid forms: {_forms()}")
    kind, _, arg = spec.strip().partition(":")
    kind = kind.strip().lower()
    arg = arg.strip()
    if kind not in _FACTORIES:
        raise CriticUnavailable(f"unknown critic {spec!r}; valid forms: {_forms()}")
    return kind, arg


def _check_options(factories: Any, options: dict[str, Any], spec: str) -> None:
    """CriticError naming the unknown options (the union of the factories' keyword names)."""
    names: set[str] = set()
    factories = factories if isinstance(factories, tuple) else (factories,)
    for factory in factories:
        try:
            params = inspect.signature(factory).parameters
        except (TypeError, ValueError):
            return
        if len(factories) == 1 and any(
            p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()
        ):
            return
        names.update(n for n, p in params.items() if p.kind is not inspect.Parameter.VAR_KEYWORD)
    names -= {"self", "name", "model", "model_path"}
    unknown = sorted(set(options) - names)
    if unknown:
        raise CriticError(
            f"unknown option(s) {', '.join(unknown)} for critic {spec!r}; "
            f"known: {', '.join(sorted(names))}"
        )


def _minilm(arg: str, spec: str, offline: bool, options: dict[str, Any]) -> Critic:
    if arg:
        raise CriticUnavailable(f"the minilm critic takes no argument, got {spec!r}")
    from vias.critics.minilm import MiniLMCritic

    options.pop("gamma", None)  # the formula does not depend on the discount
    options.pop("seed", None)  # deterministic

    _check_options(MiniLMCritic, options, spec)
    return MiniLMCritic(**options)


def _openai(arg: str, spec: str, offline: bool, options: dict[str, Any]) -> Critic:
    if not arg:
        raise CriticUnavailable("the openai critic needs a model: openai:MODEL, e.g. openai:gpt-4o")
    from vias.critics.openai_compat import OpenAICritic

    options.pop("seed", None)  # answers are shared by all run seeds (temperature 0)
    _check_options(OpenAICritic, options, spec)
    options.setdefault("require_key", not offline)
    return OpenAICritic(arg, **options)


def _llamacpp(arg: str, spec: str, offline: bool, options: dict[str, Any]) -> Critic:
    from vias.critics.llamacpp import LlamaCppCritic
    from vias.critics.openai_compat import OpenAICritic

    path = None
    if arg:
        path = os.path.expanduser(arg)
        if not path.lower().endswith(".gguf"):
            raise CriticUnavailable(f"llamacpp:PATH must name a .gguf file, got {arg!r}")
    options.pop("seed", None)  # answers are shared by all run seeds (temperature 0)
    _check_options((LlamaCppCritic.__init__, OpenAICritic.__init__), options, spec)
    for fixed in ("base_url", "api_key", "require_key"):
        if fixed in options:
            raise CriticError(f"option {fixed!r} does not apply to {spec!r} (vias runs the server)")
    options.setdefault("offline", offline)
    return LlamaCppCritic(path, name=spec.strip(), **options)


def _oracle(arg: str, spec: str, offline: bool, options: dict[str, Any]) -> Critic:
    sigma = 0.0
    if arg:
        try:
            sigma = float(arg)
        except ValueError:
            raise CriticUnavailable(f"oracle:SIGMA needs a number, got {spec!r}") from None
        if not sigma >= 0:
            raise CriticUnavailable(f"oracle noise must be >= 0, got {spec!r}")
    try:
        module = importlib.import_module("vias.critics.oracle")
    except ModuleNotFoundError as error:
        if error.name in ("vias.critics.oracle", "vias.home"):
            raise CriticUnavailable(f"the oracle critic is not available: {error}") from None
        raise
    oracle_cls = module.OracleCritic
    _check_options(oracle_cls, options, spec)
    return oracle_cls(sigma=sigma, **options)


def _random(arg: str, spec: str, offline: bool, options: dict[str, Any]) -> Critic:
    if arg:
        raise CriticUnavailable(f"the random critic takes no argument, got {spec!r}")
    from vias.critics.random_critic import RandomCritic

    _check_options(RandomCritic, options, spec)
    return RandomCritic(**options)


def _constant(arg: str, spec: str, offline: bool, options: dict[str, Any]) -> Critic:
    try:
        value = float(arg)
    except ValueError:
        raise CriticUnavailable(
            f"constant:C needs a value C in [0, 1], e.g. constant:0.5; got {spec!r}") from None
    if not 0.0 <= value <= 1.0:
        raise CriticUnavailable(f"constant:C needs C in [0, 1] (values are returns), got {spec!r}")
    from vias.critics.constant_critic import ConstantCritic

    options.pop("seed", None)  # deterministic
    options.pop("gamma", None)  # the value does not depend on the discount
    _check_options(ConstantCritic, options, spec)
    return ConstantCritic(value, **options)


_FACTORIES: dict[str, Callable[[str, str, bool, dict[str, Any]], Critic]] = {
    "minilm": _minilm,
    "openai": _openai,
    "llamacpp": _llamacpp,
    "oracle": _oracle,
    "random": _random,
    "constant": _constant,
}


def make_inner_critic(spec: str, *, offline: bool = False, **options: Any) -> Critic:
    """The critic of ``spec`` without the cache (mostly for tests and benchmarks)."""
    kind, arg = parse_spec(spec)
    return _FACTORIES[kind](arg, spec, offline, dict(options))


def make_critic(
    spec: str,
    *,
    cache_path: str | os.PathLike[str] | None = None,
    offline: bool = False,
    check: bool = True,
    budget: QueryBudget | None = None,
    **options: Any,
) -> CachedCritic:
    """Make the critic named by ``spec``, wrapped by the answer cache.

    Args:
        spec: see the module docstring; unknown forms raise :class:`CriticUnavailable`.
        cache_path: the SQLite file (default: ``$VIAS_CACHE_DIR/critic-cache.sqlite`` or
            ``~/.cache/vias/critic-cache.sqlite``); ``":memory:"`` for a private cache.
        offline: answer only from the cache (a miss raises ``CacheMiss``); no server is
            contacted and no key is needed.
        check: run the critic's ``check()`` now (ignored when offline).
        budget: the most queries (or cost) that may reach the critic; cache hits are free.
        options: passed to the critic's constructor (e.g. ``tau=0.1`` for minilm,
            ``base_url=...``, ``max_concurrency=8`` for openai). Two options are common
            to all kinds: ``gamma`` (the discount; used by the chat prompts and the
            oracle, ignored by minilm) and ``seed`` (used by the oracle's noise; ignored
            by the others, whose answers are deterministic and shared by all run seeds
            through the cache). Unknown options raise :class:`CriticError`.
    """
    inner = make_inner_critic(spec, offline=offline, **options)
    try:
        cache = CriticCache(cache_path)
        critic = CachedCritic(inner, cache, offline=offline, budget=budget)
        if check and not offline:
            critic.check()
    except BaseException:
        inner.close()
        raise
    return critic
