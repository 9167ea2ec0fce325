"""The policy interface shared by every online strategy, and a rollout on the powertrain.

A policy maps what it sees at step k to the action of ``ExergyHEV-v0``: a genset power
command ``a`` in [-1, 1], mapped linearly onto [P_gen,min, P_gen,max] (the
environment's documented action map, :func:`p_gen_to_action` and its inverse
:func:`action_to_p_gen`); the battery supplies the rest, P_batt = P_req - P_gen (Eq. 1).

What a policy sees is :class:`PolicyInput`: the environment's observation vector
(``obs``, what a learned policy reads) and the physical state behind it (SOC, T_gen,
present demand P_req, time), which the model-based policies (rule-based, ECMS) read.
Nothing a policy sees looks ahead beyond what the environment's observation holds.

:func:`simulate` runs a policy for one episode of the environment, which is the judge
for every policy alike (the DP's model, action map and nearest-feasible clipping). The
model-based policies pick among the commands that the powertrain reports feasible at the
present state (:func:`candidates`), so the environment's clipping does not engage for
them, except in regeneration at a full battery, where no genset command is feasible: they
then command P_gen,min and the environment's brakes take the surplus.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numba as nb
import numpy as np

from exms_gym.powertrain import Powertrain, _step_elem

__all__ = [
    "Candidates",
    "Policy",
    "PolicyError",
    "PolicyInput",
    "Trajectory",
    "action_to_p_gen",
    "candidates",
    "nearest_feasible",
    "make_env",
    "p_gen_to_action",
    "simulate",
]

METRIC_COLUMNS = ("fuel_kg_s", "x_dest_genset_w", "x_heat_genset_w")


class PolicyError(RuntimeError):
    """A policy cannot act: no feasible command at the present state, or bad input."""


@dataclass(frozen=True)
class PolicyInput:
    """What a policy sees at step ``k`` (SI units).

    Attributes:
        k: step index (0-based) within the mission.
        t_s: time since the start of the mission.
        soc: state of charge at the start of the step.
        t_gen_c: generator temperature at the start of the step.
        p_req_w: electrical bus demand of the step (Eq. 1).
        dt_s: step length.
        obs: the environment's observation vector, where the policy runs in it.
    """

    k: int
    t_s: float
    soc: float
    t_gen_c: float
    p_req_w: float
    dt_s: float = 1.0
    obs: np.ndarray | None = None


class Policy(ABC):
    """An online strategy: ``reset`` at the start of a mission, then ``act`` each step.

    ``act`` returns the environment's action, a float32 array of shape (1,) in [-1, 1].
    """

    name: str = "policy"
    objective: str = "fuel"

    def reset(self, *, seed: int | None = None) -> None:  # noqa: B027 - optional hook
        """Forget everything from a previous mission (stateless policies need nothing)."""

    @abstractmethod
    def act(self, inp: PolicyInput) -> np.ndarray:
        """The action for this step."""

    def describe(self) -> dict[str, Any]:
        """The policy's settings, for reports."""
        return {"name": self.name, "objective": self.objective}


# --- the action map of ExergyHEV-v0 ----------------------------------------------------
def action_to_p_gen(pt: Powertrain, action) -> np.ndarray:
    """Genset power command (W) for an action in [-1, 1]."""
    a = np.asarray(action, dtype=float)
    return pt.p_gen_min_w + 0.5 * (a + 1.0) * (pt.p_gen_max_w - pt.p_gen_min_w)


def p_gen_to_action(pt: Powertrain, p_gen_w) -> np.ndarray:
    """The action in [-1, 1] that commands ``p_gen_w``, float32 of shape (1,).

    Raises:
        PolicyError: if the command lies outside [P_gen,min, P_gen,max] (beyond 1 mW).
    """
    p = float(np.asarray(p_gen_w, dtype=float).reshape(-1)[0])
    if not np.isfinite(p):
        raise PolicyError(f"genset command must be finite; got {p}")
    lo, hi = pt.p_gen_min_w, pt.p_gen_max_w
    if p < lo - 1e-3 or p > hi + 1e-3:
        raise PolicyError(f"genset command {p:.1f} W outside [{lo:.1f}, {hi:.1f}] W")
    a = 2.0 * (p - lo) / (hi - lo) - 1.0
    return np.array([min(max(a, -1.0), 1.0)], dtype=np.float32)


