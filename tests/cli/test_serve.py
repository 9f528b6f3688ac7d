"""`vias serve` (a real HTTP server on a free port) and `vias export` (VirtualHome programs)."""

from __future__ import annotations

import http.client
import json
import socket
import sys
import threading

import numpy as np
import pytest

from vias.cli import main
from vias.experiments.policy import (
    PROGRAM_LINE,
    LoadedPolicy,
    PolicyError,
    SkillMap,
    compose_observation,
    greedy_episode,
    parse_program,
    replay_program,
)
from vias.experiments.serve import MAX_BODY, make_server
from vias.home.env import HouseholdEnv
from vias.home.planner import plan
from vias.train.loop import train

_RUN: dict[str, object] = {}


@pytest.fixture
def run_folder(tmp_path_factory, tiny):
    """A policy warm-started by VIS on the exact oracle (it solves some test instances)."""
    if "folder" not in _RUN:
        folder = tmp_path_factory.mktemp("policy") / "run"
        config = tiny(method="tdqn-vis", critic="oracle", steps=0, eval_episodes=10)
        config.shaping.vis_observations, config.shaping.vis_updates = 300, 300
        config.shaping.vis_batch = 16
        train(config, folder, quiet=True)
        _RUN["folder"] = folder
    return _RUN["folder"]


@pytest.fixture
def policy(run_folder):
    return LoadedPolicy.from_run(run_folder)


@pytest.fixture
def server(policy, tmp_path):
    skills = tmp_path / "skills.json"
    skills.write_text(json.dumps({"walk to": "move to", "putback": "put down"}))
    httpd = make_server(policy, "127.0.0.1", 0, SkillMap.load(skills))
    thread = threading.Thread(target=httpd.serve_forever, args=(0.05,), daemon=True)
    thread.start()
    yield httpd
    httpd.shutdown()
    httpd.server_close()
    thread.join(5)


def request(server, method, path, body=None, raw=None, headers=None):
    host, port = server.server_address[:2]
    connection = http.client.HTTPConnection(host, port, timeout=30)
    data = raw if raw is not None else None if body is None else json.dumps(body).encode()
    connection.request(method, path, body=data, headers=headers or {})
    response = connection.getresponse()
    payload = json.loads(response.read() or b"null")
    connection.close()
    return response.status, payload, response


def test_health(server):
    status, payload, _ = request(server, "GET", "/health")
    assert status == 200
    assert payload["status"] == "ok" and payload["task"] == "setup-table"
    assert payload["method"] == "tdqn-vis"


def test_act_returns_an_admissible_action_and_sorted_alternatives(server, policy):
    env = HouseholdEnv("setup-table", "test")
    observation, info = env.reset(options={"instance_seed": 0})
    status, payload, _ = request(server, "POST", "/act", {
        "goal": info["goal"], "observation": observation, "admissible": info["admissible"]})
    assert status == 200, payload
    assert payload["action"] in info["admissible"]
    alternatives = payload["alternatives"]
    assert len(alternatives) == len(info["admissible"]) - 1
    assert payload["action"] not in [a["action"] for a in alternatives]
    qs = [a["q"] for a in alternatives]
    assert qs == sorted(qs, reverse=True) and payload["q"] >= qs[0]
    # the same choice as the policy on the environment's own ids
    decision = policy.decide(observation, info["admissible"], info["admissible_ids"])
    assert payload["action"] == decision.action
    assert payload["q"] == pytest.approx(decision.q)
    assert payload["action_ids"] == list(info["admissible_ids"][decision.index])
    # the description alone (goal and previous action added as in training), and given ids
    for body in (
        {"goal": info["goal"].rstrip("."), "observation": env.description,
         "admissible": info["admissible"]},
        {"goal": info["goal"], "observation": observation, "admissible": info["admissible"],
         "admissible_ids": info["admissible_ids"].tolist(), "top": 2},
    ):
        status, again, _ = request(server, "POST", "/act", body)
        assert status == 200 and again["action"] == payload["action"]
    assert len(again["alternatives"]) == 2


def test_text_actions_map_to_the_environment_ids(policy):
    rng = np.random.default_rng(0)
    for task in ("setup-table", "prepare-food", "turn-on-tv"):
        env = HouseholdEnv(task, "train")
        for seed in range(3):
            observation, info = env.reset(options={"instance_seed": seed})
            for _ in range(6):
                assert np.array_equal(policy.ids_of(info["admissible"]), info["admissible_ids"])
                assert compose_observation(info["goal"], env.description,
                                           env.previous_action) == observation
                action = info["admissible"][int(rng.integers(len(info["admissible"])))]
                observation, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break


