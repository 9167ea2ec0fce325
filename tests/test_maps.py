"""Genset maps: operating lines against an independent speed search, fits, the cache."""

import numpy as np
import pytest

from exms_gym.components.genset import Genset
from exms_gym.maps import GensetMaps, build_maps, fit_costs
from exms_gym.objectives import COST_COLUMN, OBJECTIVES

# each objective's running cost as the genset names it (Eqs. 14-16), written out here so
# that the maps' own column table is checked too
GENSET_COST = {
    "fuel": "fuel_kg_s",
    "exergy_destruction": "x_dest_genset_w",
    "heat_exergy": "x_heat_genset_w",
}
FINE_STEP_RPM = 1.0  # a tenth of the maps' 10 rpm speed step
# how far above the 1 rpm optimum a 10 rpm line may lie, each twice the largest measured
# at the sample points (4.3e-5, 5.7e-4, 1.2e-5 with the first-law cycle; the trace's were
# 1.6e-5, 1.5e-3, 5e-6)
GRID_RESOLUTION = {"fuel": 9e-5, "exergy_destruction": 1.2e-3, "heat_exergy": 2.4e-5}


@pytest.fixture(scope="module")
def fine_search(cfg, maps):
    """The genset over a 1 rpm speed grid at sample (node temperature, P_gen) points."""
    genset = Genset(cfg)
    e = cfg.engine
    rpm = np.arange(e.speed_min_rpm, e.speed_max_rpm + 0.5, FINE_STEP_RPM)
    nodes = np.array([0, 5, maps.node_temp_c.size - 1])
    cols = np.linspace(0, maps.p_gen_w.size - 1, 9).round().astype(int)
    t_k = maps.node_temp_c[nodes][:, None, None] + 273.15
    p = maps.p_gen_w[cols][None, :, None]
    pt = genset.at_electrical_power(rpm[None, None, :] * np.pi / 30.0, p, t_k)
    costs = {obj: np.where(pt.feasible, getattr(pt, name), np.inf)
             for obj, name in GENSET_COST.items()}  # fmt: skip
    return rpm, nodes, cols, costs


def test_the_maps_cost_columns_are_the_genset_running_costs():
    assert COST_COLUMN == GENSET_COST


def test_each_line_is_optimal_against_a_finer_speed_search(cfg, maps, fine_search):
    """Each line's speed is the best of its 10 rpm grid, to within the grid's resolution.

    The 1 rpm search contains the 10 rpm grid, so its minimum is at most the line's cost;
    and the line costs at most the genset at the feasible 10 rpm point nearest to the
    fine optimum (the resolution bound: the grid's minimum is no worse than any of its
    points). The line's stored cost must be the genset's at the line's speed, and no
    other objective's line may be cheaper on this objective than the fine optimum.
    """
    rpm, nodes, cols, costs = fine_search
    step = cfg.genset.speed_step_rpm
    on_coarse = np.abs((rpm - rpm[0]) / step - np.round((rpm - rpm[0]) / step)) < 1e-9
    for obj, name in GENSET_COST.items():
        c = costs[obj]
        best = np.min(c, axis=-1)
        arg = np.argmin(c, axis=-1)
        candidates = on_coarse & np.isfinite(c)
        distance = np.where(candidates, np.abs(rpm - rpm[arg][..., None]), np.inf)
        nearest = np.argmin(distance, axis=-1)
        bound = np.take_along_axis(c, nearest[..., None], -1)[..., 0]
        line = maps.line(obj)
        own = line[name][np.ix_(nodes, cols)]
        speed = line["speed_rpm"][np.ix_(nodes, cols)]
        at_speed = np.take_along_axis(c, np.round(speed - rpm[0]).astype(int)[..., None], -1)
        np.testing.assert_allclose(own, at_speed[..., 0], rtol=1e-9, err_msg=obj)
        assert np.all(own >= best * (1 - 1e-12)), obj
        assert np.all(own <= bound * (1 + 1e-12)), obj
        # the 10 rpm grid resolves the optimum to within GRID_RESOLUTION of its cost
        assert np.all(own - best <= GRID_RESOLUTION[obj] * best), obj
        for other in OBJECTIVES:
            theirs = maps.line(other)[name][np.ix_(nodes, cols)]
            assert np.all(theirs >= best * (1 - 1e-12)), (obj, other)
            assert np.all(own <= theirs * (1 + 1e-12)), (obj, other)


def test_lines_are_finite_and_feasible_over_the_whole_grid(maps):
    assert maps.p_gen_w[0] == maps.p_gen_min_w and maps.p_gen_w[-1] == maps.p_gen_max_w
    assert maps.p_gen_max_w > 200e3
    for obj in OBJECTIVES:
        for name, arr in maps.line(obj).items():
            assert np.isfinite(arr).all(), (obj, name)
        assert maps.line(obj)["eng_feasible"].all()
        assert maps.line(obj)["gen_feasible"].all()