# --- candidate commands at one state ---------------------------------------------------
@dataclass(frozen=True)
class Candidates:
    """Genset power commands at one state and what the powertrain makes of them."""

    p_gen_w: np.ndarray
    p_batt_w: np.ndarray
    cost: np.ndarray  # running cost of the objective (kg/s or W)
    i_batt_a: np.ndarray
    reason: np.ndarray  # int8 Reason codes, 0 where feasible

    @property
    def feasible(self) -> np.ndarray:
        return self.reason == 0


@nb.njit(cache=True)
def _eval_commands(soc, t_c, p_gen, p_req, dt, bp, ocv_tab, r0_tab, gp, tp, tables, coeffs,
                   use_poly, cost_row, cost, i_batt, reason):  # fmt: skip
    for n in range(p_gen.size):
        r = _step_elem(soc, t_c, p_req - p_gen[n], p_req, dt, bp, ocv_tab, r0_tab, gp, tp,
                       tables, coeffs, use_poly, cost_row)  # fmt: skip
        cost[n] = r[4]
        i_batt[n] = r[11]
        reason[n] = r[13]


def candidates(pt: Powertrain, inp: PolicyInput, step_w: float = 1000.0) -> Candidates:
    """Every ``step_w`` of P_gen over [P_gen,min, P_gen,max], plus the commands at the
    battery's power limits, evaluated at the present state in one compiled pass over the
    powertrain's own element function (:func:`exms_gym.powertrain._step_elem`)."""
    if not step_w > 0.0:
        raise PolicyError(f"candidate step must be positive; got {step_w} W")
    lo, hi = pt.p_gen_min_w, pt.p_gen_max_w
    grid = _base_grid(lo, hi, step_w)
    p_bmin, p_bmax = pt.battery_power_limits_w(inp.soc)
    # 1 W inside the current limits, so that the float32 action still lands inside them
    edges = [inp.p_req_w - float(p_bmax) + 1.0, inp.p_req_w - float(p_bmin) - 1.0]
    edges = np.clip(edges, lo, hi)
    grid = np.unique(np.concatenate([grid, edges]))
    cost = np.empty(grid.size)
    i_batt = np.empty(grid.size)
    reason = np.empty(grid.size, np.int8)
    _eval_commands(
        float(inp.soc), float(inp.t_gen_c), grid, float(inp.p_req_w), float(inp.dt_s),
        pt._bp, pt.ocv_table_v, pt.r0_table_ohm, pt._gp, pt._tp, pt._tables, pt._coeffs,
        pt._use_poly, pt._cost_row, cost, i_batt, reason,
    )  # fmt: skip
    return Candidates(grid, inp.p_req_w - grid, cost, i_batt, reason)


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
    if r[-1] == 0:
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


# --- rollout ---------------------------------------------------------------------------
@dataclass
class Trajectory:
    """A policy's run over a mission: states have N + 1 entries, the rest N (SI units)."""

    policy: str
    objective: str
    mission: str
    t_s: np.ndarray
    p_req_w: np.ndarray
    p_gen_w: np.ndarray
    p_batt_w: np.ndarray
    p_brake_w: np.ndarray
    soc: np.ndarray
    t_gen_c: np.ndarray
    cost: np.ndarray
    fuel_kg_s: np.ndarray
    x_dest_genset_w: np.ndarray
    x_heat_genset_w: np.ndarray
    action: np.ndarray
    dt_s: float = 1.0
    wall_time_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def soc_final(self) -> float:
        return float(self.soc[-1])

    @property
    def fuel_kg(self) -> float:
        return float(np.sum(self.fuel_kg_s) * self.dt_s)

    @property
    def exergy_destruction_mj(self) -> float:
        return float(np.sum(self.x_dest_genset_w) * self.dt_s / 1e6)

    @property
    def heat_exergy_mj(self) -> float:
        return float(np.sum(self.x_heat_genset_w) * self.dt_s / 1e6)

    @property
    def objective_value(self) -> float:
        """The objective's integral in SI (kg for fuel, J for the exergy terms)."""
        return float(np.sum(self.cost) * self.dt_s)


