"""The light-load reading (``engine.light_load_fuel``, docs/modelling.md §6.12): the Willans
line lifted at low torque to a published map's no-load fuel, fading with the load. Its
no-load fuel is the published one, the lift leaves the line alone beyond the fade and
meets it smoothly, the fuel still rises with torque, and the engine's balances close and
its second law holds with it."""

from __future__ import annotations

import numpy as np
import pytest

from exms_gym.components import engine_no_load as nl
from exms_gym.components import published_no_load as pub
from exms_gym.components.engine import RPM_TO_RAD_S, DieselEngine
from exms_gym.config import ConfigError, with_overrides
from exms_gym.profiles import load_vehicle

READING = {"engine.light_load_fuel": "vecto_6_9l", "engine.light_load_fade": 0.06}
SPEEDS_RPM = np.array([800.0, 1000.0, 1300.0, 1650.0, 2100.0])


def _engine(profile: str, **more) -> DieselEngine:
    cfg = load_vehicle(profile, {**READING, **more}).cfg
    return DieselEngine(cfg.engine, cfg.reference)


@pytest.fixture(scope="module", params=["m_atv", "m_atv-seiliger"])
def lifted(request) -> DieselEngine:
    return _engine(request.param)


def test_the_no_load_fuel_is_the_published_maps_scaled_to_the_displacement(lifted):
    table = nl.comparison(lifted)
    ours = table[table["map"] == pub.VECTO_6_9L.name]
    assert len(ours) >= 5
    assert np.allclose(ours["model_over_published"], 1.0, rtol=0.0, atol=1e-9)
    # the other map is not the one read: the engine's stays below it, as without the lift
    other = table[table["map"] == pub.VECTO_12_7L.name]["model_over_published"]
    assert other.max() < 0.8


def test_beyond_the_fade_the_fuel_is_the_engines_without_the_lift(lifted, cfg):
    plain = DieselEngine(lifted.cfg.model_copy(update={"light_load_fuel": None,
                                                       "light_load_fade": None}), cfg.reference)  # fmt: skip
    w = SPEEDS_RPM * RPM_TO_RAD_S
    for load in (0.0601, 0.1, 0.5, 1.0):
        tau = load * lifted.full_load_torque_nm(w)
        assert np.array_equal(lifted.base_fuel_power_w(w, tau), plain.base_fuel_power_w(w, tau))
    idle = lifted.base_fuel_power_w(w, 0.0) - plain.base_fuel_power_w(w, 0.0)
    assert np.all(idle > 0.0)  # the published no-load fuel lies above the Willans line


def test_the_lift_meets_the_line_with_its_slope_and_the_fuel_rises_with_torque(lifted):
    for rpm in SPEEDS_RPM:
        w = rpm * RPM_TO_RAD_S
        tau_fl = float(lifted.full_load_torque_nm(w))
        tau = np.linspace(0.0, 0.2 * tau_fl, 801)
        base = lifted.base_fuel_power_w(np.full_like(tau, w), tau)
        slope = np.diff(base) / np.diff(tau)
        assert np.all(slope > 0.0), rpm  # more torque, more fuel, also inside the fade
        at = 0.06 * tau_fl
        h = 1e-4 * tau_fl
        left, mid, right = lifted.base_fuel_power_w(w, np.array([at - h, at, at + h]))
        assert (mid - left) / h == pytest.approx((right - mid) / h, rel=2e-3)
        fuel = lifted.evaluate(np.full_like(tau, w), tau).p_fuel_w
        assert np.all(np.diff(fuel) > 0.0), rpm


def test_the_balances_close_and_no_point_breaks_the_second_law(lifted):
    w = np.repeat(np.linspace(800.0, 2100.0, 27) * RPM_TO_RAD_S, 41)
    load = np.tile(np.concatenate([np.linspace(0.0, 0.12, 25), np.linspace(0.15, 1.0, 16)]), 27)
    p = lifted.evaluate(w, load * lifted.full_load_torque_nm(w))
    assert np.all(p.feasible)
    assert np.max(np.abs(p.energy_residual_w())) < 1e-6 * np.max(p.p_fuel_w)
    assert np.max(np.abs(p.exergy_residual_w())) < 1e-6 * np.max(p.x_fuel_w)
    assert np.all(p.x_others_w < 0.0) and np.all(p.x_dest_w < 0.0)
    assert np.all(p.t_exh_k > lifted.t0_k) and np.all(p.lambda_ > 1.0)


def test_the_first_law_cycle_burns_the_published_idle_fuel_as_the_no_load_module_does():
    engine = _engine("m_atv")
    for rpm in (800.0, 1500.0):
        w = rpm * RPM_TO_RAD_S
        fuel = float(pub.VECTO_6_9L.scaled_fuel_power_w(rpm, engine.displacement_m3))
        p = engine.evaluate(w, 0.0)
        assert float(p.p_fuel_w) == pytest.approx(fuel, rel=1e-12)
        alone = nl.exhaust_with_fuel(engine, w, fuel)
        assert float(p.t_exh_k) == pytest.approx(alone.t_exh_k, abs=1.5)


@pytest.mark.parametrize("profile", ["m_atv", "m_atv-seiliger"])
def test_a_fade_so_short_that_the_fuel_would_fall_with_torque_is_refused(profile):
    # at 800 rpm the lift is 4.4 kW and the line rises by 189 kW per unit of load
    with pytest.raises(
        ValueError, match=r"light_load_fade 0.04: .* 800 rpm; the least fade is 0.0465"
    ):
        _engine(profile, **{"engine.light_load_fade": 0.04})
    _engine("m_atv-seiliger", **{"engine.light_load_fade": 0.0466})


def test_the_rise_is_the_excess_over_the_line_and_fades_to_nothing():
    rise = pub.light_load_rise_w([10.0, 10.0, 10.0, 5.0], [8.0, 8.0, 8.0, 8.0],
                                 [0.0, 0.03, 0.06, 0.0], 0.06)  # fmt: skip
    assert rise.tolist() == pytest.approx([2.0, 0.5, 0.0, 0.0])
    with pytest.raises(ValueError, match="fade"):
        pub.light_load_rise_w(1.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"engine.light_load_fuel": "vecto_6_9l"}, "light_load_fuel and light_load_fade go together"),
        ({"engine.light_load_fade": 0.06}, "light_load_fuel and light_load_fade go together"),
        ({**READING, "engine.light_load_fuel": "vecto_12_7l"},
         "vecto_12_7l is published at 600-1857.3 rpm"),
        ({**READING, "engine.light_load_fade": 1.5}, "light_load_fade"),
        ({**READING, "engine.light_load_fuel": "vecto_9l"}, "light_load_fuel"),
    ],
)  # fmt: skip
def test_a_reading_the_data_cannot_carry_is_refused_by_key(overrides, message):
    line = load_vehicle("m_atv-seiliger").cfg  # no reading of its own: each override is one
    with pytest.raises(ConfigError, match=message):
        with_overrides(line, overrides, file="test")


def test_the_config_offers_exactly_the_published_maps():
    """The key's choices are the maps the engine can read: a map added to one and not the
    other would be refused by the config or fail in the engine."""
    import typing

    from exms_gym.config import EngineConfig

    choices = typing.get_args(EngineConfig.model_fields["light_load_fuel"].annotation)
    offered = {c for arg in choices for c in typing.get_args(arg)}
    assert offered == set(pub.BY_KEY)
