"""The compiled element functions: Eq. (18)'s P_batt bounds sit on the edges where the
reason codes change, and the numpy API, the kernels and the stage models agree."""

from __future__ import annotations

import numpy as np
import pytest

from exms_gym import kernels as K
from exms_gym.powertrain import Powertrain
from exms_gym.reasons import Reason

# a step past a bound, ten times the widest tolerance of the limits in watts: 1e-9 of SOC
# is Q_batt·V_oc·1e-9 ≈ 0.05 W of one second's battery power (1e-9 relative on the current,
# 1e-6 W on P_gen and 1e-9 K on T_gen are less)
DELTA_W = 0.5


@pytest.fixture(scope="module", params=["fuel", "heat_exergy"])
def pt(request, cfg, maps):
    return Powertrain(cfg, objective=request.param, maps=maps)


def _states(pt, n=4000, seed=3):
    rng = np.random.default_rng(seed)
    soc = np.where(
        rng.random(n) < 0.5,
        rng.uniform(pt.soc_min, pt.soc_max, n),
        # one step of current from the window's edges, where the SOC bounds bind
        np.where(rng.random(n) < 0.5, pt.soc_min, pt.soc_max) + rng.uniform(-3e-3, 3e-3, n),
    )
    soc = np.clip(soc, pt.soc_min, pt.soc_max)
    t = np.where(rng.random(n) < 0.5, rng.uniform(25.0, 125.0, n), rng.uniform(127.0, 130.0, n))
    p_req = rng.uniform(-150e3, 300e3, n)
    return soc, t, p_req


def test_each_bound_sits_on_the_edge_of_its_constraint(pt):
    kp = pt.kernel_params
    lo_v, hi_v = np.empty(4), np.empty(3)
    lo_c, hi_c = np.empty(4, np.int64), np.empty(3, np.int64)
    seen: set[int] = set()
    for soc, t, p_req in zip(*_states(pt), strict=True):
        K.p_batt_bounds(soc, t, p_req, 1.0, kp.battery, kp.genset, lo_v, lo_c, hi_v, hi_c)
        lo_order, hi_order = np.argsort(lo_v)[::-1], np.argsort(hi_v)
        lo, hi = lo_v[lo_order[0]], hi_v[hi_order[0]]
        if not (np.isfinite(lo) and lo < hi - 4 * DELTA_W):
            continue

        def reason(pb, soc=soc, t=t, p_req=p_req):
            return K.step_elem(soc, t, pb, p_req, 1.0, kp.battery, kp.genset).reason

        assert reason(hi - DELTA_W) == Reason.OK
        assert reason(lo + DELTA_W) == Reason.OK
        if hi_v[hi_order[1]] > hi + 2 * DELTA_W:  # this bound alone binds just past it
            assert reason(hi + DELTA_W) == hi_c[hi_order[0]], (soc, t, p_req)
            seen.add(int(hi_c[hi_order[0]]))
        if lo_v[lo_order[1]] < lo - 2 * DELTA_W:
            assert reason(lo - DELTA_W) == lo_c[lo_order[0]], (soc, t, p_req)
            seen.add(int(lo_c[lo_order[0]]))
    want = {Reason.CELL_CURRENT, Reason.SOC_LOW, Reason.SOC_HIGH, Reason.P_GEN_LOW,
            Reason.P_ENG_HIGH, Reason.T_GEN_HIGH}  # fmt: skip
    assert want <= seen, f"bounds never exercised: {sorted(Reason(c).name for c in want - seen)}"


def test_pack_power_and_current_invert_each_other(pt):
    ocv = np.interp(0.6, pt.soc_table, pt.ocv_table_v)
    r0 = np.interp(0.6, pt.soc_table, pt.r0_table_ohm)
    for i in (-140.0, -10.0, 0.0, 25.0, 140.0):
        p = K.pack_power(ocv, r0, i)
        back, ok = K.pack_current(ocv, r0, p)
        assert ok and back == pytest.approx(i, abs=1e-9)
    # beyond the peak of Eq. (5) the current does not exist
    _, ok = K.pack_current(ocv, r0, ocv * ocv / (4 * r0) * 1.0001)
    assert not ok


def test_the_brake_rule_keeps_the_genset_at_its_minimum_and_takes_no_more_than_regen(pt):
    p_min = pt.p_gen_min_w
    # regeneration the battery cannot take: the brakes take the surplus
    p_gen, brake = K.generator_power(-50e3, -20e3, p_min)
    assert p_gen == pytest.approx(p_min) and brake == pytest.approx(p_min + 30e3)
    # never more than the regenerative power itself
    p_gen, brake = K.generator_power(-5e3, 60e3, p_min)
    assert brake == pytest.approx(5e3) and p_gen == pytest.approx(-65e3 + 5e3)
    # traction: no brakes
    assert K.generator_power(80e3, 20e3, p_min) == (60e3, 0.0)
