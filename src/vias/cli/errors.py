"""Which errors are the user's (one line on stderr, exit code 2) and which are bugs.

An *expected* error is one that bad input causes: a file that is missing, damaged or a
folder, a value out of range, an unknown name, an unreachable server, a missing optional
dependency. Each part of vias raises its own exception type for those (``SceneFormatError``,
``TaskError``, ``CriticError``...); ``EXPECTED`` lists them, and ``vias.cli.main`` prints
them as ``vias COMMAND: error: MESSAGE``. Everything else is a bug and keeps its traceback.
``vias --debug`` (or ``VIAS_DEBUG=1``) shows the traceback of expected errors as well.
"""

from __future__ import annotations

import errno
import os
import sys

# "module:class". A class counts only once its module has been imported (an exception of a
# module that was never imported cannot have been raised), so listing costs no import.
EXPECTED = (
    "vias.cli:UsageError",
    "vias.home.graph:SceneFormatError",
    "vias.home.instance:TaskError",
    "vias.games.contract:GameError",
    "vias.critics.base:CriticError",  # also CriticUnavailable, CacheMiss, CacheDamaged
    "vias.methods.vis:DemonstrationError",
    "vias.train.folder:RunFolderError",
    "vias.train.checkpoint:CheckpointError",
    "vias.experiments.grid:SweepError",
    "vias.experiments.report:ReportError",
    "vias.experiments.curve:CurveError",
    "vias.experiments.policy:PolicyError",
)

DEBUG_VARIABLE = "VIAS_DEBUG"


def project_errors() -> tuple[type[BaseException], ...]:
    """The exception types of ``EXPECTED`` whose modules are loaded."""
    found: list[type[BaseException]] = []
    for entry in EXPECTED:
        module_name, _, name = entry.partition(":")
        module = sys.modules.get(module_name)
        if module is not None:
            found.append(getattr(module, name))
    return tuple(found)


def is_expected(error: BaseException) -> bool:
    """Whether ``error`` is the user's: a listed type, or an OSError about a named file."""
    if isinstance(error, project_errors()):
        return True
    # a file the user named (missing, a folder, not writable) or a full disk; an OSError
    # without a file name (a socket, a pipe) is left to its traceback
    return isinstance(error, OSError) and (
        error.filename is not None or error.errno == errno.ENOSPC
    )


def message(error: BaseException) -> str:
    """The error as one line: what went wrong, which file or option, what to do."""
    if isinstance(error, OSError) and not isinstance(error, project_errors()):
        text = _os_message(error)
    else:
        text = str(error) or type(error).__name__
    return " ".join(part.strip() for part in text.splitlines() if part.strip())


def _os_message(error: OSError) -> str:
    name = error.filename
    reason = error.strerror or str(error)
    if isinstance(error, FileNotFoundError):
        return f"{name}: no such file or folder; check the path"
    if isinstance(error, IsADirectoryError):
        return f"{name} is a folder; pass a file"
    if isinstance(error, FileExistsError):
        return f"{name} already exists and is not a folder; choose another path"
    if isinstance(error, NotADirectoryError):
        return f"{name}: a part of this path is a file, not a folder; check the path"
    if isinstance(error, PermissionError):
        return f"{name}: permission denied; choose a path you can write to"
    if error.errno == errno.ENOSPC:
        where = f"writing {name}: " if name else ""
        return (f"the disk is full ({where}no space left on the device); free some space "
                "and rerun the same command (a run resumes from its last checkpoint)")
    return f"{name}: {reason}"


def debug_enabled(flag: bool = False) -> bool:
    """``--debug`` given, or ``VIAS_DEBUG`` set to anything but empty, 0, false or no."""
    value = os.environ.get(DEBUG_VARIABLE, "").strip().lower()
    return flag or value not in ("", "0", "false", "no")
