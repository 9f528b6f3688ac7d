"""A full disk costs no data: the write that fails leaves what was there, the run ends in one
line that says the disk is full, and a rerun resumes as from a kill."""

from __future__ import annotations

import errno
import os
import sqlite3
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kill_testlib import train_command
from vias.cli import main
from vias.critics.base import Critic
from vias.critics.cache import CachedCritic, CriticCache
from vias.train import checkpoint as ckpt
from vias.train.folder import NONDETERMINISTIC_COLUMNS, RunFolder
from vias.train.loop import Trainer, train

FULL = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def comparable(out: Path) -> list[dict[str, str]]:
    rows = RunFolder(out).read_metrics()
    return [{k: v for k, v in row.items() if k not in NONDETERMINISTIC_COLUMNS} for row in rows]


def _argv(out: Path, config) -> list[str]:
    return train_command(out, config)[3:]  # without "python -m vias"


def _leftovers(out: Path) -> list[str]:
    return [p.name for p in out.iterdir() if ".tmp-" in p.name]


def _expect_disk_full(code: int, err: str, path: Path) -> None:
    assert code == 2, err
    assert err.strip() == (
        f"vias train: error: the disk is full (writing {path}: no space left on the device); "
        "free some space and rerun the same command (a run resumes from its last checkpoint)")


@pytest.fixture
def config(tiny):
    return tiny(steps=240, checkpoint_every=80, eval_every=80)


@pytest.fixture
def reference(config, tmp_path):
    out = tmp_path / "reference"
    train(config, out, quiet=True)
    return comparable(out)


