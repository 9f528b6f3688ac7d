"""Critics served by any OpenAI-compatible chat-completions server.

Works with OpenAI, Gemini's and Claude's OpenAI-compatible endpoints, vLLM,
Ollama and llama.cpp. The base URL comes from the option ``base_url`` or from
``VIAS_OPENAI_BASE_URL`` (else ``OPENAI_BASE_URL``, else ``https://api.openai.com/v1``);
the key from the environment variable named by ``api_key_env``, else
``VIAS_OPENAI_API_KEY``, else ``OPENAI_API_KEY`` (``api_key`` is for programs, never
a user option). A server on a loopback or private address needs no key.

Two ways of scoring (option ``mode``):

* ``"json"`` (default): the few-shot Q-value prompt of :mod:`vias.critics.prompt`,
  one request per query, answered with a JSON object of values. An answer
  that is not usable JSON gets one repair request; if that fails too, all
  values are NaN and the query counts as a failure.
* ``"yesno"``: one request per action asking whether it is a useful next step,
  ``max_tokens=1`` with ``logprobs``; the value is
  ``P(yes) / (P(yes) + P(no))`` over the first token's top log-probabilities
  (NaN when neither word is among them). Meant for small local models, where
  it is more reliable than generated numbers.

Faults never raise from ``score``: timeouts, connection errors, 429 and 5xx
are retried (``max_retries``, 4) with exponential backoff and jitter
(``backoff_s * 2**k`` times a random factor in [0.5, 1], at most 30 s), honouring
``Retry-After`` (seconds or an HTTP date, at most 120 s); a 200 response whose
body is not a chat completion is retried too; other 4xx are not retried. When a
request finally fails, the affected values are NaN and ``stats.failures``
counts the query (any unexpected error inside the critic is treated the same
way and logged with its traceback). A semaphore bounds the requests in flight
(``max_concurrency``, 4); the queries of a batch run on a thread pool of that
size. ``timeout_s`` (60) bounds each request.

Costs: ``stats.cost_usd`` is computed from the ``usage`` of each response and
:data:`PRICES_PER_1M` (US dollars per million prompt / completion tokens).
The prices are approximate list prices at the time of writing and will go
stale: pass ``price_per_1m=(input, output)`` (per million tokens, in any currency;
``--critic-option price_input=... price_output=...``) or ``prices={"model-name": (input,
output)}`` to override. Servers on local addresses cost nothing unless priced so;
unknown models are counted at 0.

The API key is sent only in the ``Authorization`` header; it is never logged
and never appears in reprs, statistics, errors or :meth:`OpenAICritic.config`.
"""

from __future__ import annotations

import email.utils
import ipaddress
import json
import logging
import math
import os
import random
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

import numpy as np

from vias.critics import prompt as prompts
from vias.critics.base import (
    Answer,
    Critic,
    CriticError,
    CriticQuery,
    CriticUnavailable,
    nan_values,
)

__all__ = [
    "DEFAULT_BASE_URL",
    "PRICES_PER_1M",
    "ChatClient",
    "OpenAICritic",
    "RequestFailed",
    "is_local_url",
]

log = logging.getLogger("vias.critics")

DEFAULT_BASE_URL = "https://api.openai.com/v1"

PRICES_PER_1M: dict[str, tuple[float, float]] = {
    # model id prefix: (USD per 1M prompt tokens, USD per 1M completion tokens); approximate.
    "gpt-4o-mini": (0.15, 0.60),
    "gpt-4o": (2.50, 10.00),
    "gpt-4.1-nano": (0.10, 0.40),
    "gpt-4.1-mini": (0.40, 1.60),
    "gpt-4.1": (2.00, 8.00),
    "gpt-5-mini": (0.25, 2.00),
    "gpt-5": (1.25, 10.00),
    "gemini-2.0-flash-lite": (0.075, 0.30),
    "gemini-2.0-flash": (0.10, 0.40),
    "gemini-2.5-flash": (0.30, 2.50),
    "gemini-2.5-pro": (1.25, 10.00),
    "claude-3-5-haiku": (0.80, 4.00),
    "claude-3-5-sonnet": (3.00, 15.00),
    "claude-3-7-sonnet": (3.00, 15.00),
    "claude-sonnet-4": (3.00, 15.00),
    "claude-haiku-4": (1.00, 5.00),
}


def is_local_url(url: str) -> bool:
    """True for loopback, private-network and ``localhost`` hosts (no key needed)."""
    host = (urlsplit(url).hostname or "").lower()
    if host in {"localhost", "host.docker.internal"} or host.endswith(".localhost"):
        return True
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        return False
    return address.is_loopback or address.is_private or address.is_unspecified