def test_heat_exergy_line_runs_faster_than_fuel_line(maps):
    fast = maps.line("heat_exergy")["speed_rpm"]
    slow = maps.line("fuel")["speed_rpm"]
    assert (fast >= slow).mean() > 0.9
    assert fast.mean() > slow.mean()


def test_engine_heat_exergy_dominates_generator_heat_exergy_on_every_loaded_line(maps):
    """Eq. (16): the genset's heat exergy is the larger of its two machines' everywhere; the
    engine's is the larger wherever the generator delivers power. Unloaded, at the hottest
    node, the generator's losses outweigh the default engine's idle heat exergy, which its
    light-load fuel lowers (docs/modelling.md §6.12): the paper's min |X_heat,eng| >
    max |X_heat,gen| (finding ``heat_eng_above_heat_gen``) is the model's only under load."""
    loaded = maps.p_gen_w > 0.0
    for obj in OBJECTIVES:
        line = maps.line(obj)
        eng, gen = np.abs(line["eng_x_heat_w"]), np.abs(line["gen_x_heat_w"])
        assert (eng > gen)[:, loaded].all()
        np.testing.assert_allclose(line["x_heat_genset_w"], np.maximum(eng, gen))


def test_fits_have_configured_degrees_and_small_error(cfg, maps):
    g = cfg.genset
    assert maps.fits["fuel"].degree == g.poly_degree_fuel
    assert maps.fits["exergy_destruction"].degree == g.poly_degree_exergy_destruction
    assert maps.fits["heat_exergy"].degree == g.poly_degree_heat_exergy
    # the fits' error as measured (3.87 %, 1.23 %, 1.01 %; on the Willans line alone, before
    # the light-load lift, 3.92, 1.16, 0.72 %; under the Seiliger trace 3.28, 2.66, 0.59 %;
    # the paper's 2.50, 3.66 and 2.43 %), to +-0.05 points: it moves with the shape of the
    # cost along the lines
    measured = {"fuel": 3.87, "exergy_destruction": 1.23, "heat_exergy": 1.01}
    for obj in OBJECTIVES:
        fit = maps.fits[obj]
        assert fit.rmse_pct == pytest.approx(measured[obj], abs=0.05), obj
        assert (maps.poly_cost(obj) > 0).all()
        # the fit and its own reported error agree
        rel = (maps.poly_cost(obj) - maps.cost_table(obj)) / maps.cost_table(obj)
        assert fit.rmse_pct == pytest.approx(100.0 * np.sqrt(np.mean(rel**2)), rel=1e-9)


def test_fit_recovers_a_polynomial_exactly():
    p = np.linspace(0, 200e3, 50)
    truth = np.stack([1 + 2e-5 * p + 3e-11 * p**2, 2 + 1e-5 * p])
    fit = fit_costs(p, truth, 2, 0.0)
    assert fit.rmse_pct < 1e-9
    with pytest.raises(ValueError, match="degree"):
        fit_costs(p[:3], truth[:, :3], 5, 0.0)


def test_cache_round_trip_and_key(tmp_path, cfg, maps, monkeypatch):
    path = tmp_path / "m.npz"
    maps.save(path)
    back = GensetMaps.load(path)
    assert back.digest == maps.digest == cfg.digest()
    np.testing.assert_array_equal(back.p_gen_w, maps.p_gen_w)
    for obj in OBJECTIVES:
        for name in maps.line(obj):
            np.testing.assert_array_equal(back.line(obj)[name], maps.line(obj)[name])
        np.testing.assert_array_equal(back.fits[obj].coeffs, maps.fits[obj].coeffs)


def test_cold_cache_builds_and_warm_cache_loads(tmp_path, cfg, monkeypatch):
    from exms_gym import maps as maps_mod

    monkeypatch.setenv("EXMS_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(maps_mod, "_MEMORY", {})
    calls = []
    real = maps_mod.build_maps
    monkeypatch.setattr(maps_mod, "build_maps", lambda c: calls.append(1) or real(c))
    first = maps_mod.load_maps(cfg)
    assert calls == [1] and maps_mod.maps_cache_path(cfg).is_file()
    monkeypatch.setattr(maps_mod, "_MEMORY", {})
    second = maps_mod.load_maps(cfg)
    assert calls == [1]  # loaded from disk, not rebuilt
    np.testing.assert_array_equal(first.cost_table("fuel"), second.cost_table("fuel"))


def test_too_coarse_grid_is_refused(cfg):
    from exms_gym.config import VehicleConfig

    data = cfg.model_dump()
    data["genset"]["p_gen_step_w"] = 100e3
    coarse = VehicleConfig.model_validate(data)
    with pytest.raises(RuntimeError, match="coarse"):
        build_maps(coarse)
