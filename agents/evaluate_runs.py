"""The runs of an evaluation, one policy on one mission and objective each, and their files.

:func:`execute_run` does one run, in this process or as a Ray task
(:func:`agents.evaluate.evaluate` with ``workers`` or ``address``): ``dp`` is the DP optimum
replayed in the environment (:func:`dp_reference`, cached), any other policy
(:func:`make_policy`) one episode of ``ExergyHEV-v0``
(:func:`agents.policies.rollout.simulate`). It returns a
:class:`RunResult`: the trajectory and its SOC-corrected objective, or why the run could
not be made.

Each finished run is written at once to ``OUT/runs/<key>.npz`` (:func:`save_run`): the
trajectory's arrays and a JSON record. A rerun of the same evaluation reads them back
(:func:`load_run`) instead of running them again, so an interrupted evaluation loses at
most the runs that were under way.
"""

from __future__ import annotations

import json
import os
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.policies.interface import Policy, PolicyError
from agents.policies.rollout import Trajectory, make_env, replay, simulate
from exms_gym.cache import CacheDamaged, atomic_write, load_or_none
from exms_gym.digest import digest

__all__ = ["BUILTIN_POLICIES", "DPReference", "PlannedRun", "RunResult", "dp_reference",
           "execute_run", "fatal_policy", "limit_threads", "load_run", "make_policy",
           "powertrain_for", "save_run"]  # fmt: skip

#: the policies known by name (``dp``: the DP optimum, the reference of every gap)
BUILTIN_POLICIES = ("dp", "thermostat", "power_follower", "ecms", "aecms", "ppo", "sac",
                    "rl_prior", "mpc", "mpc_dp")  # fmt: skip
#: the array fields of a :class:`Trajectory`, as a run file keeps them
ARRAYS = ("t_s", "p_req_w", "p_gen_w", "p_batt_w", "p_brake_w", "soc", "t_gen_c", "cost",
          "fuel_kg_s", "x_dest_genset_w", "x_heat_genset_w", "action")  # fmt: skip


@dataclass(frozen=True)
class PlannedRun:
    """One policy on one mission and objective: ``mission`` as given (a shipped name or a
    file), ``name`` the mission's own name, ``key`` the name of its run file."""

    mission: str
    name: str
    objective: str
    policy: str

    @property
    def key(self) -> str:
        return digest({"mission": self.name, "objective": self.objective, "policy": self.policy},
                      length=20)  # fmt: skip


@dataclass
class RunResult:
    """What one run gave: ``status`` ``ok`` (``trajectory``, ``corrected``: the
    SOC-corrected objective in SI, ``online``, ``tuned``), ``failed`` (a policy that could
    not run; ``fatal`` when the evaluation must stop) or ``dp_failed`` (no DP reference);
    ``ran_on``: the host and process that ran it."""

    status: str
    trajectory: Trajectory | None = None
    corrected: float = float("nan")
    online: bool = True
    tuned: dict[str, Any] = field(default_factory=dict)
    error: str = ""
    fatal: bool = False
    ran_on: dict[str, Any] = field(default_factory=dict)  # hostname, pid, Ray node


def _cache_dir() -> Path:
    from exms_gym.maps import cache_dir

    return cache_dir() / "dp"


@dataclass(frozen=True)
class DPReference:
    """The DP optimum replayed in the environment."""

    trajectory: Trajectory
    soc_corrected: float  # objective, SI, SOC-corrected
    solve_time_s: float
    grid: str
    cached: bool


