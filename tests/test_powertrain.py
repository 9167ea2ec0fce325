import numpy as np
import pytest

from exms_gym.components.battery import BatteryPack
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


def test_power_balance_eq1_and_no_nan(pt, grid, cfg):
    """Eq. (1) closed with the battery power recomputed from the step's own current by the
    battery component (its terminal-power formula, not the kernel's), and the brakes used
    only where the rule allows them."""
    soc, t, pb, pr = grid
    res = pt.step(soc, t, pb, pr)
    for name in STEP_FIELDS:
        assert np.isfinite(getattr(res, name)).all(), name
    pack = BatteryPack(cfg.battery, cfg.reference)
    solvable = res.reason != Reason.BATTERY_POWER
    p_batt_from_i = pack.terminal_power_w(soc, res.i_batt_a)
    # the tabulated OCV and R0 of the kernels differ from the pack's own by the table
    # interpolation (~1e-7 relative): 0.05 W on powers of up to 300 kW
    np.testing.assert_allclose(
        (res.p_gen_w + p_batt_from_i - res.p_brake_w)[solvable], pr[solvable], rtol=0, atol=0.05
    )
    brake = res.p_brake_w > 0
    assert brake.any() and (pr[brake] < 0).all()  # only in regeneration
    assert (res.p_brake_w[brake] <= -pr[brake] + 1e-9).all()  # no more than the regen
    at_min = np.isclose(res.p_gen_w[brake], pt.p_gen_min_w, rtol=0, atol=1e-6)
    all_regen = np.isclose(res.p_brake_w[brake], -pr[brake], rtol=1e-12, atol=0)
    assert at_min.any() and all_regen.any() and (at_min | all_regen).all()
    # short of P_gen,min even with all the regeneration braked: refused as P_GEN_LOW
    short = ~at_min & (res.reason[brake] != Reason.CELL_CURRENT)
    short &= res.reason[brake] != Reason.BATTERY_POWER
    assert (res.reason[brake][short & (res.p_gen_w[brake] < pt.p_gen_min_w)] != Reason.OK).all()
    np.testing.assert_array_equal(res.p_gen_w[~brake], (pr - pb)[~brake])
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


def test_power_limits_match_the_current_limits(pt, cfg):
    soc = np.linspace(0.4, 0.8, 9)
    p_min, p_max = pt.battery_power_limits_w(soc)
    assert (p_min < 0).all() and (p_max > 0).all()
    q_c = cfg.battery.capacity_c
    for p_edge, sign in ((p_max, 1.0), (p_min, -1.0)):
        inside = pt.battery_step(soc, 0.999 * p_edge)
        # inside the current limits a point is feasible unless the SOC window binds, and
        # that only where the step's own current leaves the window (SOC − I·dt/Q)
        leaves = (soc - inside.i_batt_a / q_c < pt.soc_min) | (
            soc - inside.i_batt_a / q_c > pt.soc_max
        )
        want = np.where(leaves, Reason.SOC_LOW if sign > 0 else Reason.SOC_HIGH, Reason.OK)
        np.testing.assert_array_equal(inside.reason, want)
        assert leaves.sum() == 1  # the window's own edge, at SOC_min (SOC_max) exactly
        outside = pt.battery_step(soc, 1.01 * p_edge)
        assert (outside.reason == Reason.CELL_CURRENT).all()


def test_battery_step_equals_the_battery_component(pt, cfg):
    """The kernels' tabulated pack against :class:`BatteryPack` itself: same current and
    next SOC up to the OCV/R0 tables' interpolation (measured 1e-7 relative on the
    current, 1.4e-10 on SOC, against a mean step of 8e-4)."""
    pack = BatteryPack(cfg.battery, cfg.reference)
    rng = np.random.default_rng(0)
    soc = rng.uniform(0.41, 0.79, 500)
    p_min, p_max = pt.battery_power_limits_w(soc)
    p = rng.uniform(0.95 * p_min, 0.95 * p_max)
    ours, theirs = pt.battery_step(soc, p), pack.step(soc, p)
    np.testing.assert_allclose(ours.i_batt_a, theirs.i_batt_a, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ours.soc_next, theirs.soc_next, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.i_cell_a, theirs.i_cell_a, rtol=1e-6, atol=1e-6)


