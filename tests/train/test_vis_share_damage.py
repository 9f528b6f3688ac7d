"""A VIS share file that cannot be read is moved aside, and VIS computed again."""

from __future__ import annotations

import os

import pytest

from vias.train import checkpoint as ckpt
from vias.train.folder import NONDETERMINISTIC_COLUMNS, RunFolder
from vias.train.loop import train
from vias.train.vis_share import VisShare


def _metrics(out):
    rows = RunFolder(out).read_metrics()
    return [{k: v for k, v in row.items() if k not in NONDETERMINISTIC_COLUMNS} for row in rows]


_SAVED: dict[str, tuple] = {}


@pytest.fixture
def saved_share(tmp_path_factory, tiny):
    """A VIS share saved by TDQN+VIS, and the metrics of TDQN+VIAS alone (made once)."""
    if "share" not in _SAVED:
        root = tmp_path_factory.mktemp("share")
        train(tiny(method="tdqn-vias"), root / "alone", quiet=True)
        train(tiny(method="tdqn-vis", vis_share=str(root / "share")), root / "vis", quiet=True)
        (saved,) = (root / "share").glob("*.pt")
        _SAVED["share"] = saved, _metrics(root / "alone")
    return _SAVED["share"]


@pytest.mark.parametrize("damage", [
    lambda path: path.write_bytes(os.urandom(200)),
    lambda path: path.write_bytes(path.read_bytes()[:300]),  # cut short
    lambda path: ckpt.save_atomic({"something": "else"}, path),  # not a VIS pre-training
], ids=["noise", "truncated", "foreign"])
def test_a_damaged_share_is_moved_aside_and_vis_computed_again(damage, saved_share, tmp_path,
                                                               tiny, capsys):
    original, alone = saved_share
    share = tmp_path / "share"
    share.mkdir()
    saved = share / original.name
    saved.write_bytes(original.read_bytes())
    damage(saved)
    capsys.readouterr()

    train(tiny(method="tdqn-vias", vis_share=str(share)), tmp_path / "shared", quiet=True)

    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"warning: the shared VIS pre-training {saved} ")
    assert lines[0].endswith("computing VIS again")
    (moved,) = share.glob("*.pt.damaged-*")
    assert moved.name in lines[0]
    assert _metrics(tmp_path / "shared") == alone
    assert VisShare(share, saved.stem).acquire()["vis_summary"]  # saved again, readable
