import json

import pytest

from vias.train.folder import RunFolder, RunFolderError
from vias.train.loop import train


def test_a_folder_with_another_config_is_refused_and_kept(tmp_path, tiny):
    out = tmp_path / "run"
    train(tiny(steps=80), out, quiet=True)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    with pytest.raises(RunFolderError, match=r"different config \(seed: 0 there, 1 now"):
        train(tiny(steps=80, seed=1), out, quiet=True)
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == before


def test_a_finished_run_does_nothing_when_run_again(tmp_path, tiny):
    out = tmp_path / "run"
    first = train(tiny(steps=80), out, quiet=True)
    assert RunFolder(out).finished
    stamp = (out / "checkpoint.pt").stat().st_mtime_ns
    again = train(tiny(steps=80), out, quiet=True)
    assert again.finished and again.resumed_from is None
    assert (out / "checkpoint.pt").stat().st_mtime_ns == stamp
    assert [r["step"] for r in again.metrics] == [str(r["step"]) for r in first.metrics]


def test_a_run_writes_its_outputs(tmp_path, tiny):
    out = tmp_path / "run"
    train(tiny(steps=160), out, quiet=True)
    config = json.loads((out / "config.json").read_text())
    assert config["task"] == "setup-table" and config["agent"]["hidden_size"] == 32
    rows = RunFolder(out).read_metrics()
    assert [int(r["step"]) for r in rows] == [0, 80, 160]
    assert all(0.0 <= float(r["success_rate"]) <= 1.0 for r in rows)
    assert rows[-1]["loss"] != ""  # learning happened after learning_starts
    assert any((out / "events").iterdir())  # TensorBoard events
    result = json.loads((out / "result.json").read_text())
    assert result["steps"] == 160


def test_a_non_empty_foreign_folder_is_refused(tmp_path, tiny):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(RunFolderError, match="holds no vias run"):
        train(tiny(steps=80), tmp_path, quiet=True)
    assert (tmp_path / "notes.txt").read_text() == "mine"
