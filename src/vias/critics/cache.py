"""Persistent answer cache shared by all processes of a sweep.

One SQLite database (WAL mode) with one table, ``answers``, keyed by the
sha256 of the canonical JSON of (critic name, model, prompt version and any
other answer-determining option, the kind of question, the query's goal,
observation and admissible actions; for ratings also the executed action).
The query's ``context`` takes no part in the key. Each row stores the answer
(JSON: a list of values with ``null`` for NaN, or a rating) and the latency of
the critic call that produced it.

Concurrency: every process (and every thread) uses its own connection, with a
busy timeout, short transactions (one ``INSERT OR IGNORE`` batch each) and a
retry with backoff on ``database is locked``. Rows are immutable once
written, so readers never see a half-written answer. A batch that meets a full disk is
rolled back whole (the rows stored before stay) and raises ``OSError(ENOSPC)`` naming the
cache file.

:class:`CachedCritic` wraps any critic: hits are answered from the database
without calling the critic; misses are sent to the critic in one batch and
stored, except failed answers (NaN because of an error), so that a later run
can fill them. With ``offline=True`` only the cache answers and a miss raises
:class:`~vias.critics.base.CacheMiss`. Critics marked ``cacheable = False`` (the
oracle, whose answers depend on the simulator state rather than on the text) pass
straight through.

Damage: a file that is not a SQLite database, a damaged (e.g. truncated) one, or the
database of another program raises :class:`~vias.critics.base.CacheDamaged`, naming the file;
:func:`repair` (``vias cache repair``) moves such a file aside, to
``NAME.damaged-<timestamp>``, and starts a new cache in its place. Nothing is emptied or
overwritten silently: an empty (0-byte) file is a new database, and a healthy cache is left
as it is.

Default location: ``$VIAS_CACHE_DIR/critic-cache.sqlite``, else
``~/.cache/vias/critic-cache.sqlite``.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import math
import os
import random
import sqlite3
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vias.critics.base import (
    HOUSEHOLD,
    Answer,
    CacheDamaged,
    CacheMiss,
    Critic,
    CriticError,
    CriticQuery,
    CriticStats,
    nan_values,
    rating_from_values,
)
from vias.critics.budget import QueryBudget
from vias.critics.prompt import DOMAIN_PROMPT_VERSIONS

__all__ = [
    "CachedCritic",
    "CriticCache",
    "RepairResult",
    "cache_key",
    "default_cache_path",
    "repair",
]

SCHEMA_VERSION = 1
_SCHEMA = (
    """CREATE TABLE IF NOT EXISTS answers (
        key TEXT PRIMARY KEY,
        critic TEXT NOT NULL,
        model TEXT NOT NULL,
        prompt_version TEXT NOT NULL,
        kind TEXT NOT NULL,
        answer TEXT NOT NULL,
        latency REAL NOT NULL,
        created REAL NOT NULL
    )""",
    "CREATE INDEX IF NOT EXISTS answers_critic ON answers (critic)",
    "CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL)",
)
_COLUMNS = ("key", "critic", "model", "prompt_version", "kind", "answer", "latency", "created")
_DAMAGE = ("SQLITE_CORRUPT", "SQLITE_NOTADB")  # sqlite3 error names that mean a damaged file
_FULL = "SQLITE_FULL"  # a full disk (SQLite's unix layer turns ENOSPC into it)
_CHUNK = 500  # keys per SELECT (SQLite's variable limit is >= 999)


def default_cache_path() -> Path:
    """``$VIAS_CACHE_DIR/critic-cache.sqlite`` or ``~/.cache/vias/critic-cache.sqlite``."""
    root = os.environ.get("VIAS_CACHE_DIR")
    base = Path(root).expanduser() if root else Path.home() / ".cache" / "vias"
    return base / "critic-cache.sqlite"


def cache_key(identity: dict[str, Any], kind: str, query: CriticQuery, extra: Any = None) -> str:
    """sha256 of the canonical JSON of what determines an answer."""
    payload = {
        "identity": identity,
        "kind": kind,
        "goal": query.goal,
        "observation": query.observation,
        "actions": list(query.actions),
    }
    if extra is not None:
        payload["extra"] = extra
    if query.domain != HOUSEHOLD:  # household keys stay what they were before domains
        payload["domain"] = query.domain
        payload["domain_prompts"] = DOMAIN_PROMPT_VERSIONS[query.domain]
    text = json.dumps(payload, sort_keys=True, ensure_ascii=False, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _encode_values(values: np.ndarray) -> str:
    return json.dumps([None if math.isnan(v) else float(v) for v in values.tolist()])


def _decode_values(text: str) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in json.loads(text)], dtype=np.float64)


class CriticCache:
    """The SQLite answer store. Safe to share between threads and processes.

    ``path`` may be ``":memory:"`` for a private in-memory cache (one connection,
    not shared between processes).
    """

    def __init__(
        self,
        path: str | os.PathLike[str] | None = None,
        *,
        busy_timeout_s: float = 30.0,
        lock_retries: int = 8,
    ) -> None:
        self.memory = str(path) == ":memory:"
        self.path = Path(":memory:") if self.memory else Path(path or default_cache_path())
        self.busy_timeout_s = busy_timeout_s
        self.lock_retries = lock_retries
        self._local = threading.local()
        self._memory_conn: sqlite3.Connection | None = None
        self._memory_lock = threading.Lock()
        self._all_conns: list[sqlite3.Connection] = []
        self._conns_lock = threading.Lock()
        if not self.memory:
            if self.path.is_dir():
                raise CriticError(
                    f"critic cache {self.path} is a folder; pass the cache file, e.g. "
                    f"{self.path / 'critic-cache.sqlite'}"
                )
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as error:
                raise CriticError(
                    f"cannot create cache folder {self.path.parent}: {error}"
                ) from None
            self._probe()
        self._retry(self._init_schema)

    # -- connections --------------------------------------------------------------------

    def _connect(self) -> sqlite3.Connection:
        if self.memory:
            if self._memory_conn is None:
                self._memory_conn = sqlite3.connect(
                    ":memory:", check_same_thread=False, isolation_level=None
                )
            return self._memory_conn
        conn = getattr(self._local, "conn", None)
        pid = getattr(self._local, "pid", None)
        if conn is None or pid != os.getpid():
            try:
                conn = sqlite3.connect(
                    str(self.path), timeout=self.busy_timeout_s, isolation_level=None
                )
            except sqlite3.Error as error:
                raise CriticError(f"cannot open critic cache {self.path}: {error}") from None
            try:
                conn.execute(f"PRAGMA busy_timeout = {int(self.busy_timeout_s * 1000)}")
                conn.execute("PRAGMA journal_mode = WAL")
                conn.execute("PRAGMA synchronous = NORMAL")
            except sqlite3.DatabaseError as error:
                conn.close()
                raise self._error(error) from None
            self._local.conn = conn
            self._local.pid = os.getpid()
            with self._conns_lock:
                self._all_conns.append(conn)
        return conn

    def _retry(self, fn, *args):
        delay = 0.01
        for attempt in range(self.lock_retries + 1):
            try:
                if self.memory:
                    with self._memory_lock:
                        return fn(self._connect(), *args)
                return fn(self._connect(), *args)
            except sqlite3.OperationalError as error:
                message = str(error).lower()
                if ("locked" not in message and "busy" not in message) or (
                    attempt == self.lock_retries
                ):
                    raise self._error(error) from None
                time.sleep(delay * (1.0 + random.random()))
                delay = min(delay * 2, 1.0)
            except sqlite3.DatabaseError as error:
                if getattr(error, "sqlite_errorname", None) not in (*_DAMAGE, _FULL):
                    raise
                raise self._error(error) from None
        raise AssertionError("unreachable")

    def _error(self, error: sqlite3.DatabaseError) -> Exception:
        """The error to raise for a failed SQLite call: damage, a full disk (the OSError
        that every other full write raises, naming the cache), or something else."""
        name = getattr(error, "sqlite_errorname", None)
        if name in _DAMAGE:
            return CacheDamaged(self.path, str(error))
        if name == _FULL:
            return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.path))
        return CriticError(f"critic cache {self.path}: {error}")

    def _probe(self) -> None:
        """Refuse a file that is not a vias cache before changing anything in it (opening
        sets WAL mode, which would change another program's database)."""
        if not self.path.is_file() or self.path.stat().st_size == 0:
            return
        truncated = _truncation(self.path)
        if truncated:
            raise CacheDamaged(self.path, truncated)
        try:
            conn = sqlite3.connect(f"{self.path.resolve().as_uri()}?mode=ro", uri=True)
        except sqlite3.Error:
            return  # the connection proper says what is wrong
        try:
            problem = self._schema_problem(conn)
        except sqlite3.DatabaseError as error:
            if getattr(error, "sqlite_errorname", None) in _DAMAGE:
                raise CacheDamaged(self.path, str(error)) from None
            return
        finally:
            conn.close()
        if problem not in (None, "new"):
            raise CacheDamaged(self.path, problem)

    def _init_schema(self, conn: sqlite3.Connection) -> None:
        """Check that the file is a vias cache (or empty), and create what it lacks."""
        if self._schema_problem(conn) is None:
            return
        conn.execute("BEGIN IMMEDIATE")  # one process creates the tables, the others wait
        try:
            problem = self._schema_problem(conn)
            if problem == "new":
                for statement in _SCHEMA:
                    conn.execute(statement)
                conn.execute(
                    "INSERT OR IGNORE INTO meta (name, value) VALUES ('schema_version', ?)",
                    (str(SCHEMA_VERSION),),
                )
        except BaseException:
            if conn.in_transaction:  # SQLite may have rolled back already (a full disk)
                conn.execute("ROLLBACK")
            raise
        conn.execute("COMMIT")
        if problem not in (None, "new"):
            raise CacheDamaged(self.path, problem)

    @staticmethod
    def _schema_problem(conn: sqlite3.Connection) -> str | None:
        """None for a complete vias cache, "new" for an empty database, else what is wrong."""
        tables = {row[0] for row in conn.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'")}
        if not tables:
            return "new"
        if "answers" not in tables:
            listed = ", ".join(sorted(tables)[:5])
            return f"a SQLite database of something else, with tables {listed}"
        columns = {row[1] for row in conn.execute("PRAGMA table_info(answers)")}
        missing = [c for c in _COLUMNS if c not in columns]
        if missing:
            return f"its answers table lacks the columns {', '.join(missing)}"
        if "meta" not in tables:
            return "new"  # an older vias created the tables one by one and was stopped
        row = conn.execute("SELECT value FROM meta WHERE name = 'schema_version'").fetchone()
        if row is None:
            return "new"
        if str(row[0]) != str(SCHEMA_VERSION):
            return (f"schema version {row[0]}, this vias reads version {SCHEMA_VERSION}; "
                    "a newer vias may read it")
        return None

    def check(self) -> None:
        """Read every page of the database (``PRAGMA quick_check``): ``CacheDamaged`` if
        any is damaged, as a truncated file is, though its first pages still open."""
        rows = self._retry(lambda conn: conn.execute("PRAGMA quick_check").fetchall())
        found = [str(r[0]) for r in rows if str(r[0]).lower() != "ok"]
        if found:
            raise CacheDamaged(self.path, f"damaged: {found[0]}")

    def close(self) -> None:
        with self._conns_lock:
            conns, self._all_conns = self._all_conns, []
        for conn in conns:
            with contextlib.suppress(sqlite3.Error):
                conn.close()
        if self._memory_conn is not None:
            self._memory_conn.close()
            self._memory_conn = None
        self._local = threading.local()

    # -- reads and writes ---------------------------------------------------------------

    def get_many(self, keys: Sequence[str]) -> dict[str, tuple[str, float]]:
        """``{key: (answer JSON, latency)}`` for the keys present."""
        unique = list(dict.fromkeys(keys))
        found: dict[str, tuple[str, float]] = {}

        def read(conn: sqlite3.Connection, chunk: list[str]) -> list[tuple[str, str, float]]:
            marks = ",".join("?" * len(chunk))
            sql = f"SELECT key, answer, latency FROM answers WHERE key IN ({marks})"
            return conn.execute(sql, chunk).fetchall()

        for start in range(0, len(unique), _CHUNK):
            for key, answer, latency in self._retry(read, unique[start : start + _CHUNK]):
                found[key] = (answer, latency)
        return found

    def put_many(self, rows: Iterable[tuple[str, dict[str, Any], str, str, float]]) -> None:
        """Store ``(key, identity, kind, answer JSON, latency)`` rows in one short transaction."""
        now = time.time()
        params = [
            (
                key,
                str(identity.get("critic", "")),
                str(identity.get("model", "")),
                str(identity.get("prompt_version", "")),
                kind,
                answer,
                float(latency),
                now,
            )
            for key, identity, kind, answer, latency in rows
        ]
        if not params:
            return

        def write(conn: sqlite3.Connection) -> None:
            conn.execute("BEGIN IMMEDIATE")
            try:
                conn.executemany(
                    "INSERT OR IGNORE INTO answers (key, critic, model, prompt_version, kind,"
                    " answer, latency, created) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                    params,
                )
            except BaseException:
                if conn.in_transaction:  # SQLite may have rolled back already (a full disk)
                    conn.execute("ROLLBACK")
                raise
            conn.execute("COMMIT")

        self._retry(write)

    # -- maintenance (``vias cache``) ---------------------------------------------------

    def summary(self) -> dict[str, Any]:
        """Counts and latency per (critic, model, prompt version, kind)."""

        def read(conn: sqlite3.Connection) -> list[tuple]:
            return conn.execute(
                "SELECT critic, model, prompt_version, kind, COUNT(*), AVG(latency),"
                " MIN(created), MAX(created) FROM answers"
                " GROUP BY critic, model, prompt_version, kind ORDER BY critic, model, kind"
            ).fetchall()

        groups = [
            {
                "critic": critic,
                "model": model,
                "prompt_version": version,
                "kind": kind,
                "entries": count,
                "mean_latency_ms": None if latency is None else 1000.0 * latency,
                "first": first,
                "last": last,
            }
            for critic, model, version, kind, count, latency, first, last in self._retry(read)
        ]
        size = 0
        if not self.memory:
            for suffix in ("", "-wal", "-shm"):
                p = Path(str(self.path) + suffix)
                if p.exists():
                    size += p.stat().st_size
        return {
            "path": str(self.path),
            "entries": sum(g["entries"] for g in groups),
            "bytes": size,
            "groups": groups,
        }

    def clear(self, critic: str | None = None) -> int:
        """Delete all rows (or those of one critic name); returns the number deleted."""

        def delete(conn: sqlite3.Connection) -> int:
            if critic is None:
                cur = conn.execute("DELETE FROM answers")
            else:
                cur = conn.execute("DELETE FROM answers WHERE critic = ?", (critic,))
            return cur.rowcount

        deleted = self._retry(delete)
        if deleted and not self.memory:
            self._retry(lambda conn: conn.execute("PRAGMA wal_checkpoint(TRUNCATE)"))
        return deleted

    def __len__(self) -> int:
        return int(self._retry(lambda c: c.execute("SELECT COUNT(*) FROM answers").fetchone()[0]))

    def __repr__(self) -> str:
        return f"CriticCache({str(self.path)!r})"


def _truncation(path: Path) -> str | None:
    """Whether the file is shorter than its SQLite header says (a cut copy, a full disk).

    Cheap (the first 100 bytes), unlike reading every page; skipped while a write-ahead
    log holds pages the file has not received yet, and where the header's size is not
    valid (the version-valid-for number differs from the change counter)."""
    wal = Path(f"{path}-wal")
    if wal.is_file() and wal.stat().st_size > 0:
        return None
    with open(path, "rb") as handle:
        header = handle.read(100)
    if len(header) < 100 or not header.startswith(b"SQLite format 3\x00"):
        return None  # not a database at all: SQLite says so
    page_size = int.from_bytes(header[16:18], "big")
    page_size = 65536 if page_size == 1 else page_size
    pages = int.from_bytes(header[28:32], "big")
    if pages == 0 or header[24:28] != header[92:96]:
        return None
    expected, actual = pages * page_size, path.stat().st_size
    if actual < expected:
        return f"truncated: {actual} of its {expected} bytes"
    return None


@dataclass(frozen=True)
class RepairResult:
    """What :func:`repair` did: ``moved_to`` is None when the cache was healthy."""

    path: Path
    reason: str | None
    moved_to: Path | None
    entries: int


def repair(path: str | os.PathLike[str]) -> RepairResult:
    """Check the cache at ``path``; when it is damaged, move it aside and start a new one.

    The damaged file (and its ``-wal`` and ``-shm`` companions) goes to
    ``NAME.damaged-<timestamp>`` beside it, so that nothing is lost; a healthy cache, or a
    missing one, is left as it is.
    """
    path = Path(path)
    if path.is_dir():
        raise CriticError(f"{path} is a folder; --cache takes the cache file")
    if not path.exists():
        return RepairResult(path, None, None, 0)
    try:
        cache = CriticCache(path)
        try:
            cache.check()
            return RepairResult(path, None, None, len(cache))
        finally:
            cache.close()
    except CacheDamaged as error:
        reason = error.reason
    stamp = time.strftime("%Y%m%d-%H%M%S")
    target = path.with_name(f"{path.name}.damaged-{stamp}")
    number = 1
    while target.exists():
        number += 1
        target = path.with_name(f"{path.name}.damaged-{stamp}-{number}")
    os.replace(path, target)
    for suffix in ("-wal", "-shm"):
        companion = Path(f"{path}{suffix}")
        if companion.exists():
            os.replace(companion, Path(f"{target}{suffix}"))
    CriticCache(path).close()
    return RepairResult(path, reason, target, 0)


class CachedCritic(Critic):
    """Any critic behind a :class:`CriticCache`.

    ``stats`` combines the cache's counters (queries, hits, misses, seconds in total,
    critic_seconds spent in the inner critic, saved_seconds = stored latency of the hits)
    with the inner critic's (failures, requests, retries, repairs, tokens, cost).
    Critics with ``cacheable = False`` (answers depending on ``query.context``, such as
    the oracle) are always asked, offline or not.

    ``budget`` (a :class:`~vias.critics.budget.QueryBudget`) limits the queries that reach
    the inner critic; hits are free. A query the budget leaves unasked gets NaN values and a
    failed answer, which is not stored.
    """

    def __init__(self, inner: Critic, cache: CriticCache, *, offline: bool = False,
                 budget: QueryBudget | None = None) -> None:
        super().__init__()
        self.inner = inner
        self.cache = cache
        self.offline = offline
        self.budget = budget
        self._own = CriticStats()
        self._identity = inner.cache_identity()

    # identity is the inner critic's
    @property
    def name(self) -> str:  # type: ignore[override]
        return self.inner.name

    @property
    def model(self) -> str:  # type: ignore[override]
        return self.inner.model

    @property
    def is_language_model(self) -> bool:  # type: ignore[override]
        return self.inner.is_language_model

    @property
    def prompt_version(self) -> str:  # type: ignore[override]
        return self.inner.prompt_version

    @property
    def rates_by_scores(self) -> bool:  # type: ignore[override]
        return self.inner.rates_by_scores

    @property
    def cacheable(self) -> bool:  # type: ignore[override]
        return self.inner.cacheable

    @property
    def stats(self) -> CriticStats:  # type: ignore[override]
        inner = getattr(self.inner, "stats", None) or CriticStats()
        out = CriticStats(
            queries=self._own.queries,
            hits=self._own.hits,
            misses=self._own.misses,
            failures=inner.failures,
            requests=inner.requests,
            retries=inner.retries,
            repairs=inner.repairs,
            ratings=self._own.ratings,
            prompt_tokens=inner.prompt_tokens,
            completion_tokens=inner.completion_tokens,
            cost_usd=inner.cost_usd,
            seconds=self._own.seconds,
            critic_seconds=self._own.critic_seconds,
            saved_seconds=self._own.saved_seconds,
        )
        return out

    @stats.setter
    def stats(self, value: CriticStats) -> None:  # base __init__ assigns it
        pass

    def cache_identity(self) -> dict[str, Any]:
        return self._identity

    def config(self) -> dict[str, Any]:
        out = dict(self.inner.config())
        out["cache"] = str(self.cache.path)
        out["offline"] = self.offline
        return out

    def check(self) -> None:
        if not self.offline:
            self.inner.check()

    def close(self) -> None:
        self.inner.close()
        self.cache.close()

    def __repr__(self) -> str:
        return (
            f"CachedCritic({self.inner!r}, cache={str(self.cache.path)!r}, offline={self.offline})"
        )

    # -- scoring ------------------------------------------------------------------------

    def _miss_error(self, missing: int, total: int, kind: str) -> CacheMiss:
        return CacheMiss(
            f"offline critic {self.name!r} (model {self.model!r}, prompt {self.prompt_version!r}):"
            f" {missing} of {total} {kind} queries are not in the cache {self.cache.path};"
            " run once without offline mode to ask the critic"
        )

    def score(self, queries: Sequence[CriticQuery]) -> list[np.ndarray]:
        return [a.values for a in self.score_answers(queries)]

    def inner_cost(self) -> float:
        """What the inner critic has cost so far in this process."""
        return float(getattr(getattr(self.inner, "stats", None), "cost_usd", 0.0) or 0.0)

    def _allowed(self, wanted: int) -> int:
        """How many of ``wanted`` queries the budget lets reach the inner critic."""
        return wanted if self.budget is None else self.budget.allow(wanted, self.inner_cost())

    def _ask(self, queries: list[CriticQuery]) -> list[Answer]:
        """The inner critic's answers to the queries the budget allows, unknown for the rest."""
        allowed = self._allowed(len(queries))
        answers = self.inner.score_answers(queries[:allowed]) if allowed else []
        return answers + [Answer(nan_values(len(q.actions)), failed=True)
                          for q in queries[allowed:]]

    def score_answers(self, queries: Sequence[CriticQuery]) -> list[Answer]:
        start = time.perf_counter()
        queries = list(queries)
        if not self.cacheable:  # answers depend on the context (the oracle): always asked
            answers = self._ask(queries)
            self._own.queries += len(queries)
            self._own.misses += len(queries)
            elapsed = time.perf_counter() - start
            self._own.seconds += elapsed
            self._own.critic_seconds += elapsed
            return answers
        keys = [cache_key(self._identity, "score", q) for q in queries]
        found = self.cache.get_many(keys)
        out: list[Answer | None] = [None] * len(queries)
        todo: list[int] = []
        for i, key in enumerate(keys):
            row = found.get(key)
            if row is None:
                todo.append(i)
                continue
            values = _decode_values(row[0])
            if len(values) != len(queries[i].actions):  # corrupted row: treat as a miss
                todo.append(i)
                continue
            out[i] = Answer(values)
            self._own.hits += 1
            self._own.saved_seconds += row[1]
        if todo and self.offline:
            raise self._miss_error(len(todo), len(queries), "score")
        if todo:
            # repeated queries within a batch are asked once
            first: dict[str, int] = {}
            unique = [i for i in todo if first.setdefault(keys[i], i) == i]
            t0 = time.perf_counter()
            answers = self._ask([queries[i] for i in unique])
            elapsed = time.perf_counter() - t0
            self._own.critic_seconds += elapsed
            latency = elapsed / max(1, len(unique))
            by_key = {keys[i]: a for i, a in zip(unique, answers, strict=True)}
            rows = [
                (keys[i], self._identity, "score", _encode_values(a.values), latency)
                for i, a in zip(unique, answers, strict=True)
                if not a.failed
            ]
            self.cache.put_many(rows)
            for i in todo:
                out[i] = by_key[keys[i]]
            self._own.misses += len(todo)
        self._own.queries += len(queries)
        self._own.seconds += time.perf_counter() - start
        return [a for a in out if a is not None]

    def rate(self, query: CriticQuery, executed_action: str) -> int | None:
        index = query.index(executed_action)
        self._own.ratings += 1
        if self.inner.rates_by_scores:
            return rating_from_values(self.score([query])[0], index)
        start = time.perf_counter()
        identity = {
            **self._identity,
            "prompt_version": self.inner.rate_prompt_version
            or self._identity.get("prompt_version", ""),
        }
        key = cache_key(identity, "rate", query, extra=executed_action)
        if self.cacheable:
            row = self.cache.get_many([key]).get(key)
            if row is not None:
                self._own.queries += 1
                self._own.hits += 1
                self._own.saved_seconds += row[1]
                self._own.seconds += time.perf_counter() - start
                return json.loads(row[0])
        if self.offline:
            raise self._miss_error(1, 1, "rating")
        t0 = time.perf_counter()
        rating = self.inner.rate(query, executed_action) if self._allowed(1) else None
        latency = time.perf_counter() - t0
        self._own.critic_seconds += latency
        if rating is not None and self.cacheable:
            self.cache.put_many([(key, identity, "rate", json.dumps(rating), latency)])
        self._own.queries += 1
        self._own.misses += 1
        self._own.seconds += time.perf_counter() - start
        return rating