def dp_reference(pt, mission: str, grid: str = "reference", cache: bool = True) -> DPReference:
    """Solve (or load from the cache) the DP of ``pt.objective`` on ``mission``.

    The vehicle is the powertrain's (``pt.cfg``). The cache (``$EXMS_CACHE_DIR/dp``,
    default ``~/.cache/exms/dp``) keys the optimal P_batt sequence by the demand, the
    objective, the cost representation, the grid file's content, the vehicle config's
    digest and the DP solver's source (a changed solver solves again).
    """
    from dp_benchmark.grid import load_grid
    from dp_benchmark.problem import PowertrainStageModel
    from dp_benchmark.solver import solve
    from dp_benchmark.source import source_digest
    from exms_gym.env_missions import load_demand
    from exms_gym.soc_correction import SocCorrection

    env = make_env(pt, mission)
    p_req = load_demand(mission, pt.cfg, None)[1]
    g = load_grid(grid)
    key = digest(pt.objective, pt.costs, pt.cfg.digest(), repr(g), source_digest(),
                 np.asarray(p_req), length=20)  # fmt: skip
    file = _cache_dir() / f"{key}.npz"
    hit = (
        load_or_none(file, lambda f: _load_reference(f, key, p_req.size), "DP reference cache")
        if cache
        else None
    )  # a damaged file is a miss (one warning line), solved again and replaced
    cached = hit is not None
    if hit is not None:
        p_batt, solve_s = hit
    else:
        t0 = time.perf_counter()
        sol = solve(PowertrainStageModel(pt, p_req), g, store_policy=False)
        solve_s = time.perf_counter() - t0
        p_batt = np.asarray(sol.p_batt_w, float)
        if cache:
            atomic_write(file, lambda f: np.savez(f, p_batt_w=p_batt, solve_time_s=solve_s,
                                                 key=np.array(key)))  # fmt: skip
    tr = replay(env, p_batt, name="dp")
    tr.wall_time_s = solve_s
    corr = SocCorrection.from_powertrain(pt)
    j = float(corr.corrected(tr.objective_value, tr.soc_final, tr.soc[0]))
    return DPReference(tr, j, solve_s, str(grid), cached)


def _load_reference(file: Path, key: str, n_stages: int) -> tuple[np.ndarray, float]:
    """The P_batt sequence and solve time of a DP reference file, checked against its key
    and the mission's length."""
    with np.load(file, allow_pickle=False) as z:
        if str(z["key"]) != key:
            raise CacheDamaged(f"the file holds the entry {str(z['key'])!r}, not {key!r}")
        p_batt, solve_s = z["p_batt_w"], float(z["solve_time_s"])
    if p_batt.shape != (n_stages,) or not np.isfinite(p_batt).all():
        raise CacheDamaged(f"P_batt of shape {p_batt.shape} (or not finite), not ({n_stages},)")
    return p_batt, solve_s


def make_policy(name: str, pt, mission: str, tuned: dict[str, Any] | None = None) -> Policy:
    """A policy by name (see :data:`BUILTIN_POLICIES`, except ``dp``) or a model file.

    ``ecms`` is tuned on ``mission`` by bisection (its factor goes into ``tuned``; it knows
    the mission's future, so its runs are not online results);
    ``ppo``/``sac`` load the shipped model of ``pt.objective``; ``rl_prior`` is the shipped
    PPO model's action map with the agent's action held at 0; ``mpc`` previews the
    mission's demand, ``mpc_dp`` also solves its offline DP for the terminal cost (not an
    online result: its rows are named ``mpc_dp (offline DP terminal)``).
    """
    from agents.policies.ecms import ECMS, AdaptiveECMS, tune_ecms
    from agents.policies.rl import RLPolicy, shipped_policy_dir
    from agents.policies.rule_based import PowerFollower, Thermostat
    from agents.policies.user import is_user_policy, load_user_policy

    if name == "thermostat":
        return Thermostat(pt)
    if name == "power_follower":
        return PowerFollower(pt)
    if name == "ecms":
        t = tune_ecms(pt, mission)
        if tuned is not None:
            tuned["s"], tuned["within_tolerance"] = t.s, t.within_tolerance
        return ECMS(pt, t.s, tuned_on=mission)
    if name == "aecms":
        return AdaptiveECMS(pt)
    if name.partition(":")[0] in ("mpc", "mpc_dp"):  # settings may follow, mpc:noise=0.2
        from agents.policies.mpc import make_mpc

        return make_mpc(name, mission, pt.objective, pt=pt)
    if name in ("ppo", "sac"):
        folder = shipped_policy_dir(name, pt.objective)
        if not (folder / "model.zip").is_file():
            raise PolicyError(f"no shipped {name.upper()} model for {pt.objective} ({folder})")
        return RLPolicy(folder).bind(pt)
    if name == "rl_prior":  # the map alone: its meta.json, not the model
        from agents.policies.action_maps import MapPolicy, from_meta

        meta_file = shipped_policy_dir("ppo", pt.objective) / "meta.json"
        amap = from_meta(json.loads(meta_file.read_text())) if meta_file.is_file() else None
        if amap is None:
            raise PolicyError(f"the shipped PPO model for {pt.objective} acts without a map")
        return MapPolicy(pt, amap)
    if is_user_policy(name):
        return load_user_policy(name, pt)
    if name.endswith(".zip") or Path(name).is_dir():
        pol = RLPolicy(name).bind(pt)
        pol.name = Path(name).stem if name.endswith(".zip") else Path(name).name
        return pol
    raise PolicyError(f"unknown policy {name!r}; expected one of {BUILTIN_POLICIES}, FILE.zip "
                      "or FILE.py:NAME")  # fmt: skip


