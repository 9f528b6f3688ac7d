"""The commands and Python examples written in README.md and docs/ work with today's code.

Every `vias ...` command of a shell code block (and every inline code span that is a whole
command) is parsed by the real parser, without running it: a renamed flag or sub-command
fails, naming the file, line and command. README.md's Python blocks run as scripts
(a block preceded by ``<!-- no-test -->`` is skipped).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import io
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from vias.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
SHELL_LANGUAGES = {"", "bash", "sh", "shell", "console", "zsh"}
FENCE = re.compile(r"^\s*(```+|~~~+)\s*([\w+-]*)")
NO_TEST = "<!-- no-test -->"
CHAIN = {"&&", "||", ";", "|", "|&", "&"}
PREFIXES = {"do", "then", "else", "time", "nohup", "exec"}  # `for ...; do vias ...`
ENV_ASSIGNMENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*=")
INLINE_SPAN = re.compile(r"(?<!`)`([^`]+)`(?!`)")
INLINE_COMMAND = re.compile(r"^vias(\s+--?[a-z][a-z-]*)*\s+[a-z][a-z-]*(\s|$)")
# Errors that a span naming part of a command in prose may show: it is not a whole command.
FRAGMENT_ERRORS = ("the following arguments are required", "expected one argument")


@dataclass(frozen=True)
class Command:
    """A `vias` command written in a Markdown file."""

    path: str
    line: int
    text: str  # as written (continuations joined)
    args: tuple[str, ...]  # what follows the program
    inline: bool  # an inline code span, not a line of a code block

    def __str__(self) -> str:
        return f"{self.path}:{self.line}: {self.text}"


# --- finding the commands ---


def commands_in_markdown(text: str, path: str = "<markdown>") -> list[Command]:
    """The `vias` commands of ``text``'s shell code blocks and inline code spans."""
    shell_lines, prose = _split_markdown(text)
    commands = [Command(path, number, line, args, False)
                for number, line in shell_lines for args in _vias_args(line)]
    for match in INLINE_SPAN.finditer(prose):
        span = " ".join(match.group(1).split())
        if INLINE_COMMAND.match(span) and "..." not in span:
            number = prose.count("\n", 0, match.start()) + 1
            commands += [Command(path, number, span, args, True) for args in _vias_args(span)]
    return sorted(commands, key=lambda command: command.line)


def _split_markdown(text: str) -> tuple[list[tuple[int, str]], str]:
    """(line number, logical line) of the shell blocks' lines (continuations joined), and
    the text outside code blocks (a block's lines left blank, so line numbers hold)."""
    shell_lines, prose = [], []
    fence = None  # the opening fence while inside a block
    shell = False
    pending, start = "", 0
    for number, line in enumerate(text.splitlines(), start=1):
        match = FENCE.match(line)
        prose.append(line if fence is None and not match else "")
        if fence is None:
            if match:
                fence, shell = match.group(1), match.group(2).lower() in SHELL_LANGUAGES
            continue
        if match and match.group(1).startswith(fence) and not match.group(2):
            fence, pending = None, ""
            continue
        if not shell:
            continue
        stripped = line.strip()
        if not pending:
            start = number
        if stripped.endswith("\\"):
            pending += stripped[:-1] + " "
            continue
        shell_lines.append((start, pending + stripped))
        pending = ""
    return shell_lines, "\n".join(prose)


def _vias_args(line: str) -> list[tuple[str, ...]]:
    """The arguments of each `vias` command of one shell line (a chain holds several)."""
    line = line.strip()
    if line.startswith("$ "):
        line = line[2:]
    if "..." in line or "\u2026" in line or "<<" in line:
        return []
    line = _without_redirections(_without_substitutions(_without_comment(line)))
    try:
        lexer = shlex.shlex(line, posix=True, punctuation_chars=True)
        lexer.whitespace_split, lexer.commenters = True, ""
        tokens = list(lexer)
    except ValueError:  # an unclosed quote: not a command
        return []
    found, segment = [], []
    for token in [*tokens, ";"]:
        if token not in CHAIN:
            segment.append(token)
            continue
        args = _after_program(segment)
        if args is not None:
            found.append(tuple(args))
        segment = []
    return found


