"""The ``exms`` command line prints text as written. Typer renders help as rich markup and
the commands print through rich, where text in square brackets, such as a unit "[kW]" or
a folder "out[red]", is taken for a style tag and disappears."""

from __future__ import annotations

from pathlib import Path

import typer.main
from rich.markup import render
from typer.testing import CliRunner

from agents.cli import app


def _commands(cmd, path):
    yield path, cmd
    for name, sub in sorted(getattr(cmd, "commands", {}).items()):
        yield from _commands(sub, f"{path} {name}")


def test_every_help_text_survives_rich_markup():
    eaten = []
    checked = 0
    for path, cmd in _commands(typer.main.get_command(app), "exms"):
        texts = [("the command", cmd.help or "")]
        texts += [(p.opts[0] if p.opts else p.name, getattr(p, "help", None) or "")
                  for p in cmd.params]  # fmt: skip
        for what, text in texts:
            checked += bool(text)
            if render(text).plain != text:
                eaten.append(f"{path}, {what}: {text!r} shows as {render(text).plain!r}")
    assert checked > 50  # the walk reached the subcommands' options
    assert not eaten, "\n".join(eaten)


def test_maps_names_an_output_folder_with_brackets_as_it_is(tmp_path: Path):
    out = tmp_path / "out[red]"
    result = CliRunner().invoke(app, ["maps", "--out", str(out)])
    assert result.exit_code == 0, result.output
    said = "".join(result.output.split())  # rich folds the long line
    assert f"wrote{out}in" in said
    assert (out / "fits.json").is_file()
