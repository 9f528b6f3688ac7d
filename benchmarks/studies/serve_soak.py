"""Soak test of `vias serve`: a long load of good and bad requests on loopback.

    python benchmarks/studies/serve_soak.py [--checkpoint RUN] [--seconds 600] [--clients 4]
                                    [--rate 20] [--max-requests 60000] [--bucket 60]

Starts `vias serve` on a free loopback port (``--checkpoint``: a run folder; without it, a
small run is trained first with `vias train` into a temporary folder) and runs ``--clients``
client threads against it for ``--seconds``, each on its own keep-alive connection, each
paced to ``--rate`` requests a second (0: as fast as the server answers), all together
stopping at ``--max-requests``. Mixed in with the valid ``POST /act`` requests (observations
and admissible actions of real Setup Table states), 15.5% in all: ``GET /health``, bad
JSON, a JSON that is not an object, missing fields, action words the policy does not know, a
wrong method, an unknown path, a body over the 1 MiB limit, and a client that hangs up
halfway through its body (each client begins with one of every kind, then draws them).
Every ``--bucket`` seconds (a minute by default) it prints the requests served, the answers
by status, client-side connection errors, the p50 and p99 latency of the valid ``/act``
requests and the server's resident memory (VmRSS of /proc/PID/status, Linux).

Goals, checked at the end (exit code 1 when one is missed): no 5xx answer and no
connection error on a request the server should answer; the p99 of the last bucket within
1.5x that of the first; the server's resident memory at the end within 10% of its size at
the end of the first bucket. ``--json FILE`` keeps every figure.
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import random
import re
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

BODY_LIMIT = 1 << 20  # vias.experiments.serve.MAX_BODY
# kind of request -> share of the requests (the rest are valid /act requests)
BAD_MIX = {
    "health": 0.03,
    "bad-json": 0.03,
    "not-an-object": 0.02,
    "missing-field": 0.02,
    "unknown-words": 0.02,
    "wrong-method": 0.01,
    "unknown-path": 0.01,
    "oversized": 0.01,
    "hang-up": 0.005,
}
EXPECTED_STATUS = {"act": 200, "health": 200, "bad-json": 400, "not-an-object": 400,
                   "missing-field": 400, "unknown-words": 400, "wrong-method": 405,
                   "unknown-path": 404, "oversized": 413}
TRAIN_FLAGS = ["--task", "setup-table", "--method", "tdqn", "--steps", "300", "--eval-every",
               "300", "--eval-episodes", "2", "--checkpoint-every", "300", "--quiet"]


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkpoint", help="a run folder to serve (default: train one)")
    parser.add_argument("--seconds", type=float, default=600.0, help="how long (default 600)")
    parser.add_argument("--clients", type=int, default=4, help="client threads (default 4)")
    parser.add_argument("--rate", type=float, default=20.0,
                        help="requests a second per client (default 20; 0: unpaced)")
    parser.add_argument("--max-requests", type=int, default=60_000,
                        help="stop after this many requests in all (default 60000)")
    parser.add_argument("--bucket", type=float, default=60.0,
                        help="seconds per line of figures (default 60)")
    parser.add_argument("--states", type=int, default=300,
                        help="distinct environment states asked about (default 300)")
    parser.add_argument("--json", help="write every figure to this file")
    args = parser.parse_args(argv)
    if args.seconds <= 0 or args.clients < 1 or args.bucket <= 0 or args.max_requests < 1:
        parser.error("--seconds, --bucket must be > 0; --clients, --max-requests >= 1")
    return args


# -- the server ---------------------------------------------------------------------------
def train_small_run(folder: Path) -> None:
    print(f"training a small run to serve: vias train --out {folder} {' '.join(TRAIN_FLAGS)}",
          flush=True)
    subprocess.run([sys.executable, "-m", "vias", "train", "--out", str(folder), *TRAIN_FLAGS],
                   check=True)


def start_server(checkpoint: Path) -> tuple[subprocess.Popen, str, int]:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    process = subprocess.Popen(
        [sys.executable, "-m", "vias", "serve", "--checkpoint", str(checkpoint), "--port", "0",
         "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    line = process.stdout.readline()
    if " on http://" not in line:
        process.kill()
        raise SystemExit(f"vias serve did not start: {line}{process.stderr.read()}")
    found = re.search(r" on http://([^:/\s]+):(\d+)", line)
    if found is None:
        process.kill()
        raise SystemExit(f"vias serve did not say where it listens: {line}")
    host, port = found[1], int(found[2])
    threading.Thread(target=_drain, args=(process.stdout, None), daemon=True).start()
    threading.Thread(target=_drain, args=(process.stderr, SERVER_ERRORS), daemon=True).start()
    return process, host, port


SERVER_ERRORS: list[str] = []  # what the server wrote on stderr (tracebacks, if any)


def _drain(stream, keep: list[str] | None) -> None:
    for line in stream:  # read, or a full pipe would block the server
        if keep is not None:
            keep.append(line.rstrip())


def resident_mib(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


# -- the requests -------------------------------------------------------------------------
def real_states(count: int, seed: int = 0) -> list[dict]:
    """(goal, observation, admissible) of states a random policy meets on Setup Table."""
    from vias.home.env import HouseholdEnv

    env = HouseholdEnv("setup-table", split="train", protocol="paper")
    rng = random.Random(seed)
    states: dict[str, dict] = {}
    observation, info = env.reset(seed=seed)
    while len(states) < count:
        states.setdefault(observation, {"goal": env.goal_text, "observation": observation,
                                        "admissible": list(info["admissible"])})
        action = rng.choice(info["admissible"])
        observation, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            observation, info = env.reset()
    return list(states.values())


def pick_kind(rng: random.Random) -> str:
    draw = rng.random()
    for kind, share in BAD_MIX.items():
        if draw < share:
            return kind
        draw -= share
    return "act"


def request_of(kind: str, state: dict) -> tuple[str, str, bytes | None]:
    """(method, path, body) of a request of this kind."""
    if kind == "act":
        return "POST", "/act", json.dumps(state).encode()
    if kind == "health":
        return "GET", "/health", None
    if kind == "bad-json":
        return "POST", "/act", b'{"goal": "put the plate on'
    if kind == "not-an-object":
        return "POST", "/act", b"[1, 2, 3]"
    if kind == "missing-field":
        return "POST", "/act", json.dumps({"goal": state["goal"]}).encode()
    if kind == "unknown-words":
        return "POST", "/act", json.dumps({**state, "admissible": ["teleport to the moon"]}
                                          ).encode()
    if kind == "wrong-method":
        return "GET", "/act", None
    if kind == "unknown-path":
        return "POST", "/nowhere", b"{}"
    if kind == "oversized":
        return "POST", "/act", b" " * (BODY_LIMIT + 4096)
    raise ValueError(kind)


@dataclass
class Record:
    start: float  # seconds since the soak began
    kind: str
    status: int | None  # None: a connection error
    latency: float
    error: str = ""


@dataclass
class Shared:
    host: str
    port: int
    deadline: float
    max_requests: int
    sent: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)
    records: list[Record] = field(default_factory=list)

    def claim(self) -> bool:
        with self.lock:
            if self.sent >= self.max_requests or time.monotonic() >= self.deadline:
                return False
            self.sent += 1
            return True


def hang_up(host: str, port: int) -> None:
    """Headers that announce a body, half of it, and the connection closed."""
    with socket.create_connection((host, port), timeout=10) as sock:
        sock.sendall(b"POST /act HTTP/1.1\r\nHost: soak\r\nContent-Type: application/json\r\n"
                     b"Content-Length: 400\r\n\r\n" + b'{"goal": "put the plate')


def client(index: int, shared: Shared, states: list[dict], rate: float, began: float) -> None:
    rng = random.Random(index)
    connection = http.client.HTTPConnection(shared.host, shared.port, timeout=30)
    interval = 1.0 / rate if rate > 0 else 0.0
    next_time = time.monotonic()
    kinds = ["act", *BAD_MIX]
    first = kinds[index % len(kinds):] + kinds[:index % len(kinds)]  # every kind at least once
    while shared.claim():
        if interval:  # a client that fell behind does not catch up in a burst
            next_time = max(next_time, time.monotonic()) + interval * rng.uniform(0.5, 1.5)
            pause = next_time - time.monotonic()
            if pause > 0:
                time.sleep(pause)
        kind = first.pop(0) if first else pick_kind(rng)
        started = time.monotonic()
        if kind == "hang-up":
            try:
                hang_up(shared.host, shared.port)
                status, error = 0, ""
            except OSError as problem:
                status, error = None, f"{type(problem).__name__}: {problem}"
            record = Record(started - began, kind, status, time.monotonic() - started, error)
            with shared.lock:
                shared.records.append(record)
            continue
        method, path, body = request_of(kind, rng.choice(states))
        headers = {"Content-Type": "application/json"} if body is not None else {}
        try:
            connection.request(method, path, body=body, headers=headers)
            response = connection.getresponse()
            response.read()
            status, error = response.status, ""
            if response.getheader("Connection", "").lower() == "close":
                connection.close()
        except (OSError, http.client.HTTPException) as problem:
            status, error = None, f"{type(problem).__name__}: {problem}"
            connection.close()
        record = Record(started - began, kind, status, time.monotonic() - started, error)
        with shared.lock:
            shared.records.append(record)
    connection.close()


# -- the figures --------------------------------------------------------------------------
def bucket_figures(records: list[Record], rss: list[tuple[float, float]], bucket: float,
                   seconds: float) -> list[dict]:
    count = max(1, int(np.ceil(seconds / bucket - 1e-9)))
    rows = []
    for k in range(count):
        low, high = k * bucket, (k + 1) * bucket
        mine = [r for r in records if low <= r.start < high]
        act = [r.latency * 1000 for r in mine if r.kind == "act" and r.status == 200]
        statuses = Counter(str(r.status) if r.status is not None else "conn-error"
                           for r in mine if r.kind != "hang-up")
        memory = [m for t, m in rss if low <= t < high]
        rows.append({
            "from_s": low,
            "requests": len(mine),
            "statuses": dict(sorted(statuses.items())),
            "p50_ms": float(np.percentile(act, 50)) if act else None,
            "p99_ms": float(np.percentile(act, 99)) if act else None,
            "rss_mib": memory[-1] if memory else None,
        })
    return rows


def print_table(rows: list[dict], bucket: float) -> None:
    unit = "minute" if bucket == 60 else f"{bucket:g} s"
    print(f"\n{unit:>8} {'requests':>8} {'2xx':>6} {'4xx':>5} {'5xx':>4} {'conn err':>8} "
          f"{'p50 ms':>7} {'p99 ms':>7} {'RSS MiB':>8}")
    for k, row in enumerate(rows, start=1):
        statuses = row["statuses"]
        by_class = Counter()
        for status, n in statuses.items():
            by_class["err" if status == "conn-error" else status[0]] += n

        def fmt(value, digits=1):
            return "-" if value is None else f"{value:.{digits}f}"

        print(f"{k:>8} {row['requests']:>8} {by_class['2']:>6} {by_class['4']:>5} "
              f"{by_class['5']:>4} {by_class['err']:>8} {fmt(row['p50_ms'], 2):>7} "
              f"{fmt(row['p99_ms'], 2):>7} {fmt(row['rss_mib']):>8}")


def main(argv=None) -> int:
    args = parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="vias-soak-") as scratch:
        checkpoint = Path(args.checkpoint) if args.checkpoint else Path(scratch) / "run"
        if not args.checkpoint:
            train_small_run(checkpoint)
        states = real_states(args.states)
        server, host, port = start_server(checkpoint)
        try:
            return soak(args, server, host, port, states)
        finally:
            server.terminate()
            try:
                server.wait(timeout=10)
            except subprocess.TimeoutExpired:
                server.kill()


def soak(args, server: subprocess.Popen, host: str, port: int, states: list[dict]) -> int:
    print(f"soak: {args.clients} client(s) at {args.rate:g} request(s)/s each for "
          f"{args.seconds:g} s (at most {args.max_requests} requests) against vias serve "
          f"(pid {server.pid}) on {host}:{port}", flush=True)
    began = time.monotonic()
    shared = Shared(host, port, began + args.seconds, args.max_requests)
    rss: list[tuple[float, float]] = []
    stop = threading.Event()

    def sample() -> None:
        while not stop.is_set():
            value = resident_mib(server.pid)
            if value is not None:
                rss.append((time.monotonic() - began, value))
            stop.wait(min(5.0, args.bucket / 4))

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    clients = [threading.Thread(target=client, args=(k, shared, states, args.rate, began))
               for k in range(args.clients)]
    for thread in clients:
        thread.start()
    for thread in clients:
        thread.join()
    elapsed = time.monotonic() - began
    final_rss = resident_mib(server.pid)
    if final_rss is not None:
        rss.append((min(elapsed, args.seconds) - 1e-6, final_rss))
    stop.set()
    sampler.join()

    records = shared.records
    rows = bucket_figures(records, rss, args.bucket, min(elapsed, args.seconds))
    print_table(rows, args.bucket)
    statuses = Counter(str(r.status) if r.status is not None else "conn-error"
                       for r in records if r.kind != "hang-up")
    unexpected = Counter((r.kind, str(r.status)) for r in records
                         if r.kind != "hang-up" and r.status != EXPECTED_STATUS[r.kind])
    served = sum(1 for r in records if r.status is not None and r.kind != "hang-up")
    print(f"\n{len(records)} requests in {elapsed:.0f} s, {served} answered; by status: "
          + ", ".join(f"{s}: {n}" for s, n in sorted(statuses.items()))
          + f"; {sum(r.kind == 'hang-up' for r in records)} clients hung up mid-body")
    if unexpected:
        print("answers other than expected: " + ", ".join(
            f"{kind} -> {status}: {n}" for (kind, status), n in sorted(unexpected.items())))
    errors = Counter(r.error for r in records if r.error)
    for error, n in errors.most_common(5):
        print(f"  {n} x {error}")
    timed = [row for row in rows if row["p99_ms"] is not None]
    sized = [row for row in rows if row["rss_mib"] is not None]
    fivexx = sum(n for s, n in statuses.items() if s.startswith("5"))
    goals = [("no 5xx and no connection error", fivexx == 0 and "conn-error" not in statuses)]
    if len(timed) >= 2:
        ratio = timed[-1]["p99_ms"] / timed[0]["p99_ms"]
        goals.append((f"p99 of the last bucket {timed[-1]['p99_ms']:.2f} ms within 1.5x of the "
                      f"first {timed[0]['p99_ms']:.2f} ms (x{ratio:.2f})", ratio <= 1.5))
    if len(sized) >= 2:
        growth = sized[-1]["rss_mib"] / sized[0]["rss_mib"] - 1
        goals.append((f"resident memory {sized[0]['rss_mib']:.1f} -> {sized[-1]['rss_mib']:.1f}"
                      f" MiB ({growth:+.1%}) grows under 10%", growth < 0.10))
    for text, met in goals:
        print(f"{'met ' if met else 'MISSED'} {text}")
    tracebacks = sum("Traceback" in line for line in SERVER_ERRORS)
    goals.append((f"the server wrote no traceback ({tracebacks}; {len(SERVER_ERRORS)} lines on "
                  "its stderr)", tracebacks == 0))
    print(f"{'met ' if tracebacks == 0 else 'MISSED'} {goals[-1][0]}")
    for line in SERVER_ERRORS[:10]:
        print(f"  server: {line}")
    if server.poll() is not None:
        print(f"the server exited with code {server.returncode}")
        goals.append(("the server ran to the end", False))
    if args.json:
        Path(args.json).write_text(json.dumps({
            "args": vars(args), "buckets": rows, "statuses": dict(statuses),
            "unexpected": {f"{k} -> {s}": n for (k, s), n in unexpected.items()},
            "goals": [{"goal": t, "met": m} for t, m in goals], "seconds": elapsed,
            "requests": len(records)}, indent=1) + "\n")
    return 0 if all(met for _, met in goals) else 1


if __name__ == "__main__":
    sys.exit(main())
