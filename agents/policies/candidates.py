"""Genset power commands at one state, as the powertrain sees them.

The model-based policies pick among the commands that the powertrain reports feasible at
the present state (:func:`candidates`, one compiled pass over
:func:`exms_gym.kernels.step_grid`), so the environment's clipping does not engage for
them, except in regeneration at a full battery, where no genset command is feasible: they
then command P_gen,min and the environment's brakes take the surplus
(:func:`fallback_command`). :func:`command_action` turns the chosen command into the
environment's action through :class:`exms_gym.actions.ActionMap`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from agents.policies.interface import PolicyError, PolicyInput
from exms_gym import kernels as K
from exms_gym.powertrain import Powertrain

__all__ = [
    "Candidates",
    "candidates",
    "command_action",
    "fallback_command",
    "genset_best_point",
    "nearest_feasible",
]


def command_action(pt: Powertrain, p_gen_w) -> np.ndarray:
    """The action in [-1, 1] that commands ``p_gen_w``, float32 of shape (1,).

    Raises:
        PolicyError: if the command is not finite or lies outside [P_gen,min, P_gen,max]
            (beyond 1 mW).
    """
    p = float(np.asarray(p_gen_w, dtype=float).reshape(-1)[0])
    if not np.isfinite(p):
        raise PolicyError(f"genset command must be finite; got {p}")
    amap = pt.action_map
    lo, hi = amap.p_gen_min_w, amap.p_gen_max_w
    if p < lo - 1e-3 or p > hi + 1e-3:
        raise PolicyError(f"genset command {p:.1f} W outside [{lo:.1f}, {hi:.1f}] W")
    return np.array([min(max(amap.action(p), -1.0), 1.0)], dtype=np.float32)


@dataclass(frozen=True)
class Candidates:
    """Genset power commands at one state and what the powertrain makes of them."""

    p_gen_w: np.ndarray
    p_batt_w: np.ndarray
    cost: np.ndarray  # running cost of the objective (kg/s or W)
    i_batt_a: np.ndarray
    reason: np.ndarray  # int8 Reason codes, 0 where feasible
    t_gen_next_c: np.ndarray  # the generator temperature at the end of the step (Eq. 17)
    p_loss_gen_w: np.ndarray  # the generator's losses over the step

    @property
    def feasible(self) -> np.ndarray:
        return self.reason == 0


def candidates(pt: Powertrain, inp: PolicyInput, step_w: float = 1000.0) -> Candidates:
    """Every ``step_w`` of P_gen over [P_gen,min, P_gen,max], plus the commands at the
    battery's power limits, evaluated at the present state by the powertrain's kernels."""
    if not step_w > 0.0:
        raise PolicyError(f"candidate step must be positive; got {step_w} W")
    lo, hi = pt.p_gen_min_w, pt.p_gen_max_w
    grid = _base_grid(lo, hi, step_w)
    p_bmin, p_bmax = pt.battery_power_limits_w(inp.soc)
    # 1 W inside the current limits, so that the float32 action still lands inside them
    edges = np.clip([inp.p_req_w - float(p_bmax) + 1.0, inp.p_req_w - float(p_bmin) - 1.0], lo, hi)
    grid = np.unique(np.concatenate([grid, edges]))
    n = grid.size
    p_req = np.full(n, float(inp.p_req_w))
    p_batt = p_req - grid
    out = np.empty((13, n))
    reason = np.empty(n, np.int8)
    kp = pt.kernel_params
    K.step_grid(np.full(n, float(inp.soc)), np.full(n, float(inp.t_gen_c)), p_batt, p_req,
                float(inp.dt_s), kp.battery, kp.genset, out, reason)  # fmt: skip
    cols = K.StepOut._fields
    col = {name: out[cols.index(name)] for name in ("cost", "i_batt_a", "t_gen_next_c",
                                                    "p_loss_gen_w")}  # fmt: skip
    return Candidates(grid, p_batt, col["cost"], col["i_batt_a"], reason, col["t_gen_next_c"],
                      col["p_loss_gen_w"])  # fmt: skip


@lru_cache(maxsize=16)
def _base_grid(lo: float, hi: float, step_w: float) -> np.ndarray:
    g = np.append(np.arange(lo, hi, step_w), hi)
    g.setflags(write=False)
    return g


def nearest_feasible(pt: Powertrain, inp: PolicyInput, p_gen_w: float, step_w=1000.0) -> float:
    """The feasible genset command nearest to ``p_gen_w`` (ties: the lower one)."""
    c = candidates(pt, inp, step_w)
    # the wish itself is a candidate too, so that a feasible wish is kept exactly
    wish = float(np.clip(p_gen_w, pt.p_gen_min_w, pt.p_gen_max_w))
    r = pt.step_scalar(inp.soc, inp.t_gen_c, inp.p_req_w - wish, inp.p_req_w, inp.dt_s)
    if r.reason == 0:
        return wish
    ok = c.feasible
    if not ok.any():
        return fallback_command(pt, inp, c)
    p = c.p_gen_w[ok]
    return float(p[np.argmin(np.abs(p - wish))])


def fallback_command(pt: Powertrain, inp: PolicyInput, c: Candidates) -> float:
    """The command when no genset power is feasible at this state: P_gen,min when the
    demand is a regeneration the battery cannot take (the environment's brakes then absorb
    the surplus), P_gen,max otherwise; the environment applies the least-violating point.

    Raises:
        PolicyError: if ``c`` has a feasible command (the fallback is not needed).
    """
    if c.feasible.any():
        raise PolicyError("fallback_command called with feasible candidates")
    return pt.p_gen_min_w if inp.p_req_w <= pt.p_gen_min_w else pt.p_gen_max_w


def genset_best_point(pt: Powertrain) -> tuple[float, float]:
    """The genset's most efficient point for ``pt.objective`` along its operating line.

    Returns ``(p_gen_w, cost_per_j)``: the electrical power with the least running cost
    per electrical joule at T0, and that ratio (kg/J for fuel, J/J for the exergy terms),
    the same equivalence as the charge-sustaining correction
    (:class:`exms_gym.soc_correction.SocCorrection`).
    """
    from exms_gym.soc_correction import SocCorrection

    corr = SocCorrection.from_powertrain(pt)
    return corr.p_gen_best_w, corr.cost_per_joule
