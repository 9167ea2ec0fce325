"""Evaluate online policies against the DP optimum, mission by mission and objective by objective.

Every policy runs one episode of ``ExergyHEV-v0`` per mission and objective
(:func:`agents.policies.rollout.simulate`); the DP reference is the DP's optimal P_batt
sequence (``dp_benchmark``, the quick grid by default) replayed in the same environment
(:func:`agents.policies.rollout.replay`), so that every number comes from one model.

SOC correction: a run that ends at SOC_f ≠ SOC_0 is charged (or credited) the
electrochemical energy Q_batt ∫_{SOC_f}^{SOC_0} OCV dSOC at the genset's best running cost
per electrical joule along the objective's operating line at T0
(:class:`exms_gym.soc_correction.SocCorrection`, the environment's terminal term, so the
undiscounted return equals minus the corrected cost over the reward scale). The gap is

    gap_to_dp_pct = 100 (J_policy,corrected - J_DP,corrected) / J_DP,corrected

A negative gap means the policy beat the DP *on its grid*: the quick grid's
discretization (ΔSOC 0.1 %, ΔP_batt 1 kW) costs the DP some optimality.

``results.csv`` columns: mission, objective, policy, fuel_kg, exergy_destruction_mj,
heat_exergy_mj, soc_final, objective_value, objective_value_soc_corrected (kg for fuel,
MJ for the exergy objectives), gap_to_dp_pct, wall_time_s, infeasible_steps, and the
vehicle's profile name and configuration digest (``vehicle``, ``vehicle_digest``;
``evaluate(..., vehicle=...)`` picks it, default ``m_atv``). Where the DP finds the
problem infeasible on its grid, its row is left out, the gaps are NaN and ``notes.json``
(and the report, and the returned table's ``attrs["notes"]``) say why.

Every input is checked before any run (:func:`check_inputs`): the policy names (each
known, none twice, a model file that exists), the objectives, the missions (readable,
drivable by the vehicle), the grid and the output folder, which must be empty unless
``overwrite`` (then it is emptied first), so that it never mixes two evaluations.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.inputs import InputError, check_out_dir, checked, checked_vehicle, prepare_out_dir
from agents.policies.interface import Policy, PolicyError
from agents.policies.rollout import Trajectory, make_env, replay, simulate
from exms_gym.cache import CacheDamaged, atomic_write, load_or_none
from exms_gym.digest import digest
from exms_gym.objectives import OBJECTIVES, check_objective, report_unit

__all__ = [
    "BUILTIN_POLICIES",
    "DPReference",
    "RESULT_COLUMNS",
    "check_inputs",
    "dp_reference",
    "evaluate",
    "make_policy",
    "result_row",
]

BUILTIN_POLICIES = ("dp", "thermostat", "power_follower", "ecms", "aecms", "ppo", "sac",
                    "rl_prior", "mpc", "mpc_dp")  # fmt: skip
RESULT_COLUMNS = (
    "mission", "objective", "policy", "online", "fuel_kg", "exergy_destruction_mj", "heat_exergy_mj",
    "soc_final", "soc_deviation", "charge_sustaining", "objective_value",
    "objective_value_soc_corrected", "gap_to_dp_pct", "dp_reference_error_pct",
    "wall_time_s", "ms_per_step", "infeasible_steps", "vehicle", "vehicle_digest",
)  # fmt: skip
# ``online``: whether the run is an online result (False for the DP and for every policy
# whose ``describe()`` says ``online: False``, such as ``mpc_dp`` and ``ecms``). ``soc_deviation``: SOC_f - SOC_0; ``charge_sustaining``: |SOC_f - SOC_0| <= 0.02, what
# every policy must reach on its own (docs/modelling.md §10), not only through the SOC
# correction that the corrected objective and the gap add. ``dp_reference_error_pct``: the
# DP reference grid's own error against the paper grid, where it was measured
# (agents.convergence); a gap within it is within the reference's resolution.
# ``ms_per_step``: the policy's own time per step, deciding (the DP: its solve time per
# stage, offline). ``infeasible_steps``: steps at which no command met every constraint of Eq. (18) (the
# environment then applied the least-violating one). A policy with such steps did not run
# the mission within the model's limits, so its gap to the DP, which never violates them,
# is not a like-for-like comparison.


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


#: the largest |SOC_f - SOC_0| of a run called charge-sustaining (docs/modelling.md §10)
CHARGE_SUSTAINING_SOC = 0.02


def result_row(tr: Trajectory, corrected_si: float, dp_corrected_si: float | None,
               reference_error_pct: float | None = None, *, online: bool) -> dict:  # fmt: skip
    f = report_unit(tr.objective)[1]
    n = max(1, tr.p_req_w.size)
    act_s = tr.extra.get("act_time_s", tr.wall_time_s)
    deviation = tr.soc_final - float(tr.soc[0])
    gap = (
        100.0 * (corrected_si - dp_corrected_si) / dp_corrected_si
        if dp_corrected_si is not None
        else float("nan")
    )
    return {
        "mission": tr.mission,
        "objective": tr.objective,
        "policy": tr.policy,
        "online": bool(online),
        "fuel_kg": tr.fuel_kg,
        "exergy_destruction_mj": tr.exergy_destruction_mj,
        "heat_exergy_mj": tr.heat_exergy_mj,
        "soc_final": tr.soc_final,
        "soc_deviation": deviation,
        "charge_sustaining": bool(abs(deviation) <= CHARGE_SUSTAINING_SOC),
        "objective_value": tr.objective_value * f,
        "objective_value_soc_corrected": corrected_si * f,
        "gap_to_dp_pct": gap,
        "dp_reference_error_pct": (
            float("nan") if reference_error_pct is None else reference_error_pct
        ),  # fmt: skip
        "wall_time_s": tr.wall_time_s,
        "ms_per_step": 1e3 * act_s / n,
        "infeasible_steps": int(tr.extra.get("unsustainable_steps", 0)),
    }


def _check_policies(policies: list[str], objectives: list[str]) -> None:
    from agents.policies.rl import shipped_policy_dir
    from agents.policies.user import is_user_policy

    expected = f"expected some of {', '.join(BUILTIN_POLICIES)}, FILE.zip or FILE.py:NAME"
    if not policies:
        raise InputError("policies", f"no policy given; {expected}")
    for i, name in enumerate(policies):
        if name in policies[:i]:
            raise InputError("policies", f"policy {name!r} is given twice")
        if name in ("ppo", "sac", "rl_prior"):
            algo = "ppo" if name == "rl_prior" else name
            for objective in objectives:
                model = shipped_policy_dir(algo, objective) / "model.zip"
                if not model.is_file():
                    raise InputError("policies", f"no shipped {algo.upper()} model for "
                                     f"{objective} ({model})")  # fmt: skip
        elif is_user_policy(name):
            where = name.rsplit(":", 1)[0]
            if where.endswith(".py") and not Path(where).is_file():
                raise InputError("policies", f"no policy file {where}")
        elif name.endswith(".zip") or Path(name).is_dir():
            model = Path(name) if name.endswith(".zip") else Path(name) / "model.zip"
            if not model.is_file():
                raise InputError("policies", f"no trained model at {model}")
        elif ":" in name and name.partition(":")[0] in ("mpc", "mpc_dp"):
            from agents.policies.mpc import parse_mpc_name

            with checked("policies"):
                parse_mpc_name(name)
        elif name not in BUILTIN_POLICIES:
            raise InputError("policies", f"unknown policy {name!r}; {expected}")


def check_inputs(policies: list[str], missions: list[str], objectives: list[str],
                 grid: str = "reference", vehicle: Any = None) -> Any:  # fmt: skip
    """Refuse, before any run, a bad policy, mission, objective, grid or vehicle; returns
    the :class:`~exms_gym.profiles.Vehicle`.

    Raises:
        InputError: naming the argument (``policies``, ``missions``, ``objectives``,
            ``grid``, ``vehicle``); a mission the vehicle cannot drive among them.
    """
    from dp_benchmark.grid import load_grid
    from exms_gym.env_missions import check_bounds, load_demand

    if not objectives:
        raise InputError("objectives", f"no objective given; expected some of {OBJECTIVES}")
    for o in objectives:
        with checked("objectives"):
            check_objective(o)
    _check_policies(policies, objectives)
    if not missions:
        raise InputError("missions", "no mission given")
    v = checked_vehicle(vehicle)
    for mission in missions:
        with checked("missions"):
            check_bounds(*load_demand(mission, v.cfg, None))
    with checked("grid"):
        load_grid(grid)
    return v


def evaluate(
    policies: list[str],
    missions: list[str],
    objectives: list[str],
    out: str | Path,
    *,
    grid: str = "reference",
    figures: bool = True,
    progress: bool = True,
    overwrite: bool = False,
    vehicle: Any = None,
):
    """Run every policy on every mission and objective of ``vehicle`` (a profile name, a
    vehicle file or a ``Vehicle``; default ``m_atv``); write results.csv, leaderboard.csv
    (:func:`agents.reports.leaderboard.leaderboard`), trajectories, figures and report.html
    into ``out``. Returns the results as a DataFrame, whose
    ``attrs["notes"]`` is ``notes.json`` (with ``dp_failed``: the DP references the DP
    found infeasible, their gaps left NaN).

    Raises:
        InputError: a bad input (:func:`check_inputs`), or ``out`` is a file, cannot be
            written, or is not empty and not ``overwrite``.
    """
    import pandas as pd

    from agents.policies.user import is_user_policy
    from agents.reference_errors import reference_error
    from agents.reports.leaderboard import leaderboard
    from exms_gym.powertrain import Powertrain
    from exms_gym.soc_correction import SocCorrection

    check_out_dir(out, overwrite=overwrite)
    v = check_inputs(policies, missions, objectives, grid, vehicle)
    objectives = [check_objective(o) for o in objectives]
    out = prepare_out_dir(out, overwrite=overwrite)
    rows: list[dict] = []
    notes: dict[str, Any] = {"grid": grid, "tuned": {}, **v.record()}
    trajs: dict[tuple[str, str], list[Trajectory]] = {}
    for objective in objectives:
        pt = Powertrain(v.cfg, objective=objective)
        corr = SocCorrection.from_powertrain(pt)
        for mission in missions:
            env = make_env(pt, mission)
            name = env.unwrapped.mission_name
            dp = None
            if "dp" in policies:
                try:
                    dp = dp_reference(pt, mission, grid)
                except ValueError as err:  # the DP's InfeasibleProblemError among them
                    notes.setdefault("dp_failed", {})[f"{name}/{objective}"] = str(err)
                    if progress:
                        print(f"{name:>20} {objective:>18}              dp: failed: {err}")
            dp_j = dp.soc_corrected if dp is not None else None
            ref_err = reference_error(name, objective, v.digest, grid)
            runs = []
            if dp is not None:
                dp.trajectory.mission = name
                rows.append(
                    result_row(dp.trajectory, dp.soc_corrected, dp_j, ref_err, online=False)
                )
                runs.append(dp.trajectory)
            for pname in policies:
                if pname == "dp":
                    continue
                tuned: dict[str, Any] = {}
                t0 = time.perf_counter()
                try:
                    pol = make_policy(pname, pt, mission, tuned)
                    setup = time.perf_counter() - t0
                    tr = simulate(pol, env)
                except PolicyError as err:
                    if pname in ("ppo", "sac") or Path(pname).suffix == ".zip" \
                            or is_user_policy(pname):  # fmt: skip
                        raise
                    notes.setdefault("failed", {})[f"{name}/{objective}/{pname}"] = str(err)
                    continue
                tr.wall_time_s += setup
                tr.mission = name
                j = float(corr.corrected(tr.objective_value, tr.soc_final, tr.soc[0]))
                online = pol.describe().get("online", True) is not False
                rows.append(result_row(tr, j, dp_j, ref_err, online=online))
                runs.append(tr)
                if tuned:
                    notes["tuned"][f"{name}/{objective}/{pol.name}"] = tuned
                if progress:
                    print(_progress_line(rows[-1]))
            if runs:
                trajs[(name, objective)] = runs
                _save_trajectories(out / "trajectories" / f"{name}_{objective}.npz", runs)
    for row in rows:
        row.update(v.record())
    df = pd.DataFrame(rows, columns=list(RESULT_COLUMNS))
    df.attrs["notes"] = notes
    df.to_csv(out / "results.csv", index=False)
    leaderboard(df).to_csv(out / "leaderboard.csv", index=False)
    (out / "notes.json").write_text(json.dumps(notes, indent=2))
    if figures:
        from agents.reports.evaluation import write_report

        write_report(out, df, trajs, notes)
    return df


def _progress_line(r: dict[str, Any]) -> str:
    """One run in a line: its corrected objective, its gap with the reference's own error,
    and a flag where it did not sustain the charge or broke a limit."""
    text = (f"{r['mission']:>20} {r['objective']:>18} {r['policy']:>15}: "
            f"{r['objective_value_soc_corrected']:.4f}, gap {r['gap_to_dp_pct']:+.2f} %")  # fmt: skip
    if np.isfinite(r["dp_reference_error_pct"]):
        text += f" (reference ±{r['dp_reference_error_pct']:.2f} %)"
    text += f", {r['ms_per_step']:.2f} ms/step"
    if not r["charge_sustaining"]:
        text += f"; NOT charge-sustaining (SOC_f - SOC_0 = {r['soc_deviation']:+.3f})"
    if r["infeasible_steps"]:
        text += f"; {r['infeasible_steps']} infeasible steps"
    return text


def _save_trajectories(file: Path, runs: list[Trajectory]) -> None:
    file.parent.mkdir(parents=True, exist_ok=True)
    arrays = {}
    for tr in runs:
        for key in ("p_req_w", "p_gen_w", "p_batt_w", "soc", "t_gen_c", "cost"):
            arrays[f"{tr.policy}__{key}"] = getattr(tr, key)
    np.savez_compressed(file, **arrays)
