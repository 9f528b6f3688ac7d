"""Helpers of the critic tests: a scripted fault-injecting HTTP server, fake critics."""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import numpy as np

from vias.critics.base import Critic, CriticQuery

os.environ.setdefault("HF_HUB_OFFLINE", "1")

PLATE_GOAL = "put the plate on the kitchentable"
PLATE_OBS = (
    "Goal: put the plate on the kitchentable. Obs: You are in the kitchen. You see a "
    "kitchentable, a kitchencounter with a plate on it, a fridge (closed). You hold nothing. "
    "Previous action: walk to the kitchen."
)
PLATE_ACTIONS = (
    "walk to the kitchencounter",
    "grab the plate",
    "put the plate on the kitchentable",
    "open the fridge",
    "walk to the livingroom",
)


def plate_query(**changes: Any) -> CriticQuery:
    fields = {"goal": PLATE_GOAL, "observation": PLATE_OBS, "actions": PLATE_ACTIONS}
    fields.update(changes)
    return CriticQuery(**fields)


def chat_body(content: str, prompt_tokens: int = 100, completion_tokens: int = 10) -> dict:
    return {
        "id": "chatcmpl-test",
        "object": "chat.completion",
        "choices": [
            {
                "index": 0,
                "finish_reason": "stop",
                "message": {"role": "assistant", "content": content},
            }
        ],
        "usage": {
            "prompt_tokens": prompt_tokens,
            "completion_tokens": completion_tokens,
            "total_tokens": prompt_tokens + completion_tokens,
        },
    }


@dataclass
class Reply:
    """One scripted reply of the fault server."""

    status: int = 200
    body: Any = None  # dict -> JSON; str / bytes -> as is
    headers: dict[str, str] = field(default_factory=dict)
    delay_s: float = 0.0  # sleep before answering (beyond the client's timeout = timeout)
    truncate: bool = False  # announce the full length, send half, close


@dataclass
class Recorded:
    method: str
    path: str
    headers: dict[str, str]
    body: Any


class FaultServer:
    """A real ThreadingHTTPServer on 127.0.0.1; every request is recorded.

    POST replies come from ``script`` (in order), then from ``default(request_json)``;
    GET replies (``/models`` health checks) are ``get_reply``.
    """

    def __init__(self) -> None:
        self.script: list[Reply] = []
        self.default: Callable[[Any], Reply] = lambda body: Reply(
            404, {"error": {"message": "no script"}}
        )
        self.get_reply = Reply(200, {"object": "list", "data": [{"id": "test-model"}]})
        self.requests: list[Recorded] = []
        self.lock = threading.Lock()
        self.in_flight = 0
        self.max_in_flight = 0
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *args: Any) -> None:
                pass

            def _handle(self) -> None:
                length = int(self.headers.get("Content-Length") or 0)
                raw = self.rfile.read(length) if length else b""
                try:
                    body = json.loads(raw) if raw else None
                except ValueError:
                    body = raw
                with server.lock:
                    server.requests.append(
                        Recorded(self.command, self.path, dict(self.headers.items()), body)
                    )
                    if self.command == "GET":
                        reply = server.get_reply
                    else:
                        reply = server.script.pop(0) if server.script else None
                    server.in_flight += 1
                    server.max_in_flight = max(server.max_in_flight, server.in_flight)
                try:
                    if reply is None:
                        reply = server.default(body)
                    if reply.delay_s:
                        time.sleep(reply.delay_s)
                    self._send(reply)
                finally:
                    with server.lock:
                        server.in_flight -= 1

            def _send(self, reply: Reply) -> None:
                payload = reply.body
                if isinstance(payload, dict | list):
                    data = json.dumps(payload).encode()
                elif isinstance(payload, str):
                    data = payload.encode()
                else:
                    data = payload or b""
                try:
                    self.send_response(reply.status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    for k, v in reply.headers.items():
                        self.send_header(k, v)
                    if reply.truncate:
                        self.send_header("Connection", "close")
                    self.end_headers()
                    if reply.truncate:
                        self.wfile.write(data[: len(data) // 2])
                        self.wfile.flush()
                        self.close_connection = True
                    else:
                        self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):
                    self.close_connection = True

            do_GET = _handle
            do_POST = _handle

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.thread = threading.Thread(target=self.httpd.serve_forever, args=(0.02,), daemon=True)
        self.thread.start()
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"

    def chat_requests(self) -> list[Recorded]:
        return [r for r in self.requests if r.path.endswith("/chat/completions")]

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


class Sleeps:
    """An injectable sleep that records the delays instead of waiting."""

    def __init__(self) -> None:
        self.delays: list[float] = []

    def __call__(self, seconds: float) -> None:
        self.delays.append(seconds)


class CountingCritic(Critic):
    """Deterministic fake critic: value of action i = (i + 1) / (n + 1); counts calls.

    ``fail`` makes every answer NaN and failed (as an HTTP critic after its retries).
    """

    name = "fake"
    model = "fake-model"
    prompt_version = "fake-v1"

    def __init__(self, *, fail: bool = False, rates_by_scores: bool = True) -> None:
        super().__init__()
        self.fail = fail
        self.rates_by_scores = rates_by_scores
        self.calls: list[int] = []
        self.rate_calls = 0

    def score(self, queries: Sequence[CriticQuery]) -> list[np.ndarray]:
        self.calls.append(len(queries))
        self.stats.queries += len(queries)
        out = []
        for q in queries:
            n = len(q.actions)
            if self.fail:
                self.stats.failures += 1
                out.append(np.full(n, np.nan))
            else:
                out.append(np.arange(1, n + 1, dtype=np.float64) / (n + 1))
        return out

    def rate(self, query: CriticQuery, executed_action: str) -> int | None:
        if self.rates_by_scores:
            return super().rate(query, executed_action)
        self.rate_calls += 1
        return 1 if query.index(executed_action) == 0 else -1
