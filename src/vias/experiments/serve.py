"""Serve a learned policy over HTTP (the paper's Section 5.6: a robot asks for its next skill).

    server = make_server(LoadedPolicy.from_run("runs/x"), "127.0.0.1", 8000)
    server.serve_forever()

Endpoints (JSON in, JSON out; the standard library's ``http.server``, loopback by default):

``GET /health``
    ``{"status": "ok", "run": ..., "task": ..., "method": ..., "step": ...}``.

``POST /act`` with ``{"goal": "put the plate on the kitchentable.", "observation": "You are
in the kitchen. ...", "admissible": ["walk to the kitchentable", "grab the plate", ...]}``
and optionally:

- ``"admissible_ids"``: ``[[template, arg0, arg1], ...]``, one triple per action, over the
  run's environment vocabulary (``HouseholdEnv.object_vocabulary``; 0 = no object).
  Without it, the texts are read as templates with object names (see
  ``vias.experiments.policy``);
- ``"objects"``: ``{"plate": 257, "kitchentable": 226}``, scene ids by object name, for
  the program line;
- ``"previous_action"``: the last action, when the observation does not say it;
- ``"top"``: how many alternatives to return (default: all).

The observation is either a full observation text (``Goal: ... Obs: ... Previous
action: ...``) or the description alone, to which the goal and previous action are added
as in training. Answer::

    {"action": "grab the plate", "index": 1, "q": 0.81, "action_ids": [1, 97, 0],
     "alternatives": [{"action": ..., "q": ...}, ...],     # the others, best first
     "program": "[grab] <plate> (257)",  # names only without "objects": "[grab] <plate>"
     "skill": "grab the plate", "skill_name": "grab"}       # renamed by the skill map

Errors: 400 with ``{"error": message}`` for bad JSON, missing or malformed fields, an
empty admissible list or action words the policy does not know; 404 for an unknown path;
405 for a wrong method (with ``Allow``); 411 without a length; 413 for a body over 1 MiB;
408 for a body that stops arriving for ``timeout`` seconds (the same limit closes an idle
connection). An answer after which the server closes the connection says
``Connection: close``; a client that hangs up mid-request gets no answer and costs nothing.
"""

from __future__ import annotations

import json
import sys
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any
from urllib.parse import urlsplit

from vias.experiments.policy import (
    LoadedPolicy,
    PolicyError,
    SkillMap,
    action_names,
    compose_observation,
    program_line,
)

MAX_BODY = 1 << 20
DISCARD_LIMIT = 16 * MAX_BODY  # a refused body up to this size is read before the 413
TIMEOUT_SECONDS = 120.0  # a connection silent this long (idle, or mid-body) is closed
ROUTES = {"/health": "GET", "/act": "POST"}


class _HungUp(Exception):
    """The client closed its side mid-request: there is nobody to answer."""


class RequestError(Exception):
    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


def answer(policy: LoadedPolicy, request: Any, skills: SkillMap) -> dict[str, Any]:
    """The /act answer to a decoded JSON request (RequestError 400 when it is malformed)."""
    if not isinstance(request, dict):
        raise RequestError(400, "the body must be a JSON object")
    missing = [k for k in ("goal", "observation", "admissible") if k not in request]
    if missing:
        raise RequestError(400, f"missing field(s): {', '.join(missing)}")
    goal, observation = request["goal"], request["observation"]
    admissible = request["admissible"]
    if not isinstance(goal, str) or not isinstance(observation, str):
        raise RequestError(400, "goal and observation must be strings")
    if not isinstance(admissible, list) or not all(isinstance(a, str) for a in admissible):
        raise RequestError(400, "admissible must be a list of action texts")
    if not admissible:
        raise RequestError(400, "admissible is empty: give at least one action")
    previous = request.get("previous_action")
    if previous is not None and not isinstance(previous, str):
        raise RequestError(400, "previous_action must be a string")
    objects = request.get("objects")
    if objects is not None and (
        not isinstance(objects, dict)
        or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0
                   for v in objects.values())
    ):
        raise RequestError(400, "objects must map object names to scene ids (integers >= 0)")
    top = request.get("top")
    if top is not None and (not isinstance(top, int) or isinstance(top, bool) or top < 0):
        raise RequestError(400, "top must be an integer >= 0")
    try:
        if request.get("admissible_ids") is not None:
            ids = policy.check_ids(request["admissible_ids"], len(admissible))
        else:
            ids = policy.ids_of(admissible, skills)
    except PolicyError as error:
        raise RequestError(400, str(error)) from None
    text = compose_observation(goal, observation, previous)
    if skills.names:
        text = skills.to_template_words(text)
    decision = policy.decide(text, admissible, ids)
    alternatives = [{"action": admissible[k], "q": float(decision.values[k])}
                    for k in decision.order[1:]]
    if top is not None:
        alternatives = alternatives[:top]
    template = decision.ids[0]
    names = action_names(policy, decision.ids)
    return {
        "action": decision.action,
        "index": decision.index,
        "q": decision.q,
        "action_ids": list(decision.ids),
        "alternatives": alternatives,
        "program": program_line(template, names, objects),
        "skill": skills.rename(template, _canonical_text(template, names)),
        "skill_name": skills.skill_name(template),
    }