def test_a_full_disk_at_a_checkpoint(config, reference, tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    save, calls = torch.save, []

    def save_until_full(payload, handle, *args, **kwargs):
        calls.append(payload["step"])
        if len(calls) == 3:  # the checkpoint of step 160: half of it written, then full
            handle.write(b"\x80\x02 half a checkpoint")
            raise FULL
        return save(payload, handle, *args, **kwargs)

    monkeypatch.setattr(torch, "save", save_until_full)
    _expect_disk_full(main(_argv(out, config)), capsys.readouterr().err, out / "checkpoint.pt")
    monkeypatch.undo()

    assert calls == [0, 80, 160]
    assert ckpt.read(out / "checkpoint.pt")["step"] == 80  # the previous checkpoint stays
    assert ckpt.read(out / "checkpoint.prev.pt")["step"] == 0
    assert comparable(out) == reference[:3]  # every row evaluated before the full disk
    assert not _leftovers(out)  # the half-written file is gone: its space is free again
    assert main(_argv(out, config)) == 0  # space freed: the rerun resumes from step 80
    assert comparable(out) == reference


@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="needs /proc (Linux)")
def test_a_full_disk_at_the_metrics(config, reference, tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    fsync, metrics_writes = os.fsync, []

    def fsync_until_full(descriptor):
        if Path(os.readlink(f"/proc/self/fd/{descriptor}")).name.startswith(".metrics.csv"):
            metrics_writes.append(descriptor)
            if len(metrics_writes) == 3:  # the rows up to step 160, on their way to disk
                raise FULL
        return fsync(descriptor)

    monkeypatch.setattr(os, "fsync", fsync_until_full)
    _expect_disk_full(main(_argv(out, config)), capsys.readouterr().err, out / "metrics.csv")
    monkeypatch.undo()

    assert comparable(out) == reference[:2]  # the file as it was before that write
    assert ckpt.read(out / "checkpoint.pt")["step"] == 80
    assert not _leftovers(out)
    assert main(_argv(out, config)) == 0
    assert comparable(out) == reference


class IndexCritic(Critic):
    """A cacheable critic of fixed answers: action i of n is worth (i + 1) / (n + 1)."""

    name = "index"
    model = "index-1"
    prompt_version = "index-v1"

    def score(self, queries):
        return [np.arange(1, len(q.actions) + 1, dtype=float) / (len(q.actions) + 1)
                for q in queries]


def _full_after(monkeypatch, writes: int) -> list[int]:
    """SQLite's own full database (SQLITE_FULL, what a full disk gives) after ``writes``
    batches of answers: a page limit at the size the cache has then. Returns the sizes of
    the batches stored."""
    put_many, stored = CriticCache.put_many, []

    def put_until_full(self, rows):
        rows = list(rows)
        if len(stored) >= writes:
            conn = self._connect()
            pages = conn.execute("PRAGMA page_count").fetchone()[0]
            conn.execute(f"PRAGMA max_page_count = {pages}")
        put_many(self, rows)
        stored.append(len(rows))

    monkeypatch.setattr(CriticCache, "put_many", put_until_full)
    return stored


def test_a_full_disk_at_the_critic_cache(tiny, tmp_path, monkeypatch):
    config = tiny(method="tdqn-vas", critic="minilm", steps=240, checkpoint_every=80,
                  eval_every=80)
    config.shaping.query_every = 1

    def run(out: Path, cache: Path):
        return Trainer(config, out, quiet=True,
                       critic=CachedCritic(IndexCritic(), CriticCache(cache))).run()

    run(tmp_path / "reference", tmp_path / "reference.sqlite")
    reference = comparable(tmp_path / "reference")
    cache_path, out = tmp_path / "cache.sqlite", tmp_path / "run"
    stored = _full_after(monkeypatch, writes=20)
    with pytest.raises(OSError) as caught:
        run(out, cache_path)
    monkeypatch.undo()

    assert caught.value.errno == errno.ENOSPC and caught.value.filename == str(cache_path)
    with sqlite3.connect(cache_path) as conn:  # every answer stored before is there
        assert conn.execute("SELECT COUNT(*) FROM answers").fetchone()[0] == sum(stored) > 0
    step = ckpt.read(out / "checkpoint.pt")["step"]
    rows = comparable(out)
    assert rows == reference[:len(rows)] and int(rows[-1]["step"]) >= step
    result = run(out, cache_path)  # space freed
    assert result.resumed_from == step
    assert comparable(out) == reference


def test_a_full_critic_cache_is_one_line_that_says_the_disk_is_full(tmp_path, monkeypatch):
    from vias.cli import errors

    cache = CriticCache(tmp_path / "c.sqlite")
    _full_after(monkeypatch, writes=0)
    with pytest.raises(OSError) as caught:
        cache.put_many([(f"k{i}", {"critic": "x"}, "score", "[0.5]" * 100, 0.0)
                        for i in range(500)])
    assert len(cache) == 0  # the batch is rolled back whole
    assert errors.is_expected(caught.value)
    assert errors.message(caught.value) == (
        f"the disk is full (writing {tmp_path / 'c.sqlite'}: no space left on the device); "
        "free some space and rerun the same command (a run resumes from its last checkpoint)")


_WRITE_STAGES = ("open", "write", "fsync", "replace")


@settings(max_examples=50, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(before=st.text(max_size=200), after=st.text(max_size=200),
       stage=st.sampled_from(_WRITE_STAGES))
def test_an_atomic_write_that_fails_leaves_the_file_as_it_was(tmp_path_factory, before, after,
                                                              stage):
    folder = tmp_path_factory.mktemp("atomic")
    path = folder / "metrics.csv"
    ckpt.write_text_atomic(path, before)
    real = {"open": open, "fsync": os.fsync, "replace": os.replace}

    class Full:
        def __init__(self, handle):
            self.handle = handle

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.handle.close()

        def write(self, text):
            self.handle.write(text[: len(text) // 2])
            raise FULL

        def __getattr__(self, name):
            return getattr(self.handle, name)

    def failing(name):
        def call(*args, **kwargs):
            if name == "open":
                handle = real["open"](*args, **kwargs)
                if stage == "open":
                    handle.close()
                    raise FULL
                return Full(handle) if stage == "write" else handle
            if name == stage:
                raise FULL
            return real[name](*args, **kwargs)
        return call

    patches = {"open": ("builtins", "open"), "fsync": (os, "fsync"),
               "replace": (os, "replace")}
    with pytest.MonkeyPatch.context() as patch:
        for name, (owner, attribute) in patches.items():
            patch.setattr(sys.modules[owner] if isinstance(owner, str) else owner, attribute,
                          failing(name))
        with pytest.raises(OSError) as caught:
            ckpt.write_text_atomic(path, after)
    assert caught.value.errno == errno.ENOSPC
    assert caught.value.filename == str(path)  # the error names the file, not the temporary
    assert path.read_bytes().decode("utf-8") == before  # bytes: read_text would turn \r to \n
    assert [p.name for p in folder.iterdir()] == ["metrics.csv"]