def _after_program(words: list[str]) -> list[str] | None:
    """What follows `vias` (or `.venv/bin/vias`, `python -m vias`); None if not a vias command."""
    while words and (ENV_ASSIGNMENT.match(words[0]) or words[0] in PREFIXES):
        words = words[1:]
    if not words:
        return None
    if words[0] == "vias" or words[0].endswith("/vias"):
        args = words[1:]
    elif re.fullmatch(r"(\S*/)?python[\d.]*", words[0]) and words[1:3] == ["-m", "vias"]:
        args = words[3:]
    else:
        return None
    first = next((word for word in args if not word.startswith("-")), "")
    if first.endswith(":"):  # `vias train: error: ...`, a line of output
        return None
    return [_without_optional_brackets(word) for word in args]


def _without_optional_brackets(word: str) -> str:
    """`[--cache` -> `--cache`, `PATH]` -> `PATH` (a usage line); `oracle[:SIGMA]` stays."""
    word = word.lstrip("[") if word.startswith("[") else word
    return word.rstrip("]") if "[" not in word else word


def _without_comment(line: str) -> str:
    """The line up to a `#` that starts a word outside quotes (as the shell reads it)."""
    quote = None
    for index, char in enumerate(line):
        if quote:
            quote = None if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char == "#" and (index == 0 or line[index - 1].isspace()):
            return line[:index]
    return line


def _without_substitutions(line: str) -> str:
    return re.sub(r"\$\([^()]*\)", "SUBSTITUTION", line)


def _without_redirections(line: str) -> str:
    return re.sub(r"(^|\s)\d*(>>?|<|&>)(&\d+|\s*[^\s&|;]+)", " ", line)


# --- parsing them ---


class _ParserExit(Exception):
    def __init__(self, status: int, message: str | None):
        super().__init__(message)
        self.status, self.message = status, message or ""


def parse_problem(command: Command) -> str | None:
    """Why the parser rejects ``command`` (None: it parses, or it only lacks what a
    placeholder or a fragment of prose leaves out)."""
    def leave(parser, status=0, message=None):
        raise _ParserExit(status, message)

    parser = _strict_parser()
    quiet = io.StringIO()
    with _patched(argparse.ArgumentParser, "exit", leave), \
            contextlib.redirect_stdout(quiet), contextlib.redirect_stderr(quiet):
        try:
            parser.parse_args(list(command.args))
        except _ParserExit as stop:
            if stop.status == 0:  # --help, --version
                return None
            message = stop.message.strip()
            if _names_a_placeholder(message) or _only_variables_unrecognized(message):
                return None
            if command.inline and any(error in message for error in FRAGMENT_ERRORS):
                return None
            return message
    return None


@functools.cache
def _strict_parser() -> argparse.ArgumentParser:
    return _without_abbreviations(build_parser())