_POWERTRAINS: dict[tuple, Any] = {}


def powertrain_for(cfg, objective: str, costs: str):
    """One powertrain per (vehicle, objective, costs) in a worker, reused by its runs."""
    from exms_gym.powertrain import Powertrain

    key = (cfg.digest(), objective, costs)
    if key not in _POWERTRAINS:
        if len(_POWERTRAINS) >= 8:
            _POWERTRAINS.pop(next(iter(_POWERTRAINS)))
        _POWERTRAINS[key] = Powertrain(cfg, objective=objective, costs=costs)
    return _POWERTRAINS[key]


def fatal_policy(policy: str) -> bool:
    """Whether a policy that cannot run stops the evaluation (a model or file the user
    named, the shipped RL models) rather than being noted as failed."""
    from agents.policies.user import is_user_policy

    return policy in ("ppo", "sac") or Path(policy).suffix == ".zip" or is_user_policy(policy)


def limit_threads(threads: int) -> None:
    """Keep numba's parallel regions in this process (a Ray worker's) to ``threads``
    threads, the CPUs its task asked for (at most ``NUMBA_NUM_THREADS``)."""
    import numba

    most = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
    numba.set_num_threads(max(1, min(int(threads), most)))


def _set_threads(threads: int | None) -> None:
    """Keep a run to ``threads`` cores (a Ray task to the one CPU it asked for): numba's
    threads and torch's."""
    if not threads:
        return
    import torch

    limit_threads(threads)
    torch.set_num_threads(int(threads))


def execute_run(run: PlannedRun, cfg: Any, grid: str, threads: int | None = None,
                powertrains: dict[str, Any] | None = None, *, costs: str = "poly",
                catch: bool = True) -> RunResult:  # fmt: skip
    """Run ``run`` on the vehicle ``cfg`` with the running costs ``costs`` (the DP
    reference on ``grid`` for ``dp``).

    ``powertrains`` holds the caller's powertrains by objective (one is added where
    missing); without it, the process's own (a Ray worker's) are used.
    With ``catch``, a policy that cannot run (:class:`PolicyError`) and a DP that finds
    the problem infeasible (``ValueError``) are returned as such; anything else raises."""
    res = _execute(run, cfg, grid, threads, powertrains, costs, catch)
    res.ran_on = {"hostname": socket.gethostname(), "pid": os.getpid(), "node_id": _node_id()}
    return res


def _node_id() -> str:
    """The Ray node this process runs on ('' outside Ray)."""
    import sys

    ray = sys.modules.get("ray")  # a Ray worker has it imported; no import here otherwise
    if ray is None or not ray.is_initialized():
        return ""
    return str(ray.get_runtime_context().get_node_id())