def simulate(policy: Policy, env, *, seed: int | None = None) -> Trajectory:
    """Run ``policy`` for one episode (one mission) of an ``ExergyHEV-v0`` environment.

    The environment is the judge: its model, its action map and its nearest-feasible
    clipping (reported per step in ``info``) apply to every policy alike.

    Raises:
        PolicyError: if the policy returns an action outside [-1, 1] or not finite.
    """
    import time

    u = env.unwrapped
    obs, info = env.reset(seed=seed)
    policy.reset(seed=seed)
    n = int(u.core.mission_steps[0]) if len(u.core.mission_names) == 1 else None
    soc, tg = [info["soc"]], [info["t_gen_c"]]
    keys = ("p_req_w", "p_gen_w", "p_batt_w", "p_brake_w", "cost", "fuel_kg_s",
            "x_dest_genset_w", "x_heat_genset_w", "p_batt_clip_w", "sustainable")  # fmt: skip
    rows: list[list[float]] = []
    acts: list[float] = []
    ret = 0.0
    mission = info.get("mission", "")
    k = 0
    t_start = time.perf_counter()
    while True:
        inp = PolicyInput(k, float(k), soc[-1], tg[-1], u.p_req_w, 1.0, obs)
        a = np.asarray(policy.act(inp), dtype=np.float32).reshape(-1)
        if a.size != 1 or not np.isfinite(a[0]) or abs(float(a[0])) > 1.0 + 1e-6:
            raise PolicyError(f"{policy.name}: action {a} at step {k} is outside [-1, 1]")
        obs, reward, terminated, truncated, info = env.step(a)
        ret += reward
        acts.append(float(a[0]))
        rows.append([info[key] for key in keys])
        soc.append(info["soc"])
        tg.append(info["t_gen_c"])
        k += 1
        if terminated or truncated:
            break
    wall = time.perf_counter() - t_start
    if n is not None and k != n:
        raise PolicyError(f"episode ended after {k} of {n} steps (time limit too short?)")
    r = np.asarray(rows, float)
    col = {key: r[:, i] for i, key in enumerate(keys)}
    return Trajectory(
        policy=policy.name,
        objective=u.pt.objective,
        mission=mission,
        t_s=np.arange(k, dtype=float),
        p_req_w=col["p_req_w"],
        p_gen_w=col["p_gen_w"],
        p_batt_w=col["p_batt_w"],
        p_brake_w=col["p_brake_w"],
        soc=np.asarray(soc),
        t_gen_c=np.asarray(tg),
        cost=col["cost"],
        fuel_kg_s=col["fuel_kg_s"],
        x_dest_genset_w=col["x_dest_genset_w"],
        x_heat_genset_w=col["x_heat_genset_w"],
        action=np.asarray(acts),
        wall_time_s=wall,
        extra={
            "return": ret,
            "clipped_steps": int(np.count_nonzero(np.abs(col["p_batt_clip_w"]) > 1.0)),
            "unsustainable_steps": int(np.count_nonzero(col["sustainable"] < 0.5)),
        },
    )


def make_env(pt: Powertrain, mission: str, **kwargs):
    """A single ``ExergyHEVEnv`` on ``mission`` sharing the powertrain ``pt``.

    The time limit is the mission's own length (not the registered default)."""
    import gymnasium as gym

    import exms_gym  # noqa: F401 - registers the environment

    env = gym.make(
        "ExergyHEV-v0",
        objective=pt.objective,
        costs=pt.costs,
        missions=mission,
        powertrain=pt,
        max_episode_steps=10**9,
        **kwargs,
    )
    return env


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
