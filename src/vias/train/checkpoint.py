"""Checkpoints that survive a crash: written to a temporary file, then renamed into place.

A rename within one folder is atomic, so a run killed while saving leaves the previous
checkpoint intact; ``latest`` always names a complete file. :func:`save_rotating` also
keeps the checkpoint before it (``checkpoint.prev.pt`` beside ``checkpoint.pt``), so that a
latest file damaged afterwards (a full disk, a bad copy) costs one checkpoint, not the run.

Every write goes to a temporary file beside its target, is synced, and only then renamed
over it: a write that fails (``OSError``, a full disk above all) removes its temporary
file and leaves the target as it was, and the error names the target.
"""

from __future__ import annotations

import contextlib
import os
import random
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np
import torch

CHECKPOINT_NAME = "checkpoint.pt"
PREVIOUS_NAME = "checkpoint.prev.pt"
REQUIRED_KEYS = ("config", "step")


class CheckpointError(ValueError):
    """A checkpoint file that cannot be read, or a run folder none of whose can."""


def save_atomic(payload: dict[str, Any], path: Path) -> None:
    _replace(_write_temporary(payload, path), path)


def save_rotating(payload: dict[str, Any], latest: Path, previous: Path, *,
                  keep_latest: bool = True) -> None:
    """Write ``payload`` to ``latest``, first making the current ``latest`` the new
    ``previous`` (unless ``keep_latest`` is false: a latest known to be damaged is
    replaced, and ``previous`` stays). ``previous`` becomes a second name of the current
    ``latest`` before the new file is renamed over ``latest``, so ``latest`` names a
    complete checkpoint at every moment: a crash in between leaves the same checkpoint
    under both names."""
    temporary = _write_temporary(payload, latest)
    try:
        if keep_latest and latest.is_file():
            _replace(_second_name(latest, previous), previous)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    _replace(temporary, latest)
    _sync_folder(latest.parent)


def _second_name(path: Path, target: Path) -> Path:
    """A temporary file beside ``target`` with the bytes of ``path``: a hard link, or a
    synced copy where the file system has none."""
    staged = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    staged.unlink(missing_ok=True)
    try:
        os.link(path, staged)
        return staged
    except OSError:
        staged.unlink(missing_ok=True)
    return _write_synced(target, "wb", lambda handle: handle.write(path.read_bytes()))


def _replace(temporary: Path, path: Path) -> None:
    try:
        os.replace(temporary, path)
    except OSError as error:
        with contextlib.suppress(OSError):
            temporary.unlink()
        raise OSError(error.errno, error.strerror or str(error), str(path)) from None


def _write_temporary(payload: dict[str, Any], path: Path) -> Path:
    return _write_synced(path, "wb", lambda handle: torch.save(payload, handle))


def _write_synced(path: Path, mode: str, write: Callable[[IO], object]) -> Path:
    """``write`` into a temporary file beside ``path``, synced to disk; its path. On an
    OSError the temporary file is removed (a full disk gets its space back) and the error
    names ``path``, the file that could not be written."""
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(temporary, mode, encoding=None if "b" in mode else "utf-8") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
    except OSError as error:
        with contextlib.suppress(OSError):
            temporary.unlink()
        if error.filename is None or Path(error.filename) == temporary:
            raise OSError(error.errno, error.strerror or str(error), str(path)) from None
        raise
    except BaseException:
        with contextlib.suppress(OSError):
            temporary.unlink()
        raise
    return temporary


def _sync_folder(folder: Path) -> None:
    """Make the renames durable (where the file system lets a folder be synced)."""
    with contextlib.suppress(OSError):
        descriptor = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


def load(path: Path) -> dict[str, Any]:
    return torch.load(path, map_location="cpu", weights_only=False)


def read(path: Path) -> dict[str, Any]:
    """The checkpoint at ``path``, or :class:`CheckpointError` saying why it cannot be read."""
    try:
        payload = load(path)
    except FileNotFoundError:
        raise CheckpointError(f"{path} is missing") from None
    except Exception as error:  # damaged bytes can fail unpickling in any way
        raise CheckpointError(f"{path} cannot be read ({first_sentence(error)})") from None
    if not isinstance(payload, dict) or any(key not in payload for key in REQUIRED_KEYS):
        raise CheckpointError(f"{path} cannot be read (not a vias checkpoint)")
    return payload


def first_sentence(error: BaseException) -> str:
    lines = str(error).strip().splitlines()
    if not lines:
        return type(error).__name__
    return lines[0].split(". ")[0].rstrip(".")[:160]


def write_text_atomic(path: Path, text: str) -> None:
    """``path`` holds ``text``, or (on any error) what it held before."""
    _replace(_write_synced(path, "w", lambda handle: handle.write(text)), path)


def capture_rng(generators: dict[str, np.random.Generator]) -> dict[str, Any]:
    """The state of every random generator a run draws from."""
    return {
        "python": random.getstate(),
        "numpy_global": np.random.get_state(),
        "torch": torch.get_rng_state(),
        "generators": {name: g.bit_generator.state for name, g in generators.items()},
    }


def restore_rng(saved: dict[str, Any], generators: dict[str, np.random.Generator]) -> None:
    random.setstate(saved["python"])
    np.random.set_state(saved["numpy_global"])
    torch.set_rng_state(saved["torch"])
    for name, generator in generators.items():
        generator.bit_generator.state = saved["generators"][name]
