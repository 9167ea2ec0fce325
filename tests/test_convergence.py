"""Grid convergence: each solve a resumable part, totals SOC-corrected as the gaps are,
errors against the finest grid, the published reference error keyed by what it measured."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.convergence import convergence, publish_reference_errors
from agents.inputs import InputError
from agents.reference_errors import reference_error
from exms_gym.config import load_vehicle_config

COARSE = "d_soc: {s}\nd_temp_c: 5.0\nd_p_batt_w: {p}\n"


@pytest.fixture(scope="module")
def grids(tmp_path_factory):
    folder = tmp_path_factory.mktemp("grids")
    (folder / "reference.yaml").write_text(COARSE.format(s=0.01, p=5000.0))
    (folder / "paper.yaml").write_text(COARSE.format(s=0.005, p=2500.0))
    return [str(folder / "reference.yaml"), str(folder / "paper.yaml")]


@pytest.fixture(scope="module")
def run(grids, tmp_path_factory):
    out = tmp_path_factory.mktemp("conv")
    lines: list[str] = []
    table = convergence(out, missions=["munson"], objectives=["fuel", "heat_exergy"],
                        grids=grids, log=lines.append)  # fmt: skip
    return out, table, lines


def test_every_pair_on_every_grid_with_errors_against_the_finest(run):
    out, table, _ = run
    assert len(table) == 4 and set(table.grid) == {"reference", "paper"}
    assert (table.status == "solved").all() and np.isfinite(table.value).all()
    assert (table[table.grid == "paper"].error_pct == 0.0).all()
    for obj in ("fuel", "heat_exergy"):
        rows = table[table.objective == obj].set_index("grid")
        expect = 100 * (rows.value["reference"] / rows.value["paper"] - 1.0)
        assert rows.error_pct["reference"] == pytest.approx(expect, rel=1e-12)
    assert (out / "convergence.csv").is_file()


def test_totals_are_the_references_evaluate_measures_gaps_against(run, grids):
    """Each solve is evaluate's own DP reference, left in its cache."""
    from agents.evaluate import dp_reference
    from exms_gym.objectives import report_unit
    from exms_gym.powertrain import Powertrain

    _, table, _ = run
    ref = dp_reference(Powertrain(objective="heat_exergy"), "munson", grid=grids[1])
    assert ref.cached
    row = table[(table.objective == "heat_exergy") & (table.grid == "paper")].iloc[0]
    assert row.value == ref.soc_corrected * report_unit("heat_exergy")[1]
    assert row.soc_final == ref.trajectory.soc_final


def test_a_rerun_skips_what_is_done(run, grids):
    out, table, _ = run
    lines: list[str] = []
    again = convergence(out, missions=["munson"], objectives=["fuel", "heat_exergy"],
                        grids=grids, log=lines.append)  # fmt: skip
    assert len(lines) == 4 and all("up to date" in x for x in lines)
    assert again.equals(table)


def test_the_published_error_is_used_only_for_its_own_vehicle_and_grid(run, grids, tmp_path):
    _, table, _ = run
    file = publish_reference_errors(table, grids[0], tmp_path / "reference_error.json")
    digest = load_vehicle_config().digest()
    stored = json.loads(file.read_text())
    assert stored["config_digest"] == digest and len(stored["errors"]) == 2
    row = table[(table.objective == "fuel") & (table.grid == "reference")].iloc[0]
    got = reference_error("munson", "fuel", digest, grids[0], file)
    assert got == pytest.approx(abs(row.error_pct))
    assert reference_error("munson", "fuel", "another-vehicle", grids[0], file) is None
    assert reference_error("munson-slope", "fuel", digest, grids[0], file) is None
    # the paper grid was not measured against itself: its values are another key
    assert reference_error("munson", "fuel", digest, grids[1], file) is None
    # the same values under another file name are the same grid
    renamed = tmp_path / "mine.yaml"
    renamed.write_text(open(grids[0]).read())
    assert reference_error("munson", "fuel", digest, str(renamed), file) == got


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"grids": ["no-such-grid"]}, "no grid 'no-such-grid'"),
        ({"missions": ["atlantis"]}, "unknown mission 'atlantis'"),
        ({"objectives": ["speed"]}, "speed"),
        ({"grids": []}, "at least one grid"),
    ],
)
def test_bad_inputs_are_refused_before_any_solve(tmp_path, kwargs, match):
    with pytest.raises(InputError, match=match):
        convergence(tmp_path / "out", **kwargs)
    assert not (tmp_path / "out").exists()


def test_the_report_shows_the_kept_table_and_says_when_it_is_of_another_model(
    run, grids, tmp_path, html_tables
):
    from agents.reports.convergence import REFRESH_COMMAND, convergence_section
    from exms_gym.maps import model_version

    _, table, _ = run
    file = publish_reference_errors(table, grids[0], tmp_path / "reference_error.json")
    kept = file.with_name("convergence.csv")
    assert kept.is_file()
    digest = load_vehicle_config().digest()
    parts = convergence_section(digest, model_version(), table_file=kept, errors_file=file)
    page = "".join(parts)
    assert "Measured on this vehicle configuration" in page and "another model" not in page
    (rows,) = html_tables(page)
    assert len(rows) == 2  # munson: fuel, heat exergy
    fuel = next(r for r in rows if r["objective"] == "fuel")
    got = table[(table.objective == "fuel") & (table.grid == "reference")].iloc[0]
    assert float(fuel["reference error [%]"]) == pytest.approx(got.error_pct, abs=5e-4)
    assert float(fuel["paper error [%]"]) == 0.0
    stale = "".join(convergence_section("another-vehicle", model_version(), table_file=kept,
                                        errors_file=file))  # fmt: skip
    assert "Measured on another model" in stale and REFRESH_COMMAND in stale
    missing = "".join(convergence_section(digest, model_version(), table_file=kept,
                                          errors_file=tmp_path / "none.json"))  # fmt: skip
    assert "No convergence table is kept" in missing
