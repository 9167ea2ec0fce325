"""Missions: shipped ones load cleanly, user CSVs are validated, Munson regenerates."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from exms_gym.missions import (
    DATA_DIR,
    Mission,
    MissionError,
    list_missions,
    load_mission,
    mission_spec,
)
from exms_gym.missions.cycles import read_cycle_csv
from exms_gym.missions.munson import munson_profiles

STANDARD = ["udds", "hwfet", "us06", "wltc3", "longhaul"]
MUNSON = ["munson", "munson-slope", "munson-slope-aux40"]


def test_the_shipped_missions_are_listed() -> None:
    assert set(STANDARD + MUNSON) <= set(list_missions())


@pytest.mark.parametrize("name", STANDARD + MUNSON)
def test_every_shipped_mission_loads_at_1_s_with_finite_values(name: str) -> None:
    m = load_mission(name)
    assert m.dt_s == 1.0
    assert np.array_equal(m.time_s, np.arange(m.n_steps + 1))
    for arr in (m.speed_mps, m.grade, m.aux_power_w):
        assert arr.shape == (m.n_steps + 1,)
        assert np.all(np.isfinite(arr))
    assert np.all(m.speed_mps >= 0.0)
    assert m.distance_m > 0.0
    assert m.provenance and m.description
    assert "on loading" not in m.provenance  # shipped files need no conversion
    assert not m.speed_mps.flags.writeable


@pytest.mark.parametrize("name", MUNSON)
def test_munson_missions_say_they_are_synthetic(name: str) -> None:
    text = mission_spec(name).description.lower()
    assert "synthetic" in text and "not measured" in text


def test_munson_shape() -> None:
    flat, slope, aux = (load_mission(n) for n in MUNSON)
    assert np.all(flat.grade == 0.0) and flat.elevation_m == 0.0
    assert abs(slope.elevation_m) < 1.0
    assert 0.03 < np.max(np.abs(slope.grade)) <= 0.06
    assert 25 * 60 <= flat.duration_s <= 35 * 60
    cruise = flat.speed_mps[flat.n_steps // 2]
    assert cruise == pytest.approx(20 * 0.44704, rel=1e-4)
    assert np.max(np.abs(np.diff(flat.speed_mps))) < 0.5  # gentle ramps
    assert np.array_equal(slope.speed_mps, flat.speed_mps)
    assert np.array_equal(aux.grade, slope.grade)
    assert np.all(aux.aux_power_w == 40e3) and np.all(slope.aux_power_w == 0.0)


def test_munson_data_regenerate_from_the_seed() -> None:
    for stem, (speed, grade) in munson_profiles().items():
        shipped = read_cycle_csv(DATA_DIR / "missions" / f"{stem}.csv")
        assert np.allclose(shipped.speed_mps, speed, rtol=0, atol=1e-6)
        assert np.allclose(shipped.grade, grade, rtol=0, atol=1e-7)


def test_another_seed_gives_another_closed_loop() -> None:
    (v, g0), (_, g1) = munson_profiles(1)["munson_slope"], munson_profiles(2)["munson_slope"]
    assert not np.allclose(g0, g1)
    s = np.sin(np.arctan(g1))
    dist = 0.5 * (v[1:] + v[:-1])
    assert abs(np.sum(0.5 * (s[1:] + s[:-1]) * dist)) < 1.0


def test_standard_cycles_ship_their_licence() -> None:
    folder = DATA_DIR / "cycles"
    assert "Apache License" in (folder / "LICENSE").read_text()
    assert "Alliance for Sustainable Energy" in (folder / "NOTICE").read_text()
    for name in STANDARD:
        assert "Apache-2.0" in mission_spec(name).provenance


def test_aux_override() -> None:
    m = load_mission("munson-slope-aux40", aux_power_kw=10.0)
    assert np.all(m.aux_power_w == 10e3)
    assert "10 kW" in m.provenance
    with pytest.raises(MissionError, match="aux_power_kw"):
        load_mission("munson", aux_power_kw=-1.0)


def test_unknown_name() -> None:
    with pytest.raises(MissionError, match="unknown mission 'nowhere'"):
        load_mission("nowhere")


# --- user CSV files --------------------------------------------------------------------


def _write(tmp_path: Path, text: str, name: str = "cycle.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_user_csv_in_si(tmp_path: Path) -> None:
    p = _write(tmp_path, "time_s,speed_mps,grade\n0,0,0\n1,1.5,0.01\n2,3,0.02\n")
    m = load_mission(p)
    assert isinstance(m, Mission) and m.name == "cycle"
    assert m.n_steps == 2 and m.speed_mps[2] == 3.0 and m.grade[1] == 0.01
    assert m.distance_m == pytest.approx(0.75 + 2.25)
    assert np.all(m.aux_power_w == 0.0)


def test_user_csv_units_are_converted(tmp_path: Path) -> None:
    p = _write(tmp_path, "time_s,speed_kmh,grade_pct,aux_power_kw\n0,0,0,5\n1,3.6,5,5\n")
    m = load_mission(p)
    assert m.speed_mps[1] == pytest.approx(1.0)
    assert m.grade[1] == pytest.approx(0.05)
    assert np.all(m.aux_power_w == 5e3)
    assert "speed_kmh" in m.provenance and "percent" in m.provenance


def test_user_csv_non_uniform_steps_are_resampled_and_said_so(tmp_path: Path) -> None:
    p = _write(tmp_path, "time_s,speed_mps\n0,0\n0.5,0.5\n2,2\n4.5,4\n")
    with pytest.warns(UserWarning, match="resampled"):
        m = load_mission(p)
    assert np.array_equal(m.time_s, [0, 1, 2, 3, 4])
    assert np.allclose(m.speed_mps, [0, 1, 2, 2.8, 3.6])
    assert "resampled to 1 s" in m.provenance and "dropped" in m.provenance


def test_user_csv_with_a_hole_in_time_is_refused_at_its_row(tmp_path: Path) -> None:
    from exms_gym.missions.cycles import MAX_TIME_STEP_S

    rows = [f"{t},5" for t in range(5)] + [f"{4 + MAX_TIME_STEP_S + 1:g},5", "20,5"]
    with pytest.raises(MissionError, match=r"row 6, column 'time_s': a gap of 11 s after 4 s"):
        load_mission(_write(tmp_path, "time_s,speed_mps\n" + "\n".join(rows) + "\n"))
    # a step of exactly the limit is a coarse sample, resampled
    rows[5] = f"{4 + MAX_TIME_STEP_S:g},5"
    with pytest.warns(UserWarning, match="resampled"):
        m = load_mission(_write(tmp_path, "time_s,speed_mps\n" + "\n".join(rows[:6]) + "\n"))
    assert m.time_s[-1] == 4 + MAX_TIME_STEP_S


def test_user_csv_time_is_shifted_to_zero(tmp_path: Path) -> None:
    m = load_mission(_write(tmp_path, "time_s,speed_mps\n10,1\n11,1\n12,1\n"))
    assert m.time_s[0] == 0.0 and "shifted" in m.provenance


BAD = [
    ("time_s,speed_mps\n0,0\n1,1\n1,2\n", r"row 3, column 'time_s': duplicated"),
    ("time_s,speed_mps\n0,0\n2,1\n1,2\n", r"row 3, column 'time_s': decreasing"),
    ("time_s,speed_mps\n0,0\n1,\n2,2\n", r"row 2, column 'speed_mps': empty cell"),
    ("time_s,speed_mps\n0,0\n1,NaN\n2,2\n", r"row 2, column 'speed_mps': not a finite"),
    ("time_s,speed_mps\n0,0\n1,abc\n", r"row 2, column 'speed_mps': not a finite"),
    ("time_s,speed_mps,grade\n0,0,0\n1,1,\n", r"row 2, column 'grade': empty cell"),
    ("time_s,speed_mps\n0,0\n1,1\n2,-0.5\n", r"row 3, column 'speed_mps': negative speed"),
    ("time_s,speed_mps,grade\n0,0,0\n1,1,0.61\n", r"row 2, column 'grade': grade 0.61"),
    ("time_s,speed_mps,grade_pct\n0,0,0\n1,1,-65\n", r"row 2, column 'grade_pct'"),
    ("time_s,speed_mps\n0,0\n1,1\n2,12\n", r"row 3, column 'speed_mps': acceleration 11"),
    ("time_s,speed_mps\n0,20\n1,5\n", r"row 2, column 'speed_mps': acceleration -15"),
    ("time_s,speed_mps,aux_power_w\n0,0,0\n1,1,-3\n", r"row 2, column 'aux_power_w': negative"),
    ("time_s,velocity\n0,0\n1,1\n", r"unknown column\(s\) \['velocity'\]"),
    ("time_s,grade\n0,0\n1,0\n", r"missing a speed column"),
    ("speed_mps\n0\n1\n", r"missing column 'time_s'"),
    ("time_s,speed_mps,speed_kmh\n0,0,0\n1,1,3.6\n", r"speed in one column only"),
    ("time_s,speed_mps\n0,0\n", r"at least two data rows"),
]


@pytest.mark.parametrize(("text", "message"), BAD)
def test_bad_user_csv_is_refused_with_row_and_column(
    tmp_path: Path, text: str, message: str
) -> None:
    with pytest.raises(MissionError, match=message):
        load_mission(_write(tmp_path, text))


def test_missing_file_is_refused(tmp_path: Path) -> None:
    with pytest.raises(MissionError, match="unknown mission"):
        load_mission(tmp_path / "absent.csv")


# --- command line ----------------------------------------------------------------------


def test_cli_list_and_show(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from agents.cli import app

    runner = CliRunner()
    listed = runner.invoke(app, ["missions", "list"])
    assert listed.exit_code == 0 and "munson-slope-aux40" in listed.output
    png = tmp_path / "munson.png"
    shown = runner.invoke(app, ["missions", "show", "munson-slope", "--plot", str(png)])
    assert shown.exit_code == 0, shown.output
    assert "peak wheel power" in shown.output and "regenerated energy" in shown.output
    assert png.is_file() and png.stat().st_size > 10_000
    bad = runner.invoke(app, ["missions", "show", "no-such-mission"])
    assert bad.exit_code == 2


def test_cli_show_prints_a_user_file_name_with_brackets_as_it_is(tmp_path: Path) -> None:
    """The name is text, not rich markup, in which "[b]" or "[red]" would vanish."""
    from typer.testing import CliRunner

    from agents.cli import app

    speeds = "".join(f"{t},{min(t, 10)},0\n" for t in range(60))
    for name in ("trip[b].csv", "run[red]2.csv"):
        p = _write(tmp_path, "time_s,speed_mps,grade\n" + speeds, name)
        shown = CliRunner().invoke(app, ["missions", "show", str(p)])
        assert shown.exit_code == 0, shown.output
        stem = name.removesuffix(".csv")
        assert f"{stem}: User cycle from {name}" in shown.output
        assert f"provenance: user file {name}" in shown.output
