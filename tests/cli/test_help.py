"""Help texts: paragraphs wrap to the terminal, and they say what the command does."""

from __future__ import annotations

import itertools

import pytest
from typer.testing import CliRunner

from slhsp.cli import app

COMMANDS = [
    [], ["train"], ["evaluate"], ["experiment"], ["demo"], ["data", "babyai"], ["data", "alfred"],
    ["data", "make"], ["sim", "replay"], ["sim", "ceiling"],
]  # fmt: skip


@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: " ".join(c) or "slhsp")
def test_help_paragraphs_wrap_to_the_terminal(command: list[str]) -> None:
    result = CliRunner().invoke(app, [*command, "--help"], env={"COLUMNS": "80"})
    assert result.exit_code == 0, result.output
    description = result.output.split("╭")[0].splitlines()
    lines = [line.strip() for line in description]
    for line, following in itertools.pairwise(lines):
        # a line cut short inside a paragraph (the docstring's own line break) is followed by
        # more text of the same paragraph although the terminal had room for its next word
        if line and following and not line.startswith("Usage:"):
            room = 80 - 2 - len(line)
            assert len(following.split()[0]) + 1 > room, f"{line!r} / {following!r}"


def test_the_demo_help_names_its_level() -> None:
    result = CliRunner().invoke(app, ["demo", "--help"], env={"COLUMNS": "80"})
    assert "MiniBossLevel" in result.output and " BossLevel" not in result.output