class RequestFailed(CriticError):
    """A request that failed for good (after its retries)."""

    def __init__(self, message: str, *, status: int | None = None) -> None:
        super().__init__(message)
        self.status = status


@dataclass
class ChatResult:
    data: dict[str, Any]
    content: str
    prompt_tokens: int
    completion_tokens: int


def _retry_after_seconds(value: str | None) -> float | None:
    if not value:
        return None
    value = value.strip()
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    if when is None:
        return None
    return max(0.0, when.timestamp() - time.time())


class ChatClient:
    """A small, thread-safe client for ``POST {base_url}/chat/completions`` with retries.

    ``sleep`` and ``rng`` are injectable so that tests need not wait.
    ``on_request(kind)`` is called for every HTTP attempt (``"request"``) and retry (``"retry"``).
    """

    def __init__(
        self,
        base_url: str,
        api_key: str | None = None,
        *,
        timeout_s: float = 60.0,
        connect_timeout_s: float = 10.0,
        max_retries: int = 4,
        backoff_s: float = 0.5,
        backoff_max_s: float = 30.0,
        retry_after_max_s: float = 120.0,
        max_concurrency: int = 4,
        sleep: Callable[[float], None] = time.sleep,
        rng: random.Random | None = None,
        transport: Any = None,
        on_request: Callable[[str], None] | None = None,
    ) -> None:
        import httpx

        self._httpx = httpx
        self.base_url = base_url.rstrip("/")
        self._key = api_key or None
        self.timeout_s = timeout_s
        self.max_retries = max_retries
        self.backoff_s = backoff_s
        self.backoff_max_s = backoff_max_s
        self.retry_after_max_s = retry_after_max_s
        self.max_concurrency = max(1, int(max_concurrency))
        self.sleep = sleep
        self.rng = rng or random.Random()
        self.on_request = on_request or (lambda kind: None)
        self._semaphore = threading.BoundedSemaphore(self.max_concurrency)
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if self._key:
            headers["Authorization"] = f"Bearer {self._key}"
        self._client = httpx.Client(
            headers=headers,
            timeout=httpx.Timeout(timeout_s, connect=min(connect_timeout_s, timeout_s)),
            limits=httpx.Limits(
                max_connections=self.max_concurrency, max_keepalive_connections=self.max_concurrency
            ),
            transport=transport,
            trust_env=False,
        )

    @property
    def has_key(self) -> bool:
        return self._key is not None

    def redact(self, text: str) -> str:
        """``text`` with the key (if any) replaced by ``***``."""
        return text.replace(self._key, "***") if self._key else text

    def backoff(self, attempt: int, retry_after: float | None) -> float:
        """Seconds to wait before retry number ``attempt`` (0-based)."""
        if retry_after is not None:
            return min(retry_after, self.retry_after_max_s) * (1.0 + 0.1 * self.rng.random())
        base = min(self.backoff_max_s, self.backoff_s * (2.0**attempt))
        return base * (0.5 + 0.5 * self.rng.random())

    def chat(self, payload: dict[str, Any]) -> ChatResult:
        """One chat completion; retries transient faults; raises :class:`RequestFailed`."""
        url = f"{self.base_url}/chat/completions"
        body = json.dumps(payload).encode("utf-8")
        last = "no attempt"
        status: int | None = None
        for attempt in range(self.max_retries + 1):
            if attempt:
                self.on_request("retry")
            retry_after: float | None = None
            self.on_request("request")
            try:
                with self._semaphore:
                    response = self._client.post(url, content=body)
                    status = response.status_code
                    text = response.text
                    headers = response.headers
            except self._httpx.TimeoutException as error:
                last, status = f"timeout after {self.timeout_s:g} s ({type(error).__name__})", None
            except self._httpx.HTTPError as error:  # connection refused, reset, truncated body
                last, status = f"{type(error).__name__}: {self.redact(str(error))}", None
            else:
                if status == 200:
                    try:
                        return self._result(json.loads(text))
                    except Exception as error:  # any malformed body: retried like a 5xx
                        snippet = self.redact(text)[:80]
                        last = f"malformed response body ({type(error).__name__}): {snippet!r}"
                else:
                    last = f"HTTP {status}: {self.redact(text)[:200]}"
                    retry_after = _retry_after_seconds(headers.get("retry-after"))
                    if status < 500 and status != 429:
                        raise RequestFailed(f"{url}: {last}", status=status)
            if attempt < self.max_retries:
                delay = self.backoff(attempt, retry_after)
                log.warning(
                    "critic request to %s failed (%s); retry %d/%d in %.2f s",
                    url,
                    last,
                    attempt + 1,
                    self.max_retries,
                    delay,
                )
                self.sleep(delay)
        raise RequestFailed(f"{url}: {last} (after {self.max_retries + 1} attempts)", status=status)

    @staticmethod
    def _result(data: dict[str, Any]) -> ChatResult:
        choice = data["choices"][0]
        message = choice.get("message") or {}
        content = message.get("content")
        if content is None:
            content = choice.get("text") or ""
        if isinstance(content, list):  # content parts
            content = "".join(p.get("text", "") for p in content if isinstance(p, dict))
        usage = data.get("usage") or {}
        return ChatResult(
            data=data,
            content=str(content),
            prompt_tokens=int(usage.get("prompt_tokens") or 0),
            completion_tokens=int(usage.get("completion_tokens") or 0),
        )

    def get(self, path: str, *, timeout_s: float | None = None):
        """A plain GET (for health checks); raises httpx errors."""
        return self._client.get(
            f"{self.base_url}/{path.lstrip('/')}", timeout=timeout_s or self.timeout_s
        )

    def close(self) -> None:
        self._client.close()

    def __repr__(self) -> str:
        return f"ChatClient({self.base_url!r}, key={'set' if self._key else 'none'})"


