"""Vehicle dynamics (paper §2.2): the road-load equation by its own laws."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from exms_gym.components.vehicle import VehicleDynamics
from exms_gym.config import load_vehicle_config

CFG = load_vehicle_config()
BODY = CFG.vehicle
VD = VehicleDynamics(BODY)
M, G = BODY.mass_kg, BODY.gravity_m_per_s2


def test_standstill_flat_needs_no_power() -> None:
    assert VD.wheel_power_w(0.0, 0.0, 0.0) == 0.0
    assert VD.wheel_force_n(0.0, 0.0, 0.0) == pytest.approx(BODY.rolling_resistance_coeff * M * G)


def test_terms_add_up_at_a_known_point() -> None:
    v, a, grade = 10.0, 0.5, 0.05
    theta = np.arctan(grade)
    expected = (
        M * a
        + M * G * np.sin(theta)
        + BODY.rolling_resistance_coeff * M * G * np.cos(theta)
        + 0.5 * BODY.air_density_kg_per_m3 * BODY.frontal_area_m2 * BODY.drag_coeff * v**2
    )
    assert VD.wheel_power_w(v, a, grade) == pytest.approx(v * expected, rel=1e-12)


def test_cruise_at_20_mph_on_the_flat_is_a_few_tens_of_kw_at_most() -> None:
    p = VD.wheel_power_w(8.9408, 0.0, 0.0)
    assert 10e3 < p < 30e3


@given(
    v=st.floats(0.1, 40.0),
    a=st.floats(-3.0, 3.0),
    g1=st.floats(-0.5, 0.5),
    g2=st.floats(-0.5, 0.5),
)
def test_power_rises_with_grade_and_acceleration(v: float, a: float, g1: float, g2: float) -> None:
    lo, hi = sorted((g1, g2))
    assert VD.wheel_power_w(v, a, hi) >= VD.wheel_power_w(v, a, lo)
    assert VD.wheel_power_w(v, a + 0.1, lo) > VD.wheel_power_w(v, a, lo)


def test_broadcasts_over_arrays() -> None:
    v = np.linspace(0.0, 20.0, 5)[:, None]
    grade = np.array([-0.05, 0.0, 0.05])[None, :]
    assert VD.wheel_power_w(v, 0.0, grade).shape == (5, 3)


@pytest.mark.parametrize(
    ("args", "word"),
    [
        ((-1.0, 0.0, 0.0), "speed_mps"),
        ((np.nan, 0.0, 0.0), "speed_mps"),
        ((1.0, np.inf, 0.0), "accel_mps2"),
        ((1.0, 0.0, np.nan), "grade"),
    ],
)
def test_bad_input_is_refused(args: tuple[float, float, float], word: str) -> None:
    with pytest.raises(ValueError, match=word):
        VD.wheel_power_w(*args)