def _execute(run: PlannedRun, cfg: Any, grid: str, threads: int | None,
             powertrains: dict[str, Any] | None, costs: str, catch: bool) -> RunResult:  # fmt: skip
    from exms_gym.powertrain import Powertrain
    from exms_gym.soc_correction import SocCorrection

    _set_threads(threads)
    if powertrains is None:
        pt = powertrain_for(cfg, run.objective, costs)
    else:
        if run.objective not in powertrains:
            powertrains[run.objective] = Powertrain(cfg, objective=run.objective, costs=costs)
        pt = powertrains[run.objective]
    if run.policy == "dp":
        try:
            ref = dp_reference(pt, run.mission, grid)
        except ValueError as err:  # the DP's InfeasibleProblemError among them
            if not catch:
                raise
            return RunResult("dp_failed", error=str(err))
        ref.trajectory.mission = run.name
        return RunResult("ok", ref.trajectory, ref.soc_corrected, online=False)
    tuned: dict[str, Any] = {}
    t0 = time.perf_counter()
    try:
        pol = make_policy(run.policy, pt, run.mission, tuned)
        setup = time.perf_counter() - t0
        tr = simulate(pol, make_env(pt, run.mission))
    except PolicyError as err:
        if not catch:
            raise
        return RunResult("failed", error=str(err), fatal=fatal_policy(run.policy))
    tr.wall_time_s += setup
    tr.mission = run.name
    corr = SocCorrection.from_powertrain(pt)
    j = float(corr.corrected(tr.objective_value, tr.soc_final, tr.soc[0]))
    online = pol.describe().get("online", True) is not False
    return RunResult("ok", tr, j, online=online, tuned=tuned)


def save_run(file: Path, run: PlannedRun, res: RunResult) -> None:
    """Write a finished run to ``file`` atomically: its trajectory's arrays and a record."""
    tr = res.trajectory
    record: dict[str, Any] = {"key": run.key, "status": res.status, "error": res.error,
                              "fatal": res.fatal, "corrected": res.corrected,
                              "online": res.online, "tuned": res.tuned,
                              "ran_on": res.ran_on}  # fmt: skip
    arrays: dict[str, Any] = {}
    if tr is not None:
        record["trajectory"] = {"policy": tr.policy, "objective": tr.objective,
                                "mission": tr.mission, "dt_s": tr.dt_s,
                                "wall_time_s": tr.wall_time_s,
                                "extra": {k: v for k, v in tr.extra.items()
                                          if isinstance(v, int | float)}}  # fmt: skip
        arrays.update({k: np.asarray(getattr(tr, k), float) for k in ARRAYS})
    arrays["record"] = np.array(json.dumps(record))
    atomic_write(file, lambda f: np.savez(f, **arrays))


def load_run(file: Path, run: PlannedRun) -> RunResult:
    """A run written by :func:`save_run`, checked against ``run``.

    Raises:
        CacheDamaged: the file holds another run (a file that cannot be read raises what
            reading it raised).
    """
    with np.load(file, allow_pickle=False) as z:
        record = json.loads(str(z["record"]))
        arrays = {k: z[k] for k in ARRAYS if "trajectory" in record}
    if record.get("key") != run.key:
        raise CacheDamaged(f"the file holds the run {record.get('key')!r}, not {run.key!r}")
    tr = None
    if "trajectory" in record:
        t = record["trajectory"]
        tr = Trajectory(policy=t["policy"], objective=t["objective"], mission=t["mission"],
                        dt_s=float(t["dt_s"]), wall_time_s=float(t["wall_time_s"]),
                        extra=dict(t["extra"]), **arrays)  # fmt: skip
    return RunResult(record["status"], tr, float(record["corrected"]), bool(record["online"]),
                     dict(record["tuned"]), str(record["error"]), bool(record["fatal"]),
                     dict(record["ran_on"]))  # fmt: skip
