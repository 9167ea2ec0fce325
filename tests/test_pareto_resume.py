"""A Pareto front keeps each point as it is solved, resumes after an interruption and
refuses a folder of other inputs."""

from __future__ import annotations

import pandas as pd
import pytest

import agents.pareto as pareto
from agents.inputs import InputError
from agents.pareto import pareto_front
from exms_gym.missions import load_mission


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    folder = tmp_path_factory.mktemp("front")
    m = load_mission("munson-slope")
    n = 301
    pd.DataFrame({"time_s": m.time_s[:n], "speed_mps": m.speed_mps[:n], "grade": m.grade[:n],
                  "aux_power_w": m.aux_power_w[:n]}).to_csv(folder / "slope.csv", index=False)  # fmt: skip
    (folder / "grid.yaml").write_text("d_soc: 0.002\nd_temp_c: 5.0\nd_p_batt_w: 2000.0\n")
    return folder


def _front(short, out, **kw):
    return pareto_front(out, cycle=short / "slope.csv", pair=("fuel", "heat_exergy"), points=3,
                        grid=str(short / "grid.yaml"), log=lambda _: None, **kw)  # fmt: skip


@pytest.fixture(scope="module")
def whole(short):
    return _front(short, short / "whole")


def _counting(monkeypatch, stop_at: int | None = None) -> list[str]:
    calls: list[str] = []
    real = pareto._solve_point

    def counted(mission, cycle, aux_kw, objective, *args):
        calls.append(objective)
        if stop_at is not None and len(calls) == stop_at:
            raise KeyboardInterrupt
        return real(mission, cycle, aux_kw, objective, *args)

    monkeypatch.setattr(pareto, "_solve_point", counted)
    return calls


def _same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a.drop(columns="solve_time_s"), b.drop(columns="solve_time_s"))


def test_an_interrupted_front_resumes_without_solving_again(short, whole, monkeypatch):
    out = short / "cut"
    calls = _counting(monkeypatch, stop_at=3)
    with pytest.raises(KeyboardInterrupt):
        _front(short, out)
    assert len(list((out / "points").glob("*.json"))) == 2 and not (out / "front.csv").exists()
    calls.clear()
    df = _front(short, out)
    # the two points solved are read back; the last one and the third strategy are solved
    assert calls == ["heat_exergy", "exergy_destruction"]
    _same(df, whole)
    _same(pd.read_csv(out / "front.csv"), pd.read_csv(short / "whole" / "front.csv"))
    calls.clear()
    _same(_front(short, out), whole)  # done: nothing is solved again
    assert calls == []


def test_a_folder_of_other_inputs_is_refused_and_overwrite_starts_over(short, whole, monkeypatch):
    out = short / "other"
    _front(short, out)
    with pytest.raises(InputError, match="holds no front of these inputs") as err:
        pareto_front(out, cycle=short / "slope.csv", pair=("fuel", "heat_exergy"), points=4,
                     grid=str(short / "grid.yaml"), log=lambda _: None)  # fmt: skip
    assert err.value.argument == "out"
    calls = _counting(monkeypatch)
    _same(_front(short, out, overwrite=True, resume=False), whole)
    assert len(calls) == 4  # started over: every point solved again


def test_a_damaged_point_is_solved_again(short, whole, monkeypatch, caplog):
    out = short / "damaged"
    _front(short, out)
    files = sorted((out / "points").glob("*.json"))
    files[0].write_text(files[0].read_text()[:50])
    calls = _counting(monkeypatch)
    _same(_front(short, out), whole)
    assert len(calls) == 1 and "damaged front point" in caplog.text
