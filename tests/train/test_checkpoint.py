"""The latest checkpoint and the one before it: a damaged file costs one checkpoint."""

import os

import pytest

from vias.train import checkpoint as ckpt
from vias.train.folder import RunFolder


def _payload(step):
    return {"config": {}, "step": step, "weights": list(range(step))}


def test_saving_keeps_the_previous_checkpoint(tmp_path):
    folder = RunFolder(tmp_path)
    for step in (0, 80, 160):
        folder.save_checkpoint(_payload(step))
    assert ckpt.read(folder.checkpoint_path)["step"] == 160
    assert ckpt.read(folder.previous_checkpoint_path)["step"] == 80
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.prev.pt", "checkpoint.pt"]


@pytest.mark.parametrize("damage", [
    lambda path: path.write_bytes(os.urandom(100)),
    lambda path: path.write_bytes(path.read_bytes()[:500]),  # truncated
    lambda path: path.write_bytes(b""),
    lambda path: ckpt.save_atomic({"something": "else"}, path),  # not a vias checkpoint
    lambda path: path.unlink(),  # killed between the two renames
])
def test_a_damaged_latest_falls_back_to_the_previous_one(damage, tmp_path):
    folder = RunFolder(tmp_path)
    folder.save_checkpoint(_payload(80))
    folder.save_checkpoint(_payload(160))
    damage(folder.checkpoint_path)
    warnings = []

    saved = RunFolder(tmp_path).load_checkpoint(warnings.append)

    assert saved["step"] == 80
    assert len(warnings) == 1
    assert warnings[0].startswith(f"warning: {folder.checkpoint_path} ")
    assert f"resuming from {folder.previous_checkpoint_path} (step 80)" in warnings[0]


@pytest.mark.parametrize("hard_links", [True, False])
@pytest.mark.parametrize("killed_at", [1, 2])  # the rename onto previous, then onto latest
def test_a_save_killed_midway_leaves_a_complete_latest(killed_at, hard_links, tmp_path,
                                                        monkeypatch):
    folder = RunFolder(tmp_path)
    folder.save_checkpoint(_payload(80))
    folder.save_checkpoint(_payload(160))
    real_replace, renamed_onto = os.replace, []

    def replace(source, target):
        renamed_onto.append(target)
        if len(renamed_onto) == killed_at:
            raise KeyboardInterrupt  # stands for the SIGKILL: nothing after it runs
        real_replace(source, target)

    def no_link(source, target):
        raise OSError(1, "hard links not supported here")

    monkeypatch.setattr(os, "replace", replace)
    if not hard_links:
        monkeypatch.setattr(os, "link", no_link)
    with pytest.raises(KeyboardInterrupt):
        folder.save_checkpoint(_payload(240))
    monkeypatch.undo()

    assert [str(p) for p in renamed_onto] == [str(folder.previous_checkpoint_path),
                                             str(folder.checkpoint_path)][:killed_at]
    assert ckpt.read(folder.checkpoint_path)["step"] == 160
    assert ckpt.read(folder.previous_checkpoint_path)["step"] == (80 if killed_at == 1 else 160)
    folder.save_checkpoint(_payload(240))  # and the next save rotates as before
    assert ckpt.read(folder.checkpoint_path)["step"] == 240
    assert ckpt.read(folder.previous_checkpoint_path)["step"] == 160


def test_after_a_fallback_the_next_save_keeps_the_good_previous_checkpoint(tmp_path):
    folder = RunFolder(tmp_path)
    folder.save_checkpoint(_payload(80))
    folder.save_checkpoint(_payload(160))
    folder.checkpoint_path.write_bytes(b"damaged")
    resumed = RunFolder(tmp_path)
    assert resumed.load_checkpoint(lambda line: None)["step"] == 80
    resumed.save_checkpoint(_payload(160))  # the damaged latest is replaced, not kept
    assert ckpt.read(resumed.checkpoint_path)["step"] == 160
    assert ckpt.read(resumed.previous_checkpoint_path)["step"] == 80
    resumed.save_checkpoint(_payload(240))  # and rotation goes on as before
    assert ckpt.read(resumed.previous_checkpoint_path)["step"] == 160


def test_when_no_checkpoint_can_be_read_the_error_says_how_to_start_over(tmp_path):
    folder = RunFolder(tmp_path)
    folder.save_checkpoint(_payload(80))
    folder.save_checkpoint(_payload(160))
    folder.checkpoint_path.write_bytes(os.urandom(64))
    folder.previous_checkpoint_path.write_bytes(b"")
    with pytest.raises(ckpt.CheckpointError) as caught:
        folder.load_checkpoint()
    message = str(caught.value)
    assert str(folder.checkpoint_path) in message
    assert str(folder.previous_checkpoint_path) in message
    assert f"delete {tmp_path} (or use another --out)" in message
    assert "\n" not in message


def test_an_empty_folder_has_no_checkpoint(tmp_path):
    folder = RunFolder(tmp_path)
    assert not folder.has_checkpoint
    with pytest.raises(ckpt.CheckpointError, match="holds no checkpoint"):
        folder.load_checkpoint()
    folder.save_checkpoint(_payload(0))
    os.replace(folder.checkpoint_path, folder.previous_checkpoint_path)
    assert folder.has_checkpoint  # a run killed between the two renames can resume


def test_no_temporary_file_is_left_behind(tmp_path):
    folder = RunFolder(tmp_path)
    folder.save_checkpoint(_payload(1))
    folder.save_checkpoint(_payload(2))
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
