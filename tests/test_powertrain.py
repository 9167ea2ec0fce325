import numpy as np
import pytest

from exms_gym.kernels import StepOut
from exms_gym.objectives import OBJECTIVES
from exms_gym.powertrain import Powertrain
from exms_gym.reasons import Reason


@pytest.fixture(scope="module", params=OBJECTIVES)
def pt(request, cfg, maps):
    return Powertrain(cfg, request.param, maps=maps)


@pytest.fixture(scope="module")
def grid():
    rng = np.random.default_rng(1)
    n = 400
    return (
        rng.uniform(0.38, 0.82, n),
        rng.uniform(25.0, 132.0, n),
        rng.uniform(-90e3, 90e3, n),
        rng.uniform(-80e3, 300e3, n),
    )


STEP_FIELDS = StepOut._fields[:-1]


def test_one_point_at_a_time_equals_the_grid(pt, grid):
    soc, t, pb, pr = grid
    res = pt.step(soc, t, pb, pr)
    for n in range(0, soc.size, 37):
        one = pt.step(soc[n], t[n], pb[n], pr[n])
        sc = pt.step_scalar(soc[n], t[n], pb[n], pr[n])
        for name in STEP_FIELDS:
            assert getattr(one, name) == pytest.approx(getattr(res, name)[n], rel=1e-12, abs=1e-12)
            assert getattr(sc, name) == pytest.approx(getattr(res, name)[n], rel=1e-12, abs=1e-12)
        assert one.reason == res.reason[n] == sc.reason


def test_the_dps_two_halves_equal_the_whole_step(pt, grid):
    """The DP evaluates the battery over (SOC, P_batt) and the genset over (T_gen, P_gen)
    separately; together they must be the step the environment takes."""
    soc, t, pb, pr = grid
    res = pt.step(soc, t, pb, pr)
    bat = pt.battery_step(soc, pb)
    p_gen, brake = pt.generator_power_w(pr, pb)
    gen = pt.genset_step(t, p_gen)
    np.testing.assert_array_equal(bat.soc_next, res.soc_next)
    np.testing.assert_array_equal(p_gen, res.p_gen_w)
    np.testing.assert_array_equal(brake, res.p_brake_w)
    np.testing.assert_array_equal(gen.t_gen_next_c, res.t_gen_next_c)
    np.testing.assert_array_equal(gen.cost, res.cost)
    np.testing.assert_array_equal(np.where(bat.reason != 0, bat.reason, gen.reason), res.reason)


def test_power_balance_eq1_and_no_nan(pt, grid):
    soc, t, pb, pr = grid
    res = pt.step(soc, t, pb, pr)
    for name in STEP_FIELDS:
        assert np.isfinite(getattr(res, name)).all(), name
    np.testing.assert_allclose(res.p_gen_w + pb, pr + res.p_brake_w, rtol=0, atol=1e-6)
    assert (res.p_brake_w >= 0).all() and (res.p_brake_w <= np.maximum(-pr, 0) + 1e-9).all()
    ok = res.feasible
    assert ok.any() and (~ok).any()
    assert (res.soc_next[ok] >= pt.soc_min - 1e-9).all()
    assert (res.soc_next[ok] <= pt.soc_max + 1e-9).all()
    assert (res.t_gen_next_c[ok] <= pt.t_gen_max_c + 1e-9).all()
    assert (res.p_gen_w[ok] <= pt.p_gen_max_w + 1e-6).all()
    assert (res.cost[ok] > 0).all()


def test_battery_discharge_lowers_soc_and_current_follows_eq5(pt):
    soc = np.full(5, 0.6)
    p = np.array([-40e3, -10e3, 0.0, 10e3, 40e3])
    b = pt.battery_step(soc, p)
    assert np.all(np.diff(b.soc_next) < 0)
    ocv = np.interp(soc, pt.soc_table, pt.ocv_table_v)
    r0 = np.interp(soc, pt.soc_table, pt.r0_table_ohm)
    np.testing.assert_allclose(ocv * b.i_batt_a - r0 * b.i_batt_a**2, p, rtol=1e-10, atol=1e-6)
    assert b.feasible.all()


