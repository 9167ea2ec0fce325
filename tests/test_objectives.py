"""Weighted objectives: names, their operating lines, their costs through the DP and the
environment, and the Pareto front they trace."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest

import exms_gym  # noqa: F401 - registers the environment
from dp_benchmark.grid import load_grid
from dp_benchmark.problem import PowertrainStageModel
from dp_benchmark.solver import solve
from exms_gym.demand import compute_demand
from exms_gym.maps import add_objective
from exms_gym.missions import load_mission
from exms_gym.objectives import (
    COST_COLUMN,
    WEIGHTED_COST_COLUMN,
    check_objective,
    objective_weights,
    report_unit,
)
from exms_gym.powertrain import Powertrain


@pytest.mark.parametrize(
    ("given", "name"),
    [
        ("fuel", "fuel"),
        ({"fuel": 2.0}, "fuel"),  # one positive weight is that named objective
        ("heat_exergy=0.3", "heat_exergy"),
        ({"heat_exergy": 0.5, "fuel": 1}, "fuel=1,heat_exergy=0.5"),  # the terms' order
        ("fuel=1, heat_exergy=0.5, exergy_destruction=0", "fuel=1,heat_exergy=0.5"),
    ],
)
def test_objectives_have_one_canonical_name(given, name):
    assert check_objective(given) == name


@pytest.mark.parametrize(
    ("given", "match"),
    [
        ("speed", "unknown objective"),
        ("fuel=1,speed=2", "unknown term 'speed'"),
        ("fuel=-1,heat_exergy=1", "must be a finite number >= 0"),
        ({"fuel": float("nan"), "heat_exergy": 1}, "finite number"),
        ({"fuel": True, "heat_exergy": 1}, "finite number"),
        ("fuel=0,heat_exergy=0", "at least one weight"),
        ("fuel=x", "is not a number"),
        ("fuel=1,fuel=2", "given twice"),
        ("fuel=1,heat_exergy", "is not term=weight"),
        (42, "a name or a mapping"),
    ],
)
def test_bad_objectives_are_refused_naming_what_is_wrong(given, match):
    with pytest.raises(ValueError, match=match):
        objective_weights(given)


@pytest.fixture(scope="module")
def weighted_lines(cfg, maps):
    """Lines of fuel-to-heat weightings, alpha the heat exergy's weight."""
    out = {}
    for alpha in (0.0, 0.25, 0.5, 0.75, 1.0):
        out[alpha] = add_objective(maps, cfg, {"fuel": 1 - alpha, "heat_exergy": alpha})
    return out


def test_a_weighted_line_is_the_least_weighted_cost_at_every_point(cfg, maps, weighted_lines):
    """Against a brute force over every speed of the map: no speed is cheaper, and the
    line's columns are the genset's at the speed it chose."""
    ref = maps.reference_rates()
    name = weighted_lines[0.5]
    line = maps.line(name)
    w = objective_weights(name)
    brute = sum(w[t] * maps.planes[t] / ref[t] for t in w).min(axis=2)
    # the line's cost is the genset re-evaluated at the chosen speed: the same numbers as
    # the map's up to the generator solve's tolerance
    np.testing.assert_allclose(line[WEIGHTED_COST_COLUMN], brute, rtol=1e-9)
    want = sum(w[t] * line[COST_COLUMN[t]] / ref[t] for t in w)
    np.testing.assert_allclose(line[WEIGHTED_COST_COLUMN], want, rtol=1e-12)
    assert set(np.unique(line["speed_rpm"])) <= set(maps.speed_rpm)


def test_weighted_lines_lie_between_their_components(maps, weighted_lines):
    """As the heat weight rises, at every (node, P_gen) the line's heat exergy never rises
    and its fuel never falls (a property of any minimizer of a weighted sum)."""
    lines = [maps.line(n) for _, n in sorted(weighted_lines.items())]
    heat = np.stack([ln["x_heat_genset_w"] for ln in lines])
    fuel = np.stack([ln["fuel_kg_s"] for ln in lines])
    assert (np.diff(heat, axis=0) <= 1e-9 * heat[:-1]).all()
    assert (np.diff(fuel, axis=0) >= -1e-9 * fuel[:-1]).all()
    assert (heat[0] > heat[-1]).any() and (fuel[-1] > fuel[0]).any()  # they do move


def test_a_weighted_dp_costs_the_weighted_sum_of_its_terms(cfg, maps):
    """With the raw tables, the DP's forward cost is Σ w_i Σ_k c_i,k / c_i,ref over its
    own trajectory (the weighted row is a linear combination of the interpolated rows)."""
    demand = compute_demand(load_mission("munson-slope"), cfg)
    pt = Powertrain(cfg, objective="fuel=1,exergy_destruction=2", costs="table", maps=maps)
    n = 300
    sol = solve(PowertrainStageModel(pt, demand.p_req_w[:n]), load_grid("quick"))
    res = pt.step(sol.soc[:-1], sol.t_gen_c[:-1], sol.p_batt_w, demand.p_req_w[:n])
    ref = maps.reference_rates()
    want = (res.fuel_kg_s / ref["fuel"] + 2 * res.x_dest_genset_w / ref["exergy_destruction"]).sum()
    assert sol.forward_cost == pytest.approx(float(want), rel=1e-9)
    assert report_unit(pt.objective) == ("ref-s", 1.0)


