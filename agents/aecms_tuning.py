"""Tuning of the A-ECMS parameters: one command, ``exms tune-aecms``, rewrites
``configs/agents/aecms.yaml`` (:func:`tune_aecms`).

Per objective, three stages, each a search whose every run is one episode of
``ExergyHEV-v0`` judged by its SOC-corrected cost (:mod:`exms_gym.soc_correction`) and its
infeasible steps (steps at which no command met every limit of Eq. 18); no DP is
needed. The whole tuning takes about 4 minutes of one core (1,200 episodes).

1. ``s0``: the constant factor with which ECMS ends :data:`TUNING_MISSION` charge-sustaining
   (:func:`agents.policies.ecms.tune_ecms`, bisection, SOC within half the vehicle's
   charge-sustaining tolerance), rounded to 4 decimals.
2. ``kp``, ``ki_per_s``: every pair of :data:`KP_GRID` × :data:`KI_GRID` on
   :data:`TUNING_MISSION` with the heat term off (``kappa_heat`` = 0), each run three
   times, from s0 scaled by :data:`S0_SCALES` (a factor mis-set by ±10 %, as it is on
   any mission but the tuning one); the pair of least worst-case SOC-corrected cost
   among those whose three runs end within :data:`SOC_WINDOW` of SOC0 (the first in
   grid order on a tie; the pair of least SOC deviation if none does). On the tuning
   mission alone, from the right s0, the weakest gains win (a drifting SOC is cheap
   where s0 is right) and carry a SOC offset to every other mission.
3. ``kappa_heat``, ``t_margin_k``, ``heat_carry``: every triple of :data:`KAPPA_GRID` ×
   :data:`MARGIN_GRID` × :data:`CARRY_GRID` (and the term off, first), with stage 2's
   gains, on every mission of :data:`THERMAL_MISSIONS`; chosen by :func:`choose_thermal`:
   the fewest infeasible steps summed over the missions, then the least mean SOC-corrected
   cost relative to the term-off run of each mission, then the first in grid order. A
   mission that every triple leaves with infeasible steps is left out of the choice: the
   term cannot make it feasible, and the costs of runs beyond the limits do not compare.
   The term acts only near T_gen,max, which munson-slope never nears: the set holds
   munson-slope (a term that costs on a cool mission loses), munson-slope-aux40 and the
   generated missions ``random-1`` to ``random-8`` (docs/modelling.md §8.4), of which
   the quick-grid DP finds all feasible for ``fuel`` and ``heat_exergy`` and
   ``random-5`` to ``random-8`` for ``exergy_destruction`` (which cannot carry the
   40 kW load).

Everything else (the candidates, the rollout) is as in :mod:`agents.policies.ecms`; the
same inputs give the same file. Each objective's result is kept under the cache as it
ends, so that a call interrupted after it resumes at the next objective.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from agents.policies.ecms import AECMS_CONFIG, AECMS_PARAMS, AdaptiveECMS, tune_ecms
from agents.policies.interface import PolicyError
from agents.policies.rollout import make_env, simulate
from exms_gym.cache import CacheDamaged, atomic_write, cache_dir, load_or_none
from exms_gym.digest import files_digest
from exms_gym.objectives import OBJECTIVES, check_objective

__all__ = [
    "CARRY_GRID",
    "KAPPA_GRID",
    "KI_GRID",
    "KP_GRID",
    "MARGIN_GRID",
    "S0_SCALES",
    "SOC_WINDOW",
    "THERMAL_MISSIONS",
    "TUNING_MISSION",
    "RunScore",
    "choose_thermal",
    "tune_aecms",
    "tune_objective",
    "write_aecms_config",
]

TUNING_MISSION = "munson-slope"
THERMAL_MISSIONS: tuple[str, ...] = ("munson-slope", "munson-slope-aux40") + tuple(
    f"random-{i}" for i in range(1, 9)
)
KP_GRID: tuple[float, ...] = (1.0, 2.0, 5.0, 10.0)
KI_GRID: tuple[float, ...] = (0.0, 0.002, 0.005, 0.01, 0.02)
S0_SCALES: tuple[float, ...] = (0.9, 1.0, 1.1)
SOC_WINDOW = 0.015
KAPPA_GRID: tuple[float, ...] = (5.0, 10.0, 20.0, 40.0)
MARGIN_GRID: tuple[float, ...] = (10.0, 20.0, 30.0, 40.0)
CARRY_GRID: tuple[float, ...] = (0.5, 1.0)


@dataclass(frozen=True)
class RunScore:
    """One A-ECMS episode: its SOC-corrected cost (SI), final SOC and infeasible steps."""

    corrected: float
    soc_final: float
    infeasible: int


def choose_thermal(table: Sequence[Mapping[str, RunScore]]) -> tuple[int, int, float, list[str]]:
    """Stage 3's choice among runs of the heat term's candidates (the module).

    ``table[i][mission]`` is candidate ``i``'s run on ``mission``, ``table[0]`` the runs
    with the term off. Returns ``(i, infeasible steps, mean cost relative to the term
    off, the missions left out)``.
    """
    missions = list(table[0])
    used = [m for m in missions if any(runs[m].infeasible == 0 for runs in table)]
    ranked: list[tuple[int, float, int]] = []
    for i, runs in enumerate(table):
        inf = sum(runs[m].infeasible for m in used)
        ratios = [runs[m].corrected / table[0][m].corrected for m in used]
        ranked.append((inf, float(np.mean(ratios)) if ratios else 1.0, i))
    inf, rel, best = min(ranked)
    return best, inf, rel, [m for m in missions if m not in used]


def _score(pt, env, params: dict[str, float], corr) -> RunScore:
    tr = simulate(AdaptiveECMS(pt, **params), env)
    j = float(corr.corrected(tr.objective_value, tr.soc_final, tr.soc[0]))
    return RunScore(j, tr.soc_final, int(tr.extra["unsustainable_steps"]))


def tune_objective(
    objective: str,
    *,
    mission: str = TUNING_MISSION,
    thermal_missions: Sequence[str] = THERMAL_MISSIONS,
    kp_grid: Sequence[float] = KP_GRID,
    ki_grid: Sequence[float] = KI_GRID,
    kappa_grid: Sequence[float] = KAPPA_GRID,
    margin_grid: Sequence[float] = MARGIN_GRID,
    carry_grid: Sequence[float] = CARRY_GRID,
    progress: Callable[[str], None] | None = None,
) -> dict[str, dict[str, Any]]:
    """The three stages of the module for one objective.

    Returns ``{parameter: {"value": v, "source": how it was found}}`` for every parameter
    of :data:`agents.policies.ecms.AECMS_PARAMS`.

    Raises:
        PolicyError: a grid or the mission list is empty, or holds a value A-ECMS refuses;
            ECMS cannot end ``mission`` charge-sustaining (stage 1).
    """
    from exms_gym.powertrain import Powertrain
    from exms_gym.soc_correction import SocCorrection

    say = progress or (lambda _: None)
    grids = {"kp": kp_grid, "ki_per_s": ki_grid, "kappa_heat": kappa_grid,
             "t_margin_k": margin_grid, "heat_carry": carry_grid}  # fmt: skip
    for name, grid in grids.items():
        if not grid:
            raise PolicyError(f"A-ECMS tuning: the {name} grid is empty")
    if not thermal_missions:
        raise PolicyError("A-ECMS tuning: no mission for the heat term's stage")
    pt = Powertrain(objective=objective)
    corr = SocCorrection.from_powertrain(pt)
    soc0 = pt.soc_initial

    s0 = round(tune_ecms(pt, mission).s, 4)
    say(f"{objective}: s0 = {s0:g} (ECMS bisection on {mission})")

    env = make_env(pt, mission)
    off = {"kappa_heat": 0.0, "t_margin_k": float(margin_grid[0]),
           "heat_carry": float(carry_grid[0])}  # fmt: skip
    pi: list[tuple[float, float, float, int, float]] = []  # worst cost, kp, ki, index, worst dSOC
    for kp in kp_grid:
        for ki in ki_grid:
            gains = {"kp": float(kp), "ki_per_s": float(ki), **off}
            runs = [_score(pt, env, {"s0": s0 * f, **gains}, corr) for f in S0_SCALES]
            dev = max(abs(r.soc_final - soc0) for r in runs)
            pi.append((max(r.corrected for r in runs), float(kp), float(ki), len(pi), dev))
    within = [p for p in pi if p[4] <= SOC_WINDOW]
    _, kp, ki, _, _ = min(within) if within else min(pi, key=lambda p: (p[4], p[3]))
    say(f"{objective}: kp = {kp:g}, ki = {ki:g} 1/s ({len(within)} of {len(pi)} pairs "
        f"within {SOC_WINDOW} of SOC0 from every s0 scale)")  # fmt: skip

    envs = {m: make_env(pt, m) for m in thermal_missions}
    base = {"s0": s0, "kp": kp, "ki_per_s": ki}
    triples = [(0.0, off["t_margin_k"], off["heat_carry"])] + [
        (float(k), float(g), float(b))
        for k in kappa_grid if k > 0.0 for g in margin_grid for b in carry_grid
    ]  # fmt: skip
    table = []
    for kappa, margin, carry in triples:
        th = {"kappa_heat": kappa, "t_margin_k": margin, "heat_carry": carry}
        table.append({m: _score(pt, e, {**base, **th}, corr) for m, e in envs.items()})
    i, inf, rel, left = choose_thermal(table)
    kappa, margin, carry = triples[i]
    used = [m for m in envs if m not in left]
    say(f"{objective}: kappa_heat = {kappa:g}, t_margin_k = {margin:g} K, heat_carry = "
        f"{carry:g} ({inf} infeasible steps on {', '.join(used) or 'no mission'}, cost "
        f"{100 * (rel - 1):+.2f} % against the term off"
        + (f"; left out, infeasible whatever the term: {', '.join(left)})" if left else ")"))  # fmt: skip

    scales = ", ".join(f"{f:g}" for f in S0_SCALES)
    src_pi = (f"docs/modelling.md §10.5, exms tune-aecms stage 2: grid kp x ki on {mission} "
              f"from s0 x {scales}, least worst-case SOC-corrected cost within {SOC_WINDOW} "
              "of SOC0")  # fmt: skip
    src_th = ("docs/modelling.md §10.5, exms tune-aecms stage 3: grid kappa_heat x "
              "t_margin_k x heat_carry on "
              f"{', '.join(thermal_missions)}; fewest infeasible steps, then least "
              "SOC-corrected cost")  # fmt: skip
    if left:
        src_th += f"; {', '.join(left)} left out (infeasible whatever the term)"
    if kappa == 0.0:
        src_th += "; the term off (t_margin_k and heat_carry then unused)"
    return {
        "s0": {
            "value": s0,
            "source": "docs/modelling.md §10.5, exms tune-aecms stage 1: ECMS bisection on "
            + mission,
        },
        "kp": {"value": kp, "source": src_pi},
        "ki_per_s": {"value": ki, "source": src_pi},
        "kappa_heat": {"value": kappa, "source": src_th},
        "t_margin_k": {"value": margin, "source": src_th},
        "heat_carry": {"value": carry, "source": src_th},
    }


_HEADER = """\
# Adaptive ECMS (agents/policies/ecms.py), per objective: the equivalence factor
#   s(t) = s0 + kp (SOC0 - SOC) + ki_per_s * integral of (SOC0 - SOC) dt,
# and, within t_margin_k of T_gen,max, the generator's losses priced at
#   kappa_heat ((T_gen - T_gen,max)/t_margin_k + 1)^2
# joules of genset electricity per joule, a share heat_carry of the rise it brings to the
# genset's best rate carried over to the battery's price.
# Written by `exms tune-aecms` (agents/aecms_tuning.py, whose docstring states the three
# stages and their criteria); rerun it after a change of the vehicle or the maps.
# Tuned once and run unchanged on every mission."""


