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


def test_every_command_summary_is_one_line():
    """The command list shows a help's first paragraph; a line break there shows as a break."""
    broken = [f"{path}: {(cmd.help or '').split(chr(10) * 2)[0]!r}"
              for path, cmd in _commands(typer.main.get_command(app), "exms")
              if "\n" in (cmd.help or "").split("\n\n")[0]]  # fmt: skip
    assert not broken, "\n".join(broken)


def test_every_paragraph_of_a_command_help_is_one_line():
    """Typer keeps a paragraph's line breaks, which show as ragged lines at another width."""
    helps = {path: cmd.help or "" for path, cmd in _commands(typer.main.get_command(app), "exms")}
    assert sum("\n\n" in h for h in helps.values()) >= 8  # commands with a second paragraph
    broken = [f"{path}: {p!r}" for path, h in helps.items() for p in h.split("\n\n") if "\n" in p]
    assert not broken, "\n".join(broken)


def test_the_command_shows_its_own_warnings_as_one_line(tmp_path, monkeypatch, capsys):
    import sys
    import warnings

    from agents.cli import main

    cycle = tmp_path / "coarse.csv"  # 2 s steps: resampled, with a warning
    cycle.write_text("time_s,speed_kmh\n0,0\n2,10\n4,20\n6,0\n")
    monkeypatch.setattr(warnings, "showwarning", warnings.showwarning)  # restored after
    monkeypatch.setattr(sys, "argv", ["exms", "missions", "show", str(cycle)])
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        try:
            main()
        except SystemExit as done:
            assert done.code in (0, None)
    err = capsys.readouterr().err
    assert err.startswith("warning: ") and err.count("\n") == 1, err
    assert "coarse.csv: resampled to 1 s" in err, err
    assert "UserWarning" not in err and ".py:" not in err, err


def test_version_names_the_package_and_the_code_digests():
    from dp_benchmark.source import source_digest
    from exms_gym import __version__
    from exms_gym.maps import model_version

    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0, result.output
    assert result.output.strip() == (
        f"exms {__version__} (model {model_version()}, DP solver {source_digest()})"
    )