def test_named_objectives_through_the_weighted_path_are_unchanged(cfg, maps):
    demand = compute_demand(load_mission("munson-slope"), cfg)
    p_req = demand.p_req_w[:200]
    sols = [
        solve(PowertrainStageModel(Powertrain(cfg, objective=o, maps=maps), p_req),
              load_grid("quick"))
        for o in ("heat_exergy", {"heat_exergy": 3.0}, "heat_exergy=1")
    ]  # fmt: skip
    for s in sols[1:]:
        np.testing.assert_array_equal(s.p_batt_w, sols[0].p_batt_w)
        assert s.forward_cost == sols[0].forward_cost


def test_the_environment_takes_a_weighted_objective(cfg, maps):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    objective = {"fuel": 1, "heat_exergy": 0.5}
    pt = Powertrain(cfg, objective=objective, maps=maps)
    env = gym.make("ExergyHEV-v0", objective=objective, powertrain=pt)
    gym_check(env.unwrapped, skip_render_check=True)
    sb3_check(env.unwrapped, warn=True)
    env.reset(seed=0)
    _, r, _, _, info = env.step(np.array([0.2], np.float32))
    ref = maps.reference_rates()
    cost = info["fuel_kg_s"] / ref["fuel"] + 0.5 * info["x_heat_genset_w"] / ref["heat_exergy"]
    # the polynomial fit against the line's own table: within the fit's error (0.4 %)
    assert info["cost"] == pytest.approx(cost, rel=0.02)
    assert r == pytest.approx(-info["cost"] / 1.0, rel=1e-12)  # one reference second


def test_the_front_on_munson_slope_is_monotone(tmp_path):
    """Heat exergy never rises and fuel never falls as the heat weight rises, within the
    quick grid's error (0.3 % of a strategy's own total against the paper grid)."""
    from agents.pareto import pareto_front

    short = tmp_path / "slope600.csv"
    m = load_mission("munson-slope")
    pd.DataFrame({"time_s": m.time_s[:601], "speed_mps": m.speed_mps[:601],
                  "grade": m.grade[:601], "aux_power_w": m.aux_power_w[:601]}).to_csv(
        short, index=False
    )  # fmt: skip
    df = pareto_front(tmp_path / "front", cycle=short, pair=("fuel", "heat_exergy"), points=4,
                      log=lambda _: None)  # fmt: skip
    assert (df.error.fillna("") == "").all()
    on = pd.read_csv(tmp_path / "front" / "front.csv")
    assert list(on.w_second) == pytest.approx([0.0, 1 / 3, 2 / 3, 1.0])
    tol = 0.003
    assert (np.diff(on.heat_exergy_mj) <= tol * on.heat_exergy_mj[:-1].to_numpy()).all()
    assert (np.diff(on.fuel_kg) >= -tol * on.fuel_kg[:-1].to_numpy()).all()
    assert on.heat_exergy_mj.iloc[-1] < on.heat_exergy_mj.iloc[0]
    assert (tmp_path / "front" / "front.png").is_file()


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (
            ["--pair", "fuel,speed"],
            "unknown term 'speed'; expected two of fuel, exergy_destruction, heat_exergy (--pair)",
        ),
        (["--pair", "fuel"], "two terms"),
        (["--pair", "fuel,fuel"], "must differ, got 'fuel' twice (--pair)"),
        (["--points", "1"], "must be a whole number >= 2, got 1 (--points)"),
        (["--grid", "fast"], "--grid"),
        (["--mission", "munsonn"], "munsonn"),
    ],
)
def test_exms_pareto_refuses_bad_input_before_any_solve(tmp_path, args, match):
    from typer.testing import CliRunner

    from agents.cli import app

    base = ["pareto", "--out", str(tmp_path / "f")]
    if "--mission" not in args:
        base += ["--mission", "munson"]
    res = CliRunner().invoke(app, base + args)
    assert res.exit_code == 2, res.output
    assert match in res.output and "Traceback" not in res.output
    assert not (tmp_path / "f" / "front.csv").exists()


def test_the_online_policies_run_on_a_weighted_objective(cfg, maps):
    from agents.policies.ecms import AdaptiveECMS, load_aecms_params
    from agents.policies.rollout import make_env, simulate

    objective = "fuel=1,heat_exergy=0.5"
    p = load_aecms_params(objective)
    f, h = load_aecms_params("fuel"), load_aecms_params("heat_exergy")
    assert p["s0"] == pytest.approx((f["s0"] + 0.5 * h["s0"]) / 1.5)
    pt = Powertrain(cfg, objective=objective, maps=maps)
    tr = simulate(AdaptiveECMS(pt), make_env(pt, "munson"))
    assert tr.objective == objective and abs(tr.soc_final - 0.6) < 0.02
    ref = maps.reference_rates()
    # the polynomial fit's running cost against the line's own terms: within 1 %
    want = np.sum(tr.fuel_kg_s / ref["fuel"] + 0.5 * tr.x_heat_genset_w / ref["heat_exergy"])
    assert tr.objective_value == pytest.approx(want, rel=0.01)
