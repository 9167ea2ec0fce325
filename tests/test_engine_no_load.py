"""The engine's no-load state against published heavy-duty maps
(:mod:`exms_gym.components.engine_no_load`, docs/modelling.md §6.11): the exhaust closed by
the engine's own first law, the published maps' no-load fuel beside the model's, and the
idle exhaust that the published fuel leaves through the default engine's first-law cycle."""

from __future__ import annotations

import numpy as np
import pytest

from exms_gym.components import engine_no_load as nl
from exms_gym.components import published_no_load as pub
from exms_gym.components.engine import RPM_TO_RAD_S, DieselEngine
from exms_gym.profiles import load_vehicle

IDLE_RPM = 800.0
IDLE_W = IDLE_RPM * RPM_TO_RAD_S


#: the default's light-load reading taken out: the Willans line that §6.12 lifts
WILLANS_LINE = {"engine.light_load_fuel": None, "engine.light_load_fade": None}


@pytest.fixture(scope="module")
def engine() -> DieselEngine:
    """The default engine on the Willans line alone, which the published maps were set
    beside (§6.11) before the default took the lift of §6.12."""
    cfg = load_vehicle("m_atv", WILLANS_LINE).cfg
    return DieselEngine(cfg.engine, cfg.reference)


@pytest.fixture(scope="module")
def published_idle(engine) -> dict[str, nl.NoLoadExhaust]:
    return {ref.name: nl.exhaust_with_fuel(engine, IDLE_W,
                                           ref.scaled_fuel_power_w(IDLE_RPM, engine.displacement_m3))
            for ref in pub.PUBLISHED}  # fmt: skip


@pytest.mark.parametrize("profile", ["m_atv", "m_atv-seiliger"])
def test_the_exhaust_temperature_is_the_engines_own_closure_of_its_first_law(profile):
    """The closure the no-load phasing reads, fed a point's fuel and exhaust enthalpy,
    gives that point's exhaust temperature (its air path, lambda and exhaust gas alike)."""
    cfg = load_vehicle(profile).cfg
    e = DieselEngine(cfg.engine, cfg.reference)
    w = np.array([800.0, 1200.0, 1650.0, 2100.0]) * RPM_TO_RAD_S
    for tau in (np.zeros(4), 0.5 * e.full_load_torque_nm(w)):
        p = e.evaluate(w, tau)
        t = e.exhaust_temperature_k(w, p.p_fuel_w, p.h_exh_w)
        assert np.allclose(t, p.t_exh_k, rtol=0.0, atol=1e-6)
        # a scalar point and a column of points give the same
        assert float(e.exhaust_temperature_k(w[0], p.p_fuel_w[0], p.h_exh_w[0])) == t[0]
        assert e.exhaust_temperature_k(w[:, None], p.p_fuel_w[:, None], p.h_exh_w[:, None]
                                       ).shape == (4, 1)  # fmt: skip
    # more enthalpy in the same gas is a hotter exhaust
    hot = e.exhaust_temperature_k(w, p.p_fuel_w, p.h_exh_w + 1e3)
    assert np.all(hot > p.t_exh_k)


@pytest.mark.parametrize("ref", pub.PUBLISHED, ids=lambda r: r.name)
def test_a_published_maps_no_load_fuel_rises_with_speed(ref):
    """Friction and pumping rise with speed, and so does the fuel that drives them; per
    cycle (as an MEP) it stays within what heavy-duty diesels burn at no load."""
    fuel = np.array([ref.fuel_power_w(s) for s in ref.speed_rpm])
    assert np.all(np.diff(fuel) > 0.0)
    assert len(ref.speed_rpm) == len(ref.fuel_g_h)
    mep = [
        nl.fuel_mep_pa(f, s, ref.displacement_m3) for f, s in zip(fuel, ref.speed_rpm, strict=True)
    ]
    assert 150e3 < min(mep) and max(mep) < 450e3