def _without_abbreviations(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """A page spells flags out: `--vas-lam` would stop parsing when a flag beside it appears."""
    parser.allow_abbrev = False
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                _without_abbreviations(sub)
    return parser


def _names_a_placeholder(message: str) -> bool:
    """An `invalid int value: 'N'`, `invalid choice: 'COMMAND'`: a placeholder in capitals."""
    match = re.search(r"invalid [^:]*: '([^']*)'", message)
    value = match.group(1) if match else ""
    return bool(re.search(r"[A-Z]", value)) and not re.search(r"[a-z]", value)


def _only_variables_unrecognized(message: str) -> bool:
    """`unrecognized arguments: $G`: a shell variable, which may hold any arguments."""
    match = re.search(r"unrecognized arguments: (.*?)(; see `|$)", message)
    words = match.group(1).split() if match else []
    return bool(words) and all(word.startswith("$") for word in words)


@contextlib.contextmanager
def _patched(owner, name: str, value):
    original = owner.__dict__[name]
    setattr(owner, name, value)
    try:
        yield
    finally:
        setattr(owner, name, original)


# --- the tests ---


def _documents() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def _documented_commands() -> list[Command]:
    commands = []
    for path in _documents():
        text = path.read_text(encoding="utf-8")
        commands += commands_in_markdown(text, str(path.relative_to(ROOT)))
    return commands


@pytest.mark.parametrize("command", _documented_commands(), ids=str)
def test_documented_command_parses(command):
    problem = parse_problem(command)
    assert problem is None, f"{command.path}, line {command.line}: `{command.text}`: {problem}"


SYNTHETIC = """\
# A page

Run `vias train --task setup-table --out runs/x` first; `vias train` alone needs --out.
Errors read `vias train: error: ...`. `vias cache repair [--cache PATH]` repairs.

```bash
VIAS_CACHE_DIR=$(mktemp -d) vias train --task setup-table \\
    --steps N --out runs/x   # N: any number
.venv/bin/vias sweep --config ablation-beta --out runs/ && vias report runs/ | tee log
vias train --vas-lamda 0.3 --out runs/y --vas-lam 0.3
vias sweep --tasks all ... --out runs/
python -m vias reproduce --quick > out.txt 2>&1
G="--out runs/g"; for s in 1 2; do vias sweep --seeds $s $G; done
```

```console
$ vias tasks --json
vias train: error: runs/x is being trained by another process
$ vias trian --out runs/z
```

```text
vias train --not-a-flag
```

```python
print("vias train --not-a-flag")
```
"""


def test_extractor_finds_the_commands_of_blocks_chains_and_spans():
    found = [(command.line, command.args, command.inline)
             for command in commands_in_markdown(SYNTHETIC, "page.md")]
    assert found == [
        (3, ("train", "--task", "setup-table", "--out", "runs/x"), True),
        (3, ("train",), True),
        (4, ("cache", "repair", "--cache", "PATH"), True),
        (7, ("train", "--task", "setup-table", "--steps", "N", "--out", "runs/x"), False),
        (9, ("sweep", "--config", "ablation-beta", "--out", "runs/"), False),
        (9, ("report", "runs/"), False),
        (10, ("train", "--vas-lamda", "0.3", "--out", "runs/y", "--vas-lam", "0.3"), False),
        (12, ("reproduce", "--quick"), False),
        (13, ("sweep", "--seeds", "$s", "$G"), False),
        (17, ("tasks", "--json"), False),
        (19, ("trian", "--out", "runs/z"), False),
    ]


def test_a_renamed_flag_or_command_fails_and_placeholders_pass():
    problems = {command.line: parse_problem(command)
                for command in commands_in_markdown(SYNTHETIC, "page.md")
                if parse_problem(command)}
    assert set(problems) == {10, 19}
    assert "--vas-lamda" in problems[10] and "--vas-lam 0.3" in problems[10]
    assert "trian" in problems[19]


def test_a_code_block_line_must_be_a_whole_command():
    [command] = commands_in_markdown("```sh\nvias train --task setup-table\n```\n")
    assert "--out" in parse_problem(command)


def _python_blocks(path: Path) -> list[tuple[int, str]]:
    """(line of the fence, code) of each ```python block not preceded by <!-- no-test -->."""
    blocks, code, start, previous = [], None, 0, ""
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if code is None:
            if re.match(r"^```+\s*python\s*$", line.strip()) and previous != NO_TEST:
                code, start = [], number
            elif line.strip():
                previous = line.strip()
        elif line.strip().startswith("```"):
            blocks.append((start, "\n".join(code) + "\n"))
            code, previous = None, ""
        else:
            code.append(line)
    return blocks


@pytest.mark.parametrize(("line", "code"), [
    pytest.param(line, code, id=f"README.md:{line}")
    for line, code in _python_blocks(ROOT / "README.md")
])
def test_readme_python_block_runs(line, code, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "HF_HUB_OFFLINE": "1",
           "VIAS_CACHE_DIR": str(tmp_path / "cache")}
    script = tmp_path / "block.py"
    script.write_text(code, encoding="utf-8")
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, (
        f"README.md, the python block at line {line} fails (mark it `{NO_TEST}` if it "
        f"is not meant to run):\n{done.stderr[-3000:]}"
    )