def test_program_lines_and_skills(server):
    env = HouseholdEnv("setup-table", "test")
    observation, info = env.reset(options={"instance_seed": 1})
    walks = [a for a in info["admissible"] if a.startswith("walk to")]
    world = env.instance.world
    objects = {name: node for node, name in world.names.items()}
    status, payload, _ = request(server, "POST", "/act", {
        "goal": info["goal"], "observation": observation, "admissible": walks,
        "objects": objects})
    assert status == 200, payload
    action = env.admissible[env.admissible_texts.index(payload["action"])]
    assert payload["program"] == world.action_script(action)  # [walk] <kitchen> (11)
    assert PROGRAM_LINE.match(payload["program"])
    assert payload["skill"] == payload["action"].replace("walk to", "move to", 1)
    assert payload["skill_name"] == "move to"
    # without ids the line names the objects only; skill words are read back as walk
    renamed = [w.replace("walk to", "move to") for w in walks]
    status, named, _ = request(server, "POST", "/act", {
        "goal": info["goal"], "observation": observation, "admissible": renamed})
    assert status == 200, named
    assert named["action"] == payload["action"].replace("walk to", "move to", 1)
    assert named["program"].startswith("[walk] <") and "(" not in named["program"]


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (b"{not json", "bad JSON"),
        ([1, 2], "JSON object"),
        ({"goal": "g", "observation": "o"}, "missing field(s): admissible"),
        ({"observation": "o", "admissible": ["grab the plate"]}, "goal"),
        ({"goal": "g", "observation": "o", "admissible": []}, "admissible is empty"),
        ({"goal": "g", "observation": "o", "admissible": "grab the plate"}, "list"),
        ({"goal": "g", "observation": "o", "admissible": ["fly to the moon"]}, "'fly'"),
        ({"goal": "g", "observation": "o", "admissible": ["grab the unicorn"]}, "unicorn"),
        ({"goal": "g", "observation": "o", "admissible": ["grab the plate"],
          "admissible_ids": [[1, 2]]}, "admissible_ids"),
        ({"goal": "g", "observation": "o", "admissible": ["grab the plate"],
          "admissible_ids": [[99, 0, 0]]}, "template ids"),
        ({"goal": "g", "observation": "o", "admissible": ["grab the plate"],
          "objects": {"plate": "x"}}, "objects"),
        ({"goal": 3, "observation": "o", "admissible": ["grab the plate"]}, "strings"),
    ],
)
def test_bad_requests_get_400(server, body, message):
    raw = body if isinstance(body, bytes) else json.dumps(body).encode()
    status, payload, _ = request(server, "POST", "/act", raw=raw)
    assert status == 400
    assert message in payload["error"]


def test_wrong_paths_and_methods(server):
    status, payload, _ = request(server, "GET", "/nowhere")
    assert status == 404 and "/act" in payload["error"]
    status, _, response = request(server, "GET", "/act")
    assert status == 405 and response.getheader("Allow") == "POST"
    status, _, response = request(server, "POST", "/health", {"x": 1})
    assert status == 405 and response.getheader("Allow") == "GET"
    status, _, _ = request(server, "DELETE", "/act")
    assert status == 405
    # the server still answers after errors
    assert request(server, "GET", "/health")[0] == 200


def _raw(server, data: bytes, timeout: float = 10) -> bytes:
    """Send ``data`` on a fresh connection; what comes back until the server closes it."""
    with socket.create_connection(server.server_address[:2], timeout=timeout) as sock:
        sock.sendall(data)
        sock.shutdown(socket.SHUT_WR)
        received = b""
        while chunk := sock.recv(1 << 16):
            received += chunk
    return received


def test_a_refused_body_is_answered_and_the_close_announced(server, policy):
    """A keep-alive client is told the connection closes, so its next request opens a new
    one instead of meeting a closed socket; a body far over the limit still gets its 413."""
    host, port = server.server_address[:2]
    connection = http.client.HTTPConnection(host, port, timeout=30)
    for size in (MAX_BODY + 1, 8 * MAX_BODY):
        connection.request("POST", "/act", body=b" " * size)
        response = connection.getresponse()
        assert response.status == 413 and b"over" in response.read()
        assert response.getheader("Connection") == "close"
        connection.close()
    connection.request("GET", "/health")  # the same client object goes on
    assert connection.getresponse().status == 200


def test_a_client_that_hangs_up_mid_body_costs_an_answer_to_nobody(server, capfd):
    partial = (b"POST /act HTTP/1.1\r\nHost: x\r\nContent-Length: 500\r\n\r\n"
               b'{"goal": "put the')
    for _ in range(20):
        assert _raw(server, partial) == b""  # no answer: nobody to read it
    assert request(server, "GET", "/health")[0] == 200
    assert "Traceback" not in capfd.readouterr().err


