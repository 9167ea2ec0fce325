"""One episode of ``ExergyHEV-v0`` recorded as a :class:`Trajectory`: a policy's, or a
replayed P_batt sequence's (the DP's optimum).

The environment is the judge: its model, its action map and its nearest-feasible
clipping (reported per step in ``info``) apply to every policy alike, and a replayed
sequence goes through the same kernel (:func:`exms_gym.actions.replay_p_batt`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.policies.interface import Policy, PolicyError, PolicyInput
from exms_gym.actions import replay_p_batt
from exms_gym.powertrain import Powertrain

__all__ = ["METRIC_COLUMNS", "Trajectory", "checked_action", "make_env", "replay", "simulate"]

METRIC_COLUMNS = ("fuel_kg_s", "x_dest_genset_w", "x_heat_genset_w")
_KEYS = ("p_req_w", "p_gen_w", "p_batt_w", "p_brake_w", "cost", "fuel_kg_s",
         "x_dest_genset_w", "x_heat_genset_w", "p_batt_clip_w", "sustainable")  # fmt: skip


@dataclass
class Trajectory:
    """A run over a mission: states have N + 1 entries, the rest N (SI units)."""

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


def _record(name: str, objective: str, start: dict[str, Any], infos: list[dict[str, Any]],
            actions: np.ndarray, ret: float, wall_s: float) -> Trajectory:  # fmt: skip
    r = np.asarray([[info[key] for key in _KEYS] for info in infos], float).reshape(-1, len(_KEYS))
    col = {key: r[:, i] for i, key in enumerate(_KEYS)}
    k = len(infos)
    return Trajectory(
        policy=name,
        objective=objective,
        mission=start.get("mission", ""),
        t_s=np.arange(k, dtype=float),
        p_req_w=col["p_req_w"],
        p_gen_w=col["p_gen_w"],
        p_batt_w=col["p_batt_w"],
        p_brake_w=col["p_brake_w"],
        soc=np.asarray([start["soc"]] + [i["soc"] for i in infos]),
        t_gen_c=np.asarray([start["t_gen_c"]] + [i["t_gen_c"] for i in infos]),
        cost=col["cost"],
        fuel_kg_s=col["fuel_kg_s"],
        x_dest_genset_w=col["x_dest_genset_w"],
        x_heat_genset_w=col["x_heat_genset_w"],
        action=np.asarray(actions, float),
        wall_time_s=wall_s,
        extra={
            "return": ret,
            "clipped_steps": int(np.count_nonzero(np.abs(col["p_batt_clip_w"]) > 1.0)),
            "unsustainable_steps": int(np.count_nonzero(col["sustainable"] < 0.5)),
        },
    )


def checked_action(raw: Any, name: str, k: int) -> np.ndarray:
    """A policy's action at step ``k`` as the environment takes it, float32 of shape (1,).

    Raises:
        PolicyError: naming the policy, the step and what it returned, for anything but
            one finite number in [-1, 1] (``None``, text, several numbers, NaN, 1.5).
    """
    if raw is None:
        raise PolicyError(f"{name}: returned None at step {k}; an action is one number in [-1, 1]")
    try:
        a = np.asarray(raw, dtype=np.float32).reshape(-1)
    except (TypeError, ValueError):
        raise PolicyError(
            f"{name}: action {raw!r} at step {k} is not a number; an action is one number "
            "in [-1, 1]"
        ) from None
    if a.size != 1:
        raise PolicyError(
            f"{name}: action of {a.size} values at step {k}; an action is one number in [-1, 1]"
        )
    if not np.isfinite(a[0]) or abs(float(a[0])) > 1.0 + 1e-6:
        raise PolicyError(f"{name}: action {a} at step {k} is outside [-1, 1]")
    return a


def simulate(policy: Policy, env, *, seed: int | None = None) -> Trajectory:
    """Run ``policy`` for one episode (one mission) of an ``ExergyHEV-v0`` environment.

    Raises:
        PolicyError: if the policy returns an action outside [-1, 1] or not finite, or the
            episode is cut short of the mission.
    """
    u = env.unwrapped
    obs, start = env.reset(seed=seed)
    policy.reset(seed=seed)
    n = int(u.core.mission_steps[0]) if len(u.core.mission_names) == 1 else None
    soc, tg = start["soc"], start["t_gen_c"]
    infos: list[dict[str, Any]] = []
    acts: list[float] = []
    ret = 0.0
    k = 0
    act_s = 0.0  # the policy's own time, deciding
    t_start = time.perf_counter()
    while True:
        inp = PolicyInput(k, float(k), soc, tg, u.p_req_w, 1.0, obs)
        t_act = time.perf_counter()
        a = checked_action(policy.act(inp), policy.name, k)
        act_s += time.perf_counter() - t_act
        obs, reward, terminated, truncated, info = env.step(a)
        ret += reward
        acts.append(float(a[0]))
        infos.append(info)
        soc, tg = info["soc"], info["t_gen_c"]
        k += 1
        if terminated or truncated:
            break
    wall = time.perf_counter() - t_start
    if n is not None and k != n:
        raise PolicyError(f"episode ended after {k} of {n} steps (time limit too short?)")
    tr = _record(policy.name, u.pt.objective, start, infos, np.asarray(acts), ret, wall)
    tr.extra["act_time_s"] = act_s
    return tr


def replay(env, p_batt_w: np.ndarray, name: str = "dp", *, seed: int | None = None) -> Trajectory:
    """A P_batt sequence (the DP's) run in the environment, recorded as a trajectory.

    The ``action`` column holds the actions equivalent to the applied battery powers
    (unclipped; beyond [-1, 1] where no genset command gives them)."""
    t0 = time.perf_counter()
    rep = replay_p_batt(env, p_batt_w, seed=seed)
    wall = time.perf_counter() - t0
    amap = env.unwrapped.action_map
    acts = [amap.action_of_p_batt(i["p_batt_w"], i["p_req_w"]) for i in rep.infos]
    return _record(name, env.unwrapped.pt.objective, rep.start_info, rep.infos,
                   np.asarray(acts), rep.total_reward, wall)  # fmt: skip


def make_env(pt: Powertrain, mission: str, **kwargs):
    """A single ``ExergyHEVEnv`` on ``mission`` sharing the powertrain ``pt``.

    The time limit is the mission's own length (not the registered default)."""
    import gymnasium as gym

    import exms_gym  # noqa: F401 - registers the environment

    return gym.make(
        "ExergyHEV-v0",
        objective=pt.objective,
        costs=pt.costs,
        missions=mission,
        powertrain=pt,
        max_episode_steps=10**9,
        **kwargs,
    )