def write_aecms_config(entries: Mapping[str, Mapping[str, Mapping[str, Any]]],
                       file: str | Path) -> Path:  # fmt: skip
    """Write ``{objective: {parameter: {"value", "source"}}}`` as the A-ECMS config file.

    Raises:
        PolicyError: an entry lacks a parameter of :data:`AECMS_PARAMS`.
    """
    lines = [_HEADER, "objectives:"]
    for objective, params in entries.items():
        lines.append(f"  {objective if objective.isidentifier() else _quoted(objective)}:")
        for key in AECMS_PARAMS:
            if key not in params:
                raise PolicyError(f"A-ECMS config for {objective!r}: no parameter {key!r}")
            p = params[key]
            lines.append(f"    {key}: {{value: {float(p['value'])!r}, source: "
                         f"{_quoted(p['source'])}}}")  # fmt: skip
    path = Path(file)
    path.write_text("\n".join(lines) + "\n")
    return path


def _quoted(text: str) -> str:
    return '"' + str(text).replace("\\", "\\\\").replace('"', '\\"') + '"'


def tune_aecms(
    objectives: Sequence[str] = OBJECTIVES,
    out: str | Path | None = None,
    *,
    progress: Callable[[str], None] | None = None,
    **grids: Any,
) -> dict[str, dict[str, dict[str, Any]]]:
    """Tune every objective (:func:`tune_objective`, ``grids`` passed on) and write the
    config file ``out`` (default: the shipped ``configs/agents/aecms.yaml``). An objective
    tuned by an earlier call on the same model, code and grids (:func:`_done_file`) is
    read back instead of tuned again.

    Raises:
        InputError: no objective, or an unknown one (before any run), naming
            ``objectives``.
        PolicyError: as :func:`tune_objective`; nothing is written then.
    """
    from agents.inputs import InputError, checked

    with checked("objectives"):
        names = [check_objective(o) for o in objectives]
    if not names:
        raise InputError("objectives", "no objective to tune")
    entries = {}
    for name in names:
        done = _done_file(name, grids)
        kept = load_or_none(done, partial(_read_entry, objective=name), "A-ECMS tuning of " + name,
                            "tuning it again")  # fmt: skip
        if kept is None:
            kept = tune_objective(name, progress=progress, **grids)
            atomic_write(done, partial(_write_entry, kept))
        elif progress is not None:
            progress(f"{name}: kept from an earlier call ({done})")
        entries[name] = kept
    write_aecms_config(entries, out or AECMS_CONFIG)
    return entries