def test_a_stalled_body_gets_408_and_an_idle_connection_is_closed(policy):
    httpd = make_server(policy, "127.0.0.1", 0, timeout=0.3)
    thread = threading.Thread(target=httpd.serve_forever, args=(0.05,), daemon=True)
    thread.start()
    try:
        with socket.create_connection(httpd.server_address[:2], timeout=10) as sock:
            sock.sendall(b"POST /act HTTP/1.1\r\nHost: x\r\nContent-Length: 500\r\n\r\n{")
            answer = sock.recv(1 << 16)  # the rest never comes
            assert answer.startswith(b"HTTP/1.1 408 ") and b"Connection: close" in answer
        with socket.create_connection(httpd.server_address[:2], timeout=10) as sock:
            assert sock.recv(10) == b""  # idle: closed after the timeout, not held forever
    finally:
        httpd.shutdown()
        httpd.server_close()
        thread.join(5)


def test_skill_maps(tmp_path):
    path = tmp_path / "skills.toml"
    path.write_text('"walk to" = "move to"\ngrab = "pick"\n')
    skills = SkillMap.load(path)
    assert skills.rename(0, "walk to the kitchentable") == "move to the kitchentable"
    assert skills.rename(1, "grab the plate") == "pick the plate"
    assert skills.rename(2, "put the plate on the table") == "put the plate on the table"
    assert SkillMap({"walk": "move to"}).rename(0, "walk to the sofa") == "move to the sofa"
    with pytest.raises(PolicyError, match="unknown key"):
        SkillMap({"teleport": "jump"})
    (tmp_path / "bad.json").write_text("[1]")
    with pytest.raises(PolicyError, match="mapping"):
        SkillMap.load(tmp_path / "bad.json")


def test_export_writes_programs_that_replay(run_folder, tmp_path, capsys):
    policy = LoadedPolicy.from_run(run_folder)
    outcomes = {seed: greedy_episode(policy, seed).success for seed in range(10)}
    assert any(outcomes.values()), "the VIS-trained policy should solve some test instance"
    tried = {True: False, False: False}
    env = HouseholdEnv("setup-table", "test", protocol=policy.config.protocol,
                       home_seed=policy.config.home_seed)
    for seed, success in outcomes.items():
        if tried[success]:
            continue
        tried[success] = True
        out = tmp_path / f"program-{seed}.txt"
        assert main(["export", "--checkpoint", str(run_folder), "--seed", str(seed),
                     "--out", str(out)]) == 0
        header, lines = parse_program(out.read_text())
        assert header["success"].startswith("yes" if success else "no")
        assert header["goal"] and "Setup Table" in header["task"]
        assert header["protocol"] == f"{policy.config.protocol} (home seed 0)"
        assert lines and all(PROGRAM_LINE.match(line) for line in lines), lines
        replayed, steps = replay_program(env, seed, lines)
        assert replayed == success and steps == len(lines)
    capsys.readouterr()
    assert main(["export", "--checkpoint", str(run_folder), "--seed", "0"]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("# vias export")


def test_replay_of_the_optimal_program_succeeds():
    env = HouseholdEnv("prepare-food", "test")
    env.reset(options={"instance_seed": 2})
    world = env.instance.world
    lines = [world.action_script(a) for a in plan(env.instance, env.state)]
    assert all(PROGRAM_LINE.match(line) for line in lines)
    assert replay_program(env, 2, lines) == (True, len(lines))
    with pytest.raises(PolicyError, match="not possible"):
        replay_program(env, 2, list(reversed(lines)))


def test_cli_errors(tmp_path, run_folder):
    assert main(["export", "--checkpoint", str(tmp_path)]) == 2
    assert main(["serve", "--checkpoint", str(tmp_path)]) == 2
    (tmp_path / "skills.json").write_text('{"fly": "x"}')
    assert main(["serve", "--checkpoint", str(run_folder), "--skill-map",
                 str(tmp_path / "skills.json")]) == 2


def test_the_soak_benchmark_in_brief(run_folder, tmp_path, monkeypatch):
    """benchmarks/studies/serve_soak.py for a few seconds: every kind of request it mixes in gets
    the answer it should, with no 5xx, no connection error and no traceback."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "studies" / "serve_soak.py"
    spec = importlib.util.spec_from_file_location("serve_soak", path)
    soak = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "serve_soak", soak)  # its dataclasses look it up there
    spec.loader.exec_module(soak)
    out = tmp_path / "soak.json"
    soak.main(["--checkpoint", str(run_folder), "--seconds", "4", "--bucket", "2",
               "--clients", "3", "--rate", "0", "--max-requests", "400", "--states", "30",
               "--json", str(out)])
    figures = json.loads(out.read_text())
    assert figures["requests"] > 20
    assert figures["unexpected"] == {}
    assert not [s for s in figures["statuses"] if s.startswith("5") or s == "conn-error"]
    assert {"200", "400", "413"} <= set(figures["statuses"])
    goals = {g["goal"].split(" (")[0]: g["met"] for g in figures["goals"]}
    assert goals["no 5xx and no connection error"]
    assert goals["the server wrote no traceback"]
