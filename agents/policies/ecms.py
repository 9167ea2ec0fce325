"""Equivalent Consumption Minimization Strategy (ECMS) and its adaptive variant (A-ECMS).

At each step, over the candidate genset commands (every ``step_w`` across
[P_gen,min, P_gen,max], evaluated in one compiled pass over the powertrain's element
function at the present state, :func:`~agents.policies.candidates.candidates`), ECMS commands
the feasible one that minimizes the equivalent cost

    J(P_gen) = c(P_gen, T_gen) + s · u · OCV(SOC) · I_batt(P_batt),   P_batt = P_req - P_gen

where c is the objective's running cost (kg/s or W), OCV·I_batt the battery's
electrochemical power (W, positive when discharging, so that the penalty is proportional
to the SOC drop of the step, Eq. 17), ``u`` the genset's least running cost per
electrical joule along the objective's operating line at T0
(the charge-sustaining correction's κ, :mod:`exms_gym.soc_correction`; kg/J for fuel,
J/J for exergy), and
``s`` the dimensionless equivalence factor: s = 1 prices battery energy at the genset's
best rate. This is Pontryagin's minimum principle with a constant co-state
(Paganelli et al. 2002; Serrao, Onori, Rizzoni 2011). Ties go to the lowest P_gen.

:func:`tune_ecms` finds, per mission, the factor that ends the mission charge-sustaining
by bisection: the final SOC is non-decreasing in s (a larger s makes the battery dearer,
so the genset charges more).

A-ECMS adapts the factor online from the SOC error with a PI law
(Onori, Serrao, Rizzoni 2016, Ch. 6):

    s(t) = s0 + Kp (SOC0 - SOC(t)) + Ki ∫ (SOC0 - SOC) dt

with s0, Kp, Ki per objective from ``configs/agents/aecms.yaml``, tuned once and run
unchanged on every mission.

Parameter | Unit | Default | Source
--- | --- | --- | ---
``s`` (ECMS) | - | 1.0 | found per mission by :func:`tune_ecms`
``step_w`` | W | 1000 | candidate spacing (the issue: 1 kW steps)
``s0``, ``kp``, ``ki_per_s`` (A-ECMS) | -, -, 1/s | per objective | ``configs/agents/aecms.yaml``
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.policies.candidates import (
    candidates,
    command_action,
    fallback_command,
    genset_best_point,
)
from agents.policies.interface import Policy, PolicyError, PolicyInput
from agents.policies.rollout import Trajectory, make_env, simulate
from exms_gym.config import config_path
from exms_gym.powertrain import Powertrain

__all__ = ["ECMS", "AdaptiveECMS", "EcmsTuning", "load_aecms_params", "tune_ecms"]

AECMS_CONFIG = config_path("agents", "aecms.yaml")


class ECMS(Policy):
    """ECMS with a constant equivalence factor ``s`` (dimensionless, see the module)."""

    name = "ecms"

    def __init__(self, pt: Powertrain, s: float = 1.0, step_w: float = 1000.0):
        if not np.isfinite(s):
            raise PolicyError(f"equivalence factor must be finite; got {s}")
        self.pt, self.objective = pt, pt.objective
        self.s = float(s)
        self.step_w = float(step_w)
        self.unit = genset_best_point(pt)[1]  # objective unit per electrochemical J

    def factor(self, inp: PolicyInput) -> float:
        return self.s

    def choose(self, inp: PolicyInput, s: float) -> float:
        """The genset command (W) minimizing the equivalent cost with factor ``s``."""
        c = candidates(self.pt, inp, self.step_w)
        ok = c.feasible
        if not ok.any():
            return fallback_command(self.pt, inp, c)
        ocv = np.interp(inp.soc, self.pt.soc_table, self.pt.ocv_table_v)
        j = c.cost + s * self.unit * ocv * c.i_batt_a
        j = np.where(ok, j, np.inf)
        return float(c.p_gen_w[int(np.argmin(j))])

    def act(self, inp: PolicyInput) -> np.ndarray:
        return command_action(self.pt, self.choose(inp, self.factor(inp)))

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "s": self.s, "step_w": self.step_w, "unit": self.unit}


class AdaptiveECMS(ECMS):
    """A-ECMS: the factor follows a PI law on the SOC error (see the module)."""

    name = "aecms"

    def __init__(
        self,
        pt: Powertrain,
        s0: float | None = None,
        kp: float | None = None,
        ki_per_s: float | None = None,
        step_w: float = 1000.0,
        soc_target: float | None = None,
    ):
        if s0 is None or kp is None or ki_per_s is None:
            p = load_aecms_params(pt.objective)
            s0 = p["s0"] if s0 is None else s0
            kp = p["kp"] if kp is None else kp
            ki_per_s = p["ki_per_s"] if ki_per_s is None else ki_per_s
        super().__init__(pt, s=s0, step_w=step_w)
        self.kp, self.ki = float(kp), float(ki_per_s)
        self.soc_target = pt.soc_initial if soc_target is None else float(soc_target)
        self.integral = 0.0

    def reset(self, *, seed: int | None = None) -> None:
        self.integral = 0.0

    def factor(self, inp: PolicyInput) -> float:
        err = self.soc_target - inp.soc
        s = self.s + self.kp * err + self.ki * self.integral
        self.integral += err * inp.dt_s
        return s

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "s0": self.s, "kp": self.kp, "ki_per_s": self.ki}


def load_aecms_params(objective: str, path: str | Path | None = None) -> dict[str, float]:
    """The tuned A-ECMS parameters ``s0, kp, ki_per_s`` of one objective.

    A weighted objective without its own entry starts from its terms' parameters averaged
    with its weights (an untuned starting point: the PI term corrects the factor online).
    """
    from exms_gym.objectives import check_objective, is_named, objective_weights

    file = Path(path) if path else AECMS_CONFIG
    data = yaml.safe_load(file.read_text())
    name = check_objective(objective)
    if not is_named(name) and name not in (data or {}).get("objectives", {}):
        w = objective_weights(name)
        parts = {t: load_aecms_params(t, path) for t in w}
        total = sum(w.values())
        return {k: sum(w[t] * parts[t][k] for t in w) / total for k in ("s0", "kp", "ki_per_s")}
    try:
        entry = data["objectives"][objective]
        return {k: float(entry[k]["value"]) for k in ("s0", "kp", "ki_per_s")}
    except (KeyError, TypeError) as err:
        raise PolicyError(f"{file}: no A-ECMS parameters for objective {objective!r}") from err


@dataclass(frozen=True)
class EcmsTuning:
    """The result of :func:`tune_ecms`."""

    s: float
    trajectory: Trajectory
    history: list[tuple[float, float]]  # (s, final SOC) of every run
    within_tolerance: bool


def tune_ecms(
    pt: Powertrain,
    mission: str,
    *,
    s_lo: float = 0.5,
    s_hi: float = 2.0,
    tol: float | None = None,
    max_iter: int = 30,
    step_w: float = 1000.0,
) -> EcmsTuning:
    """The equivalence factor that ends the mission at SOC0 within ``tol``, by bisection.

    The bracket [s_lo, s_hi] is widened (at most 6 times, by a factor of 2) until it
    holds the target; bisection then stops when |SOC_f - SOC0| <= tol/2 (default: half
    the vehicle's charge-sustaining tolerance) or after ``max_iter`` runs, returning the
    run closest to SOC0.

    Raises:
        PolicyError: if no factor within the widened bracket reaches SOC0.
    """
    target = pt.soc_initial
    tol = pt.soc_final_tolerance if tol is None else float(tol)
    history: list[tuple[float, float]] = []
    runs: dict[float, Trajectory] = {}

    env = make_env(pt, mission)

    def run(s: float) -> float:
        tr = simulate(ECMS(pt, s, step_w), env)
        runs[s] = tr
        history.append((s, tr.soc_final))
        return tr.soc_final - target

    f_lo, f_hi = run(s_lo), run(s_hi)
    for _ in range(6):
        if f_lo <= 0.0:
            break
        s_lo /= 2.0
        f_lo = run(s_lo)
    for _ in range(6):
        if f_hi >= 0.0:
            break
        s_hi *= 2.0
        f_hi = run(s_hi)
    if f_lo > 0.0 or f_hi < 0.0:
        raise PolicyError(
            f"ECMS cannot end at SOC0 = {target} on {mission}: final SOC "
            f"{f_lo + target:.4f} at s = {s_lo:g} and {f_hi + target:.4f} at s = {s_hi:g}"
        )
    for _ in range(max_iter):
        best = min(history, key=lambda h: abs(h[1] - target))
        if abs(best[1] - target) <= 0.5 * tol or s_hi - s_lo <= 1e-6 * s_hi:
            break
        mid = 0.5 * (s_lo + s_hi)
        f = run(mid)
        if f < 0.0:
            s_lo = mid
        else:
            s_hi = mid
    s_best, soc_best = min(history, key=lambda h: abs(h[1] - target))
    return EcmsTuning(s_best, runs[s_best], history, abs(soc_best - target) <= tol)
