"""The generated reference pages: committed as the generator writes them, from the code."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from vias.cli import reference

REFERENCE = Path(__file__).resolve().parents[2] / "docs" / "reference"


@pytest.mark.parametrize("name", sorted(reference.PAGES))
def test_committed_page_is_what_the_generator_writes(name):
    committed = (REFERENCE / name).read_text(encoding="utf-8")
    assert committed == reference.PAGES[name](), (
        f"docs/reference/{name} is stale: run `python -m vias.cli.reference docs/reference` "
        "and commit the result"
    )


def test_the_pages_do_not_depend_on_the_terminal_or_the_machine(tmp_path):
    wide = _generate(tmp_path / "wide", COLUMNS="300")
    narrow = _generate(tmp_path / "narrow", COLUMNS="40")
    assert wide == narrow
    for text in wide.values():
        assert str(Path.home()) not in text
        assert str(Path(__file__).resolve().parents[2]) not in text


def test_cli_page_names_every_command_and_flag():
    page = reference.cli_reference()
    for command in ("vias train", "vias sweep", "vias cache stats", "vias reproduce"):
        assert f"## `{command}`" in page
    assert "| `--vas-lambda FLOAT` | `0.1` |" in page  # a derived flag, its field's default
    assert "vias sweep --config ablation-beta --out runs/" in page  # an epilog example
    assert "**the grid (flags override the --config file)**" in page  # an argparse group


def test_configuration_page_has_every_field_with_its_help():
    from vias.agent.config import AgentConfig

    page = reference.configuration_reference()
    for field in AgentConfig.__dataclass_fields__.values():
        assert f"| `{field.name}` |" in page
    assert "| `max_episode_steps` | `int` or `None` | `None` | step limit" in page


def test_check_names_the_stale_page_and_fails(tmp_path, capsys):
    assert reference.main([str(tmp_path)]) == 0
    assert reference.main([str(tmp_path), "--check"]) == 0
    (tmp_path / "cli.md").write_text("# an old page\n", encoding="utf-8")
    assert reference.main([str(tmp_path), "--check"]) == 1
    error = capsys.readouterr().err
    assert "cli.md is stale" in error and "configuration.md" not in error


def _generate(folder: Path, **env) -> dict[str, str]:
    subprocess.run([sys.executable, "-m", "vias.cli.reference", str(folder)],
                   check=True, env={**os.environ, **env})
    return {name: (folder / name).read_text(encoding="utf-8") for name in reference.PAGES}