def _canonical_text(template: int, names: list[str]) -> str:
    from vias.home.actions import TEMPLATES

    words, slots = [], iter(names)
    for word in TEMPLATES[template].text.split():
        words.append(f"the {next(slots)}" if word == "OBJ" else word)
    return " ".join(words)


class PolicyServer(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, address, policy: LoadedPolicy, skills: SkillMap | None = None,
                 quiet: bool = True, timeout: float | None = TIMEOUT_SECONDS):
        self.policy = policy
        self.skills = skills or SkillMap()
        self.quiet = quiet
        handler = type("_TimedHandler", (_Handler,), {"timeout": timeout})
        super().__init__(address, handler)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}"


class _Handler(BaseHTTPRequestHandler):
    server: PolicyServer
    server_version = "vias-serve"
    protocol_version = "HTTP/1.1"
    # the headers and the body go out in two writes: without TCP_NODELAY the body waits for
    # the client's delayed ACK of the headers (40 ms a request on Linux)
    disable_nagle_algorithm = True

    def do_GET(self):
        self._route("GET")

    def do_POST(self):
        self._route("POST")

    def do_PUT(self):
        self._route("PUT")

    def do_DELETE(self):
        self._route("DELETE")

    def do_PATCH(self):
        self._route("PATCH")

    def _route(self, method: str) -> None:
        path = urlsplit(self.path).path.rstrip("/") or "/"
        try:
            if ROUTES.get(path) != method:
                self._drain()  # keep the connection usable for the next request
            if path not in ROUTES:
                raise RequestError(404, f"no endpoint {path}: use GET /health or POST /act")
            if ROUTES[path] != method:
                raise RequestError(405, f"{path} takes {ROUTES[path]}, not {method}")
            if path == "/health":
                self._send(200, {"status": "ok", **self.server.policy.describe()})
            else:
                request = self._read_json()
                self._send(200, answer(self.server.policy, request, self.server.skills))
        except (_HungUp, ConnectionError):
            self.close_connection = True
        except RequestError as error:
            headers = {"Allow": ROUTES[path]} if error.status == 405 else {}
            self._answer_error(error.status, {"error": str(error)}, headers)
        except Exception as error:  # a bug: answer 500 rather than drop the connection
            self._answer_error(500, {"error": f"internal error: {type(error).__name__}: "
                                              f"{error}"})

    def _answer_error(self, status: int, payload: dict[str, Any],
                      headers: dict[str, str] | None = None) -> None:
        try:
            self._send(status, payload, headers)
        except ConnectionError:  # the client is gone: nothing to tell it
            self.close_connection = True

    def _drain(self) -> None:
        length = self.headers.get("Content-Length")
        if length and length.isdigit() and int(length) <= MAX_BODY:
            try:
                self.rfile.read(int(length))
            except TimeoutError:
                self.close_connection = True
        elif length:
            self.close_connection = True

    def _discard(self, length: int) -> None:
        """Read a refused body (up to a bound) before the answer, so that the close that
        follows is not a reset that could reach the client before the answer does."""
        left = length if length <= DISCARD_LIMIT else 0
        try:
            while left > 0:
                chunk = self.rfile.read(min(left, 1 << 16))
                if not chunk:
                    break
                left -= len(chunk)
        except TimeoutError:
            pass

    def _read_json(self) -> Any:
        length = self.headers.get("Content-Length")
        if length is None:
            self.close_connection = True
            raise RequestError(411, "send the JSON body with a Content-Length header")
        if not length.isdigit():
            self.close_connection = True
            raise RequestError(400, "bad Content-Length")
        if int(length) > MAX_BODY:
            self.close_connection = True
            self._discard(int(length))
            raise RequestError(413, f"the body is over {MAX_BODY} bytes")
        try:
            body = self.rfile.read(int(length))
        except TimeoutError:
            self.close_connection = True
            raise RequestError(408, f"the body stopped arriving for {self.timeout:g} s; "
                               "send it whole") from None
        if len(body) < int(length):
            raise _HungUp
        try:
            return json.loads(body.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise RequestError(400, f"bad JSON: {error}") from None

    def _send(self, status: int, payload: dict[str, Any], headers: dict[str, str] | None = None):
        body = (json.dumps(payload) + "\n").encode("utf-8")
        self.send_response(status, HTTPStatus(status).phrase)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        if self.close_connection:  # so that a keep-alive client opens a new connection
            self.send_header("Connection", "close")
        for key, value in (headers or {}).items():
            self.send_header(key, value)
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args) -> None:
        if not self.server.quiet:
            sys.stderr.write(f"{self.address_string()} - {format % args}\n")


def make_server(policy: LoadedPolicy, host: str = "127.0.0.1", port: int = 8000,
                skills: SkillMap | None = None, quiet: bool = True,
                timeout: float | None = TIMEOUT_SECONDS) -> PolicyServer:
    """A server bound to ``host:port`` (port 0: a free port); call ``serve_forever``."""
    return PolicyServer((host, port), policy, skills, quiet, timeout)