def test_generator_heats_towards_its_steady_temperature(pt, cfg):
    # 6,000 steps of 60 s: 26 time constants C_gen/h (3.9 h)
    t = np.full(1, 25.0)
    for _ in range(6000):
        g = pt.genset_step(t, 150e3, 60.0)
        t = g.t_gen_next_c
    h = cfg.generator.heat_transfer_coeff_w_per_k
    assert t[0] == pytest.approx(25.0 + g.p_loss_gen_w[0] / h, rel=1e-4)
    assert t[0] > 40.0


def test_exergy_terms_of_every_component_are_returned_and_signed(pt, cfg):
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
    # Eq. (12) by hand, with the config's fuel C_xH_y and LHV (read with the H/C ratio).
    # The terms are the engine model's at the line's interpolated speed, the fuel rate the
    # line's table interpolated: they differ by the interpolation, measured 9.4e-5 relative
    # (5e-6 under the Seiliger trace; the first-law cycle's fuel factor is bilinear, with a
    # kink where it leaves 1)
    e = cfg.engine
    x, y = e.fuel_carbon_atoms, e.fuel_hydrogen_atoms
    phi = 1.04224 + 0.011925 * y / x - 0.042 / x
    assert t["x_fuel_eng_w"] == pytest.approx(res.fuel_kg_s * e.lhv_j_per_kg * phi, rel=2e-4)


def test_costs_poly_and_table_agree_within_fit_error(cfg, maps):
    """Between 20 and 200 kW at 40 °C the polynomial and the table differ by less than the
    fit's own RMSE over the whole line (measured 0.82, 1.59, 0.12 % against the fits'
    3.28, 2.66, 0.59 %); a wrong node, degree or scaling breaks it."""
    for obj in OBJECTIVES:
        a = Powertrain(cfg, obj, "poly", maps=maps)
        b = Powertrain(cfg, obj, "table", maps=maps)
        p = np.linspace(20e3, 200e3, 50)
        ca = a.genset_step(40.0, p).cost
        cb = b.genset_step(40.0, p).cost
        rms_pct = 100 * np.sqrt(np.mean(((ca - cb) / cb) ** 2))
        assert 0.0 < rms_pct < maps.fits[obj].rmse_pct, obj


def test_bad_arguments_are_refused(cfg, maps):
    with pytest.raises(ValueError, match="objective"):
        Powertrain(cfg, "speed", maps=maps)
    with pytest.raises(ValueError, match="costs"):
        Powertrain(cfg, "fuel", "spline", maps=maps)
    pt = Powertrain(cfg, "fuel", maps=maps)
    with pytest.raises(ValueError, match="p_batt_w"):
        pt.step(0.6, 30.0, np.nan, 1e3)


def test_a_powertrain_is_built_from_a_profile_name_a_file_or_a_config(tmp_path):
    from exms_gym.config import DEFAULT_VEHICLE, load_vehicle_config
    from exms_gym.powertrain import Powertrain
    from exms_gym.profiles import load_vehicle

    paper = load_vehicle("m_atv-paper").cfg.digest()
    assert Powertrain("m_atv-paper").cfg.digest() == paper
    assert Powertrain(load_vehicle("m_atv-paper")).cfg.digest() == paper
    file = tmp_path / "mine.yaml"
    file.write_text(DEFAULT_VEHICLE.read_text())
    assert Powertrain(file).cfg.digest() == Powertrain(load_vehicle_config()).cfg.digest()
    assert Powertrain().cfg.digest() == load_vehicle_config().digest()
    with pytest.raises(ValueError, match="unknown vehicle profile 'm_atvv'"):
        Powertrain("m_atvv")
    with pytest.raises(
        ValueError,
        match="cfg must be a profile name, a vehicle YAML file, "
        "a Vehicle or a VehicleConfig, got 3",
    ):
        Powertrain(3)
