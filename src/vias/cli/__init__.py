"""The `vias` command: one sub-command per module of this package.

Each command module exposes ``register(subparsers)``, which adds its parser and
sets ``func`` (called with the parsed namespace, returning an exit code).
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading

COMMAND_MODULES = (
    "tasks",
    "plan",
    "play",
    "train",
    "critic",
    "cache",
    "sweep",
    "report",
    "serve",
    "reproduce",
)


class UsageError(Exception):
    """Bad input from the user: printed as one clear line, exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    from vias import __version__

    parser = argparse.ArgumentParser(
        prog="vias",
        description="Language-model value shaping (VIAS) for Template-DQN in text household tasks.",
    )
    parser.add_argument("--version", action="version", version=f"vias {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"vias.cli.{name}")
        except ModuleNotFoundError as error:
            if error.name == f"vias.cli.{name}":
                continue
            raise
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    in_main_thread = threading.current_thread() is threading.main_thread()
    if in_main_thread:  # `kill` stops a command as Ctrl-C does (sweeps stop their workers)
        previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        return int(args.func(args) or 0)
    except UsageError as error:
        print(f"vias {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


if __name__ == "__main__":
    sys.exit(main())
