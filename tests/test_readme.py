"""The README stays true: its Python examples run, and its quick-grid DP table for
``munson-slope`` is what the solver gives (the regression pins of test_regression)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.test_regression import PINNED

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()
LABEL = {"EMS": "fuel", "ExMS 1": "exergy_destruction", "ExMS 2": "heat_exergy"}


def _rows(mission: str) -> dict[str, list[str]]:
    out = {}
    for line in README.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 6 and cells[0] == mission and cells[1] in LABEL:
            out[LABEL[cells[1]]] = cells[2:]
    return out


def test_the_readme_dp_table_quotes_the_solver():
    rows = _rows("munson-slope")
    assert set(rows) == set(PINNED)
    for obj, cells in rows.items():
        quick = [float(c.split("/")[0]) for c in cells]  # the quick grid's, before the slash
        want = PINNED[obj]
        got = dict(zip(("fuel_kg", "x_dest_mj", "x_heat_mj", "t_gen_max_c"), quick, strict=True))
        for key, value in got.items():
            digits = len(cells[list(got).index(key)].split("/")[0].strip().split(".")[1])
            assert value == pytest.approx(want[key], abs=0.51 * 10**-digits), (obj, key)


def test_the_readme_python_examples_run():
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert len(blocks) >= 4
    scope: dict = {}
    for code in blocks:
        exec(compile(code.replace("progress=True", "progress=False"), "README.md", "exec"), scope)
    assert scope["rep"].terminated and scope["sol"].p_batt_w.size == 1800


ROOT = Path(__file__).resolve().parents[1]


def test_every_relative_link_of_the_docs_names_a_file_of_the_repository():
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    links = 0
    for doc in docs:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", doc.read_text()):
            if "://" in target or target.startswith("mailto:"):
                continue
            links += 1
            assert (doc.parent / target).exists(), f"{doc.name}: {target}"
    assert links >= 2


def test_the_refresh_page_names_real_commands_and_options():
    """Each ``exms ...`` of docs/refreshing.md is a command whose options exist."""
    import typer.main

    from agents.cli import app

    root = typer.main.get_command(app)
    text = (ROOT / "docs" / "refreshing.md").read_text()
    commands = re.findall(r"`(exms [^`]+)`", text)
    assert len(commands) >= 6
    for line in commands:
        for part in line.split("&&"):
            words = part.split()
            if words[0] != "exms":
                continue
            cmd, i = root, 1
            while i < len(words) and words[i] in getattr(cmd, "commands", {}):
                cmd, i = cmd.commands[words[i]], i + 1
            assert cmd is not root or words[1:] == ["--version"], line
            known = {o for p in cmd.params for o in (*p.opts, *p.secondary_opts)}
            for word in words[i:]:
                if word.startswith("--"):
                    assert word in known, f"{line}: {word}"