def _done_file(objective: str, grids: Mapping[str, Any]) -> Path:
    """Where one objective's finished tuning is kept, so that a rerun of an interrupted
    :func:`tune_aecms` resumes at the next objective: under the cache, keyed by the
    model (:func:`agents.stamps.stamp`), the A-ECMS and tuning code, the objective and
    the grids (a mission given by file by its content)."""
    from agents.stamps import stamp

    def value(v: Any) -> Any:
        if isinstance(v, str | Path) and Path(v).is_file():
            return {"file": files_digest([v])}
        if isinstance(v, Sequence) and not isinstance(v, str):
            return [value(x) for x in v]
        return v

    here = Path(__file__).resolve().parent
    code = files_digest([Path(__file__), *sorted((here / "policies").glob("*.py"))])
    key = stamp(objective=objective, code=code, grids={k: value(v) for k, v in grids.items()})
    return cache_dir() / "aecms_tuning" / f"{key}.json"


def _write_entry(entry: Mapping[str, Any], file: Path) -> None:
    file.write_text(json.dumps(entry, indent=1))


def _read_entry(file: Path, objective: str) -> dict[str, dict[str, Any]]:
    entry = json.loads(file.read_text())
    if set(entry) != set(AECMS_PARAMS) or not all("value" in v for v in entry.values()):
        raise CacheDamaged(f"not a tuning of {objective}")
    return entry