@pytest.mark.parametrize(
    ("soc", "p_batt", "reason"),
    [
        (0.6, 5e5, Reason.BATTERY_POWER),
        (0.6, 70e3, Reason.CELL_CURRENT),
        (0.6, -120e3, Reason.CELL_CURRENT),
        (0.4, 20e3, Reason.SOC_LOW),
        (0.8, -20e3, Reason.SOC_HIGH),
    ],
)
def test_battery_constraints_name_the_binding_one(pt, soc, p_batt, reason):
    assert pt.battery_step(soc, p_batt).reason == reason


def test_genset_constraints_name_the_binding_one(pt):
    g = pt.genset_step(
        np.array([30.0, 30.0, 30.0, 130.0]), np.array([-5e3, 300e3, pt.p_gen_max_w + 5e3, 200e3])
    )
    assert list(g.reason) == [
        Reason.P_GEN_LOW,
        Reason.P_GEN_HIGH,
        Reason.P_ENG_HIGH,
        Reason.T_GEN_HIGH,
    ]


def test_power_limits_match_the_current_limits(pt):
    soc = np.linspace(0.4, 0.8, 9)
    p_min, p_max = pt.battery_power_limits_w(soc)
    assert (p_min < 0).all() and (p_max > 0).all()
    inside = pt.battery_step(soc, 0.999 * p_max)
    assert inside.feasible.all() or (inside.reason == Reason.SOC_LOW).any()
    outside = pt.battery_step(soc, 1.01 * p_max)
    assert (outside.reason == Reason.CELL_CURRENT).all()


def test_generator_heats_towards_its_steady_temperature(pt, cfg):
    t = np.full(1, 25.0)
    for _ in range(6000):
        g = pt.genset_step(t, 150e3)
        t = g.t_gen_next_c
    h = cfg.generator.heat_transfer_coeff_w_per_k
    assert t[0] == pytest.approx(25.0 + g.p_loss_gen_w[0] / h, rel=1e-4)
    assert t[0] > 40.0


def test_exergy_terms_of_every_component_are_returned_and_signed(pt):
    res = pt.step(
        np.full(3, 0.6), np.array([30.0, 60.0, 90.0]), np.full(3, 5e3), np.full(3, 80e3), terms=True
    )
    t = res.terms
    for key in (
        "x_fuel_eng_w",
        "x_heat_eng_w",
        "x_exh_eng_w",
        "x_comb_eng_w",
        "x_dest_gen_w",
        "x_heat_gen_w",
        "x_dest_batt_w",
        "x_work_gen_w",
    ):
        assert key in t and np.isfinite(t[key]).all(), key
    assert (t["x_fuel_eng_w"] > 0).all()
    for key in ("x_heat_eng_w", "x_exh_eng_w", "x_comb_eng_w", "x_dest_gen_w", "x_dest_batt_w"):
        assert (t[key] <= 0).all(), key
    fuel_exergy = t["x_fuel_eng_w"]
    assert fuel_exergy == pytest.approx(res.fuel_kg_s * 43e6 * 1.0616, rel=0.02)


def test_costs_poly_and_table_agree_within_fit_error(cfg, maps):
    for obj in OBJECTIVES:
        a = Powertrain(cfg, obj, "poly", maps=maps)
        b = Powertrain(cfg, obj, "table", maps=maps)
        p = np.linspace(20e3, 200e3, 50)
        ca = a.genset_step(40.0, p).cost
        cb = b.genset_step(40.0, p).cost
        assert np.sqrt(np.mean(((ca - cb) / cb) ** 2)) < 0.15


def test_bad_arguments_are_refused(cfg, maps):
    with pytest.raises(ValueError, match="objective"):
        Powertrain(cfg, "speed", maps=maps)
    with pytest.raises(ValueError, match="costs"):
        Powertrain(cfg, "fuel", "spline", maps=maps)
    pt = Powertrain(cfg, "fuel", maps=maps)
    with pytest.raises(ValueError, match="p_batt_w"):
        pt.step(0.6, 30.0, np.nan, 1e3)
