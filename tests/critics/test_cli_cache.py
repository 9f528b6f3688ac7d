"""``vias cache stats`` and ``vias cache clear``."""

from __future__ import annotations

import json

from critics_testlib import CountingCritic, plate_query

from vias.cli import main
from vias.critics import CachedCritic, CriticCache


def _fill(path, name="fake", n=3):
    inner = CountingCritic()
    inner.name = name
    critic = CachedCritic(inner, CriticCache(path))
    critic.score([plate_query(goal=f"g{i}") for i in range(n)])
    critic.close()


def test_stats_table_and_json(tmp_path, capsys):
    path = tmp_path / "c.sqlite"
    _fill(path)
    _fill(path, "openai:gpt-4o", 2)
    assert main(["cache", "stats", "--cache", str(path)]) == 0
    out = capsys.readouterr().out
    assert "entries: 5" in out and "openai:gpt-4o" in out and "fake-v1" in out
    assert main(["cache", "stats", "--cache", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["entries"] == 5 and len(data["groups"]) == 2


def test_stats_default_path_and_missing_file(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("VIAS_CACHE_DIR", str(tmp_path / "nowhere"))
    assert main(["cache", "stats", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["entries"] == 0
    assert not (tmp_path / "nowhere").exists()  # stats creates nothing


def test_clear(tmp_path, capsys, monkeypatch):
    path = tmp_path / "c.sqlite"
    _fill(path)
    _fill(path, "other", 2)
    monkeypatch.setattr("sys.stdin.isatty", lambda: False)
    assert main(["cache", "clear", "--cache", str(path)]) == 2  # refuses without --yes
    assert "--yes" in capsys.readouterr().err
    assert main(["cache", "clear", "--cache", str(path), "--critic", "other", "--yes"]) == 0
    assert "deleted 2 entries" in capsys.readouterr().out
    assert len(CriticCache(path)) == 3
    assert main(["cache", "clear", "--cache", str(path), "--yes"]) == 0
    assert len(CriticCache(path)) == 0


def test_clear_bad_input(tmp_path, capsys):
    assert main(["cache", "clear", "--cache", str(tmp_path / "missing.sqlite"), "--yes"]) == 2
    assert "no critic cache" in capsys.readouterr().err
    assert main(["cache", "stats", "--cache", str(tmp_path)]) == 2
    assert main(["cache"]) == 2