def test_the_published_fuel_is_read_between_its_speeds_only():
    ref = pub.VECTO_6_9L
    assert ref.fuel_power_w(808.5) == pytest.approx(737.35 / 3.6e6 * 42.7e6)
    assert ref.scaled_fuel_power_w(808.5, 2 * ref.displacement_m3) == pytest.approx(
        2 * ref.fuel_power_w(808.5)
    )
    with pytest.raises(ValueError, match="600-2353.2 rpm, not 2500"):
        ref.fuel_power_w(2500.0)


def test_the_engines_no_load_fuel_lies_below_both_published_maps(engine):
    """Documented (§6.11): per unit of displacement the Willans line's no-load fuel is
    82-91 % of the 6.9 L map's and 59-64 % of the 12.7 L map's, at every published speed it
    runs."""
    table = nl.comparison(engine)
    small = table[table["map"] == pub.VECTO_6_9L.name]["model_over_published"]
    large = table[table["map"] == pub.VECTO_12_7L.name]["model_over_published"]
    assert len(small) == 7 and len(large) == 8
    assert 0.81 < small.min() and small.max() < 0.92
    assert 0.57 < large.min() and large.max() < 0.66


def test_phased_with_its_own_idle_fuel_the_cycle_gives_the_engines_idle_exhaust(engine):
    own = engine.evaluate(IDLE_W, 0.0)
    # a hair above the engine's idle fuel, which is the least that delivers the friction
    run = nl.exhaust_with_fuel(engine, IDLE_W, 1.0005 * float(own.p_fuel_w))
    assert run.t_exh_k == pytest.approx(float(own.t_exh_k), abs=1.5)
    assert run.h_exh_w == pytest.approx(float(own.h_exh_w), rel=0.02)


def test_the_published_idle_fuel_leaves_the_idle_exhaust_hotter_than_the_models(
    engine, published_idle, cfg
):
    """Documented (§6.11, §6.12): scaled to 10.0 L, the maps' no-load fuel at 800 rpm is
    12.6 and 17.1 kW (the Willans line's engine: 10.4 kW); phased to deliver the model's
    friction, the first-law cycle leaves the exhaust at 397 K and 451 K, against the line's
    362 K; the default, lifted to the first, idles at its 397 K."""
    small, large = published_idle[pub.VECTO_6_9L.name], published_idle[pub.VECTO_12_7L.name]
    assert small.p_fuel_w == pytest.approx(12.6e3, abs=50.0)
    assert large.p_fuel_w == pytest.approx(17.1e3, abs=50.0)
    assert small.t_exh_k == pytest.approx(397.0, abs=1.5)
    assert large.t_exh_k == pytest.approx(451.0, abs=1.5)
    for run in (small, large):  # the first law: what the friction and the walls leave
        assert run.q_wall_w > 0.0
        assert run.h_exh_w == pytest.approx(
            run.p_fuel_w - run.q_wall_w - float(engine.friction_power_w(IDLE_W)), rel=1e-3
        )
    assert float(engine.evaluate(IDLE_W, 0.0).t_exh_k) < small.t_exh_k - 30.0
    # the default, lifted to the 6.9 L map's no-load fuel, idles as that fuel leaves it
    lifted = DieselEngine(cfg.engine, cfg.reference).evaluate(IDLE_W, 0.0)
    assert float(lifted.p_fuel_w) == pytest.approx(small.p_fuel_w, rel=1e-9)
    assert float(lifted.t_exh_k) == pytest.approx(small.t_exh_k, abs=1.5)


def test_a_fuel_that_cannot_drive_the_friction_or_an_engine_without_the_cycle_is_refused(
    engine,
):
    willans = float(engine.willans_fuel_power_w(IDLE_W, 0.0))
    with pytest.raises(ValueError, match="cannot deliver the friction work"):
        nl.exhaust_with_fuel(engine, IDLE_W, willans)
    trace = load_vehicle("m_atv-seiliger").cfg
    with pytest.raises(ValueError, match="Seiliger trace"):
        nl.exhaust_with_fuel(DieselEngine(trace.engine, trace.reference), IDLE_W, 12e3)
