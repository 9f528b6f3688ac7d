"""Command-line flags derived from config dataclasses, so defaults live only in the configs.

Each field becomes ``--field-name`` with the field's type, its default shown in the help,
and the ``help`` text of its metadata. Nested dataclass fields (``agent``, ``shaping``) are
flattened: their fields become top-level flags, which therefore must be unique.
"""

from __future__ import annotations

import argparse
import dataclasses
import typing
from typing import Any

from vias.train.config import field_type

_UNSET = object()


def _fields(cls) -> list[tuple[dataclasses.Field, type, bool]]:
    hints = typing.get_type_hints(cls)
    return [(f, *field_type(hints[f.name])) for f in dataclasses.fields(cls)]


def add_dataclass_arguments(parser: argparse.ArgumentParser, cls, skip=()) -> None:
    group = parser.add_argument_group(cls.__name__)
    for f, kind, optional in _fields(cls):
        if f.name in skip:
            continue
        if dataclasses.is_dataclass(kind):
            add_dataclass_arguments(parser, kind, skip)
            continue
        flag = "--" + f.metadata.get("flag", f.name.replace("_", "-"))
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        help_text = f.metadata.get("help", "")
        if _is_mapping(kind):  # KEY=VALUE pairs, repeatable, merged over the base config's
            group.add_argument(flag, dest=f.name, action=_AppendPairs, default=_UNSET,
                               metavar="KEY=VALUE", help=help_text.replace("%", "%%"))
            continue
        help_text = f"{help_text} (default: {default})" if help_text else f"default: {default}"
        help_text = help_text.replace("%", "%%")
        if kind is bool:
            group.add_argument(
                flag,
                dest=f.name,
                action=argparse.BooleanOptionalAction,
                default=_UNSET,
                help=help_text,
            )
        else:
            converter = _optional(kind) if optional else kind
            group.add_argument(
                flag,
                dest=f.name,
                type=converter,
                default=_UNSET,
                metavar=kind.__name__.upper(),
                help=help_text,
            )


def _is_mapping(kind) -> bool:
    return kind is dict or typing.get_origin(kind) is dict


class _AppendPairs(argparse.Action):
    """``--flag K=V`` repeatable into a list, starting from nothing (not from the unset mark)."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = getattr(namespace, self.dest, _UNSET)
        setattr(namespace, self.dest, [*([] if given is _UNSET else given), values])


def _optional(kind):
    def convert(text: str):
        return None if text.lower() in ("none", "auto", "") else kind(text)

    convert.__name__ = kind.__name__
    return convert


def dataclass_from_args(cls, args: argparse.Namespace, base=None):
    """An instance of ``cls``: ``base`` (or the defaults) with the flags given on the line."""
    values: dict[str, Any] = {}
    for f, kind, _ in _fields(cls):
        if dataclasses.is_dataclass(kind):
            values[f.name] = dataclass_from_args(
                kind, args, getattr(base, f.name) if base is not None else None
            )
            continue
        given = getattr(args, f.name, _UNSET)
        if given is not _UNSET and _is_mapping(kind):
            from vias.critics.options import parse_pairs

            before = dict(getattr(base, f.name)) if base is not None else {}
            values[f.name] = {**before, **parse_pairs(given)}
        elif given is not _UNSET:
            values[f.name] = given
        elif base is not None:
            values[f.name] = getattr(base, f.name)
    return cls(**values)


def given_flags(cls, args: argparse.Namespace) -> set[str]:
    """The names of the fields set explicitly on the command line."""
    names = set()
    for f, kind, _ in _fields(cls):
        if dataclasses.is_dataclass(kind):
            names |= given_flags(kind, args)
        elif getattr(args, f.name, _UNSET) is not _UNSET:
            names.add(f.name)
    return names


def add_protocol_arguments(parser: argparse.ArgumentParser) -> None:
    """--protocol and --home-seed, with RunConfig's defaults, for commands that play tasks."""
    from vias.home.tasks import PROTOCOLS
    from vias.train.config import RunConfig

    defaults = RunConfig()
    parser.add_argument(
        "--protocol", choices=PROTOCOLS, default=defaults.protocol,
        help="paper: every instance in one fixed home, test instances from the training "
        "distribution (the paper's); heldout: fresh homes, held-out homes and goal "
        f"combinations (default: {defaults.protocol})",
    )
    parser.add_argument(
        "--home-seed", type=int, default=defaults.home_seed,
        help=f"paper protocol: the seed of the one generated home (default: {defaults.home_seed})",
    )
