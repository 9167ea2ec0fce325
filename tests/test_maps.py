import numpy as np
import pytest

from exms_gym.maps import GensetMaps, build_maps, fit_costs
from exms_gym.objectives import COST_COLUMN, OBJECTIVES


def test_each_line_is_optimal_for_its_own_objective(maps):
    for obj in OBJECTIVES:
        own = maps.line(obj)[COST_COLUMN[obj]]
        for other in OBJECTIVES:
            theirs = maps.line(other)[COST_COLUMN[obj]]
            assert (own <= theirs * (1 + 1e-12)).all(), (obj, other)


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


def test_engine_heat_exergy_dominates_generator_heat_exergy_on_every_line(maps):
    for obj in OBJECTIVES:
        line = maps.line(obj)
        assert (np.abs(line["eng_x_heat_w"]) > np.abs(line["gen_x_heat_w"])).all()
        np.testing.assert_allclose(line["x_heat_genset_w"], np.abs(line["eng_x_heat_w"]))


def test_fits_have_configured_degrees_and_small_error(cfg, maps):
    g = cfg.genset
    assert maps.fits["fuel"].degree == g.poly_degree_fuel
    assert maps.fits["exergy_destruction"].degree == g.poly_degree_exergy_destruction
    assert maps.fits["heat_exergy"].degree == g.poly_degree_heat_exergy
    for obj in OBJECTIVES:
        fit = maps.fits[obj]
        assert 0.0 < fit.rmse_pct < 15.0
        assert (maps.poly_cost(obj) > 0).all()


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
