"""Help text as a user reads it: units in brackets survive rendering, named docs exist, every solver is listed."""

import re
from pathlib import Path

import click
import typer.main
from typer.testing import CliRunner

from springmesh.cli import app
from springmesh.simulation import SOLVERS

ROOT = Path(__file__).resolve().parents[2]
UNIT = re.compile(r"\[[^\]\s]{1,12}\]")


def _commands(group: click.Group, prefix=()):
    for name, cmd in group.commands.items():
        yield (*prefix, name), cmd
        if isinstance(cmd, click.Group):
            yield from _commands(cmd, (*prefix, name))


def _help(path) -> str:
    result = CliRunner().invoke(app, [*path, "--help"], terminal_width=400)
    assert result.exit_code == 0, result.output
    return " ".join(result.output.split())


def test_units_in_brackets_survive_in_every_help_text():
    """rich markup used to eat `[s]`, `[m]`, `[kg/m^3]`: every bracketed unit of an option's help must be shown."""
    checked = 0
    for path, cmd in _commands(typer.main.get_command(app)):
        shown = _help(path)
        for param in cmd.params:
            for unit in UNIT.findall(getattr(param, "help", None) or ""):
                assert unit in shown, f"springmesh {' '.join(path)} --help lost {unit} of --{param.name}"
                checked += 1
    assert checked >= 10


def test_docs_named_in_help_exist():
    for path, _cmd in _commands(typer.main.get_command(app)):
        for doc in re.findall(r"docs/[\w./-]+\.md", _help(path)):
            assert (ROOT / doc).is_file(), f"springmesh {' '.join(path)} --help names {doc}, which does not exist"


def test_experiment_paper_lists_every_solver():
    shown = _help(("experiment", "paper"))
    for solver in SOLVERS:
        assert solver in shown