def _first_token_probs(result: ChatResult) -> dict[str, float] | None:
    """``{lower-cased stripped token: probability}`` of the first answer token, if given."""
    try:
        logprobs = result.data["choices"][0]["logprobs"]
        entry = logprobs["content"][0]
        candidates = entry.get("top_logprobs") or [entry]
    except (KeyError, IndexError, TypeError):
        return None
    probs: dict[str, float] = {}
    for item in candidates:
        try:
            token = str(item["token"]).strip().lower()
            p = math.exp(float(item["logprob"]))
        except (KeyError, TypeError, ValueError, OverflowError):
            continue
        probs[token] = probs.get(token, 0.0) + p
    return probs


def yes_probability(result: ChatResult) -> float:
    """``P(yes) / (P(yes) + P(no))`` from the first token's log-probabilities, else from the
    text; NaN when the answer says neither."""
    probs = _first_token_probs(result)
    if probs:
        yes = probs.get("yes", 0.0)
        no = probs.get("no", 0.0)
        if yes + no > 0:
            return yes / (yes + no)
    word = result.content.strip().lower()
    if word.startswith("yes"):
        return 1.0
    if word.startswith("no"):
        return 0.0
    return math.nan


class OpenAICritic(Critic):
    """The paper's LLM critic over an OpenAI-compatible chat server (see the module docstring)."""

    def __init__(
        self,
        model: str,
        *,
        base_url: str | None = None,
        api_key: str | None = None,
        api_key_env: str | None = None,
        mode: str = "json",
        gamma: float = 0.9,
        temperature: float = 0.0,
        max_tokens: int | None = None,
        timeout_s: float = 60.0,
        max_retries: int = 4,
        backoff_s: float = 0.5,
        max_concurrency: int = 4,
        prices: dict[str, tuple[float, float]] | None = None,
        price_per_1m: tuple[float, float] | None = None,
        few_shot: str = "paper",
        json_mode: bool = False,
        extra_body: dict[str, Any] | None = None,
        name: str | None = None,
        require_key: bool = True,
        sleep: Callable[[float], None] = time.sleep,
        rng: random.Random | None = None,
        transport: Any = None,
    ) -> None:
        super().__init__()
        if not model:
            raise CriticUnavailable("openai critic needs a model: openai:MODEL, e.g. openai:gpt-4o")
        if mode not in ("json", "yesno"):
            raise CriticError(f"unknown scoring mode {mode!r}: use 'json' or 'yesno'")
        if few_shot not in prompts.FEW_SHOT_SETS:
            raise CriticError(f"unknown few-shot set {few_shot!r}: use "
                              f"{', '.join(prompts.FEW_SHOT_SETS)}")
        self.few_shot = few_shot
        self.model = model
        self.name = name or f"openai:{model}"
        self.mode = mode
        self.gamma = float(gamma)
        self.temperature = float(temperature)
        self.max_tokens = max_tokens
        self.json_mode = json_mode
        self.extra_body = dict(extra_body or {})
        self.prompt_version = (
            prompts.PROMPT_VERSION if mode == "json" else prompts.YESNO_PROMPT_VERSION
        )
        self.rates_by_scores = mode == "yesno"
        self.rate_prompt_version = "" if self.rates_by_scores else prompts.RATE_PROMPT_VERSION
        self.base_url = (
            base_url
            or os.environ.get("VIAS_OPENAI_BASE_URL")
            or os.environ.get("OPENAI_BASE_URL")
            or DEFAULT_BASE_URL
        ).rstrip("/")
        if api_key_env:
            key = api_key or os.environ.get(api_key_env)
            where = api_key_env
        else:
            key = (api_key or os.environ.get("VIAS_OPENAI_API_KEY")
                   or os.environ.get("OPENAI_API_KEY"))
            where = "VIAS_OPENAI_API_KEY or OPENAI_API_KEY"
        self.local = is_local_url(self.base_url)
        if require_key and not key and not self.local:
            raise CriticUnavailable(
                f"no API key for {self.base_url}: set the environment variable {where} "
                "(or name another with --critic-option api_key_env=NAME); servers on local "
                "addresses need none"
            )
        self._key_source = where
        self.prices = dict(PRICES_PER_1M)
        self.prices.update(prices or {})
        if price_per_1m is not None:
            self.prices[model] = (float(price_per_1m[0]), float(price_per_1m[1]))
        self.client = ChatClient(
            self.base_url,
            key,
            timeout_s=timeout_s,
            max_retries=max_retries,
            backoff_s=backoff_s,
            max_concurrency=max_concurrency,
            sleep=sleep,
            rng=rng,
            transport=transport,
            on_request=self._count_request,
        )
        self._pool: ThreadPoolExecutor | None = None

    # -- bookkeeping ---------------------------------------------------------------------

    def _count_request(self, kind: str) -> None:
        with self._stats_lock:
            if kind == "request":
                self.stats.requests += 1
            else:
                self.stats.retries += 1

    def price(self) -> tuple[float, float]:
        """USD per 1M (prompt, completion) tokens of this model (longest matching prefix)."""
        if self.local and self.model not in self.prices:
            return (0.0, 0.0)
        best = max((k for k in self.prices if self.model.startswith(k)), key=len, default=None)
        return self.prices[best] if best else (0.0, 0.0)

    def _account(self, result: ChatResult) -> None:
        p_in, p_out = self.price()
        with self._stats_lock:
            self.stats.prompt_tokens += result.prompt_tokens
            self.stats.completion_tokens += result.completion_tokens
            self.stats.cost_usd += (
                result.prompt_tokens * p_in + result.completion_tokens * p_out
            ) / 1e6

    def cache_identity(self) -> dict[str, Any]:
        out = super().cache_identity()
        out.update(mode=self.mode, gamma=self.gamma, temperature=self.temperature)
        if self.max_tokens is not None:
            out["max_tokens"] = self.max_tokens
        if self.few_shot != "paper" and self.mode == "json":  # keys of the paper's stay
            out["few_shot"] = self.few_shot
        if self.extra_body:
            out["extra_body"] = self.extra_body
        return out

    def config(self) -> dict[str, Any]:
        out = super().config()
        out.update(
            base_url=self.base_url,
            mode=self.mode,
            gamma=self.gamma,
            temperature=self.temperature,
            max_tokens=self.max_tokens,
            few_shot=self.few_shot,
            price_per_1m=self.price(),
            max_concurrency=self.client.max_concurrency,
            timeout_s=self.client.timeout_s,
            max_retries=self.client.max_retries,
            api_key="set" if self.client.has_key else None,
        )
        return out

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(model={self.model!r}, base_url={self.base_url!r}, "
            f"mode={self.mode!r}, key={'set' if self.client.has_key else 'none'})"
        )

    # -- lifecycle -----------------------------------------------------------------------

    def check(self) -> None:
        """Fail with :class:`CriticUnavailable` if the server is unreachable or rejects the key."""
        if not self.client.has_key and not self.local:
            raise CriticUnavailable(
                f"no API key for {self.base_url}: set the environment variable "
                f"{self._key_source}"
            )
        httpx = self.client._httpx
        try:
            response = self.client.get("models", timeout_s=min(10.0, self.client.timeout_s))
        except httpx.HTTPError as error:
            raise CriticUnavailable(
                f"critic server {self.base_url} is unreachable: "
                f"{type(error).__name__}: {self.client.redact(str(error))}"
            ) from None
        if response.status_code in (401, 403):
            raise CriticUnavailable(
                f"critic server {self.base_url} rejected the API key (HTTP {response.status_code})"
            )

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        self.client.close()

    # -- requests ------------------------------------------------------------------------

    def _payload(self, messages: list[dict[str, str]], **extra: Any) -> dict[str, Any]:
        payload: dict[str, Any] = {
            "model": self.model,
            "messages": messages,
            "temperature": self.temperature,
        }
        if self.max_tokens is not None:
            payload["max_tokens"] = self.max_tokens
        payload.update(self.extra_body)
        payload.update(extra)
        return payload

    def _chat(self, messages: list[dict[str, str]], **extra: Any) -> ChatResult:
        result = self.client.chat(self._payload(messages, **extra))
        self._account(result)
        return result

    def _map(self, fn: Callable[[CriticQuery], Answer], queries: list[CriticQuery]) -> list[Answer]:
        if len(queries) <= 1 or self.client.max_concurrency == 1:
            return [fn(q) for q in queries]
        if self._pool is None:
            self._pool = ThreadPoolExecutor(
                max_workers=self.client.max_concurrency, thread_name_prefix="vias-critic"
            )
        return list(self._pool.map(fn, queries))

    def score_answers(self, queries: Sequence[CriticQuery]) -> list[Answer]:
        start = time.perf_counter()
        fn = self._score_json if self.mode == "json" else self._score_yesno
        answers = self._map(self._guarded(fn), list(queries))
        with self._stats_lock:
            self.stats.queries += len(answers)
            self.stats.misses += len(answers)
            self.stats.failures += sum(a.failed for a in answers)
            self.stats.seconds += time.perf_counter() - start
        return answers

    def _guarded(self, fn: Callable[[CriticQuery], Answer]) -> Callable[[CriticQuery], Answer]:
        """``fn`` that turns any unexpected exception into a failed (all-NaN) answer."""

        def run(query: CriticQuery) -> Answer:
            try:
                return fn(query)
            except Exception:
                log.exception("critic %s: unexpected error; values unknown", self.name)
                return Answer(nan_values(len(query.actions)), failed=True)

        return run

    def _score_json(self, query: CriticQuery) -> Answer:
        n = len(query.actions)
        if n == 0:
            return Answer(np.zeros(0))
        messages = prompts.score_messages(query, gamma=self.gamma, few_shot=self.few_shot)
        extra = {"response_format": {"type": "json_object"}} if self.json_mode else {}
        try:
            result = self._chat(messages, **extra)
            values, usable = prompts.parse_values(result.content, query.actions)
            if usable:
                return Answer(values)
            log.warning(
                "critic %s: answer was not usable JSON (%r); asking once more",
                self.name,
                result.content[:120],
            )
            with self._stats_lock:
                self.stats.repairs += 1
            repair = [
                *messages,
                {"role": "assistant", "content": result.content},
                prompts.repair_message(n),
            ]
            result = self._chat(repair, **extra)
            values, usable = prompts.parse_values(result.content, query.actions)
            if usable:
                return Answer(values)
            log.warning(
                "critic %s: repaired answer still unusable (%r)", self.name, result.content[:120]
            )
        except RequestFailed as error:
            log.warning("critic %s: %s", self.name, error)
        return Answer(nan_values(n), failed=True)

    def _score_yesno(self, query: CriticQuery) -> Answer:
        values = nan_values(len(query.actions))
        failed = False
        for i, action in enumerate(query.actions):
            try:
                result = self._chat(
                    prompts.yesno_messages(query, action),
                    max_tokens=1,
                    logprobs=True,
                    top_logprobs=20,
                    temperature=0.0,
                )
            except RequestFailed as error:
                log.warning("critic %s: %s", self.name, error)
                failed = True
                continue
            values[i] = yes_probability(result)
        return Answer(values, failed=failed)

    def rate(self, query: CriticQuery, executed_action: str) -> int | None:
        if self.rates_by_scores:
            return super().rate(query, executed_action)
        query.index(executed_action)
        start = time.perf_counter()
        rating: int | None = None
        messages = prompts.rate_messages(query, executed_action)
        try:
            result = self._chat(messages)
            rating = prompts.parse_rating(result.content)
            if rating is None:
                with self._stats_lock:
                    self.stats.repairs += 1
                repair = [
                    *messages,
                    {"role": "assistant", "content": result.content},
                    prompts.rate_repair_message(),
                ]
                rating = prompts.parse_rating(self._chat(repair).content)
        except RequestFailed as error:
            log.warning("critic %s: %s", self.name, error)
        except Exception:
            log.exception("critic %s: unexpected error while rating", self.name)
        with self._stats_lock:
            self.stats.ratings += 1
            self.stats.queries += 1
            self.stats.misses += 1
            self.stats.failures += rating is None
            self.stats.seconds += time.perf_counter() - start
        return rating
