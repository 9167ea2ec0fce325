"""Results of DP solves: ``trajectory.csv``, ``summary.json``, the figures (the paper's
Figs. 15–24: power split, SOC and T_gen, cumulative fuel, exergy destruction and heat
exergy, the three-mission bar chart) and Table 3 (``table3.md``).

The numbers come from :mod:`dp_benchmark.results` (``simulate``, ``summary``); this module
only writes and draws them.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd

from agents.reports.plotting import STRATEGY_COLOR, STRATEGY_LABEL, pyplot, save
from exms_gym.objectives import OBJECTIVES

__all__ = [
    "PAPER_FIGURES",
    "bars",
    "comparison_figures",
    "cumulative",
    "power_split",
    "solve_figures",
    "states",
    "machine_text",
    "table3_markdown",
    "write_results",
]

# the paper's figure numbers of the three comparisons on its three missions
PAPER_FIGURES = MappingProxyType(
    {"munson": (15, 16, 17), "munson-slope": (18, 19, 20), "munson-slope-aux40": (21, 22, 23)}
)


def _label(name: str) -> str:
    return STRATEGY_LABEL.get(name, name)


def _cumulative(traj: pd.DataFrame) -> dict[str, np.ndarray]:
    return {
        "Fuel [kg]": np.cumsum(traj["fuel_g_s"].to_numpy()) / 1e3,
        "|X_dest,genset| [MJ]": np.cumsum(np.abs(traj["x_dest_genset_w"].to_numpy())) / 1e6,
        "|X_heat,genset| [MJ]": np.cumsum(np.abs(traj["x_heat_genset_w"].to_numpy())) / 1e6,
    }


def power_split(trajs: Mapping[str, pd.DataFrame], title: str, path: Path) -> Path:
    """P_w, P_gen and P_batt over time of each named trajectory."""
    fig, ax = pyplot().subplots(3, 1, figsize=(9, 7), sharex=True)
    first = next(iter(trajs.values()))
    ax[0].plot(first["t_s"], first["p_wheel_w"] / 1e3, "k", lw=0.8)
    ax[0].set_ylabel("P_w [kW]")
    for name, tr in trajs.items():
        c = STRATEGY_COLOR.get(name)
        ax[1].plot(tr["t_s"], tr["p_gen_w"] / 1e3, lw=0.8, label=_label(name), color=c)
        ax[2].plot(tr["t_s"], tr["p_batt_w"] / 1e3, lw=0.8, color=c)
    ax[1].set_ylabel("P_gen [kW]")
    ax[2].set_ylabel("P_batt [kW]")
    ax[2].set_xlabel("t [s]")
    ax[1].legend(fontsize=8)
    return save(fig, path, title, dpi=120)


def states(trajs: Mapping[str, pd.DataFrame], title: str, path: Path) -> Path:
    """SOC and T_gen over time of each named trajectory."""
    fig, ax = pyplot().subplots(2, 1, figsize=(9, 5), sharex=True)
    for name, tr in trajs.items():
        c = STRATEGY_COLOR.get(name)
        ax[0].plot(tr["t_s"], tr["soc"], lw=0.8, label=_label(name), color=c)
        ax[1].plot(tr["t_s"], tr["t_gen_c"], lw=0.8, color=c)
    ax[0].set_ylabel("SOC [-]")
    ax[1].set_ylabel("T_gen [°C]")
    ax[1].set_xlabel("t [s]")
    ax[0].legend(fontsize=8)
    return save(fig, path, title, dpi=120)


def cumulative(trajs: Mapping[str, pd.DataFrame], title: str, path: Path) -> Path:
    """Cumulative fuel, |X_dest,genset| and |X_heat,genset| of each named trajectory."""
    fig, ax = pyplot().subplots(3, 1, figsize=(9, 7), sharex=True)
    for name, tr in trajs.items():
        for a, (lab, y) in zip(ax, _cumulative(tr).items(), strict=True):
            a.plot(tr["t_s"], y, lw=0.9, label=_label(name), color=STRATEGY_COLOR.get(name))
            a.set_ylabel(lab)
    ax[-1].set_xlabel("t [s]")
    ax[0].legend(fontsize=8)
    return save(fig, path, title, dpi=120)


def solve_figures(traj: pd.DataFrame, summ: Mapping[str, Any], out: Path) -> list[Path]:
    """The three figures of one solve (``power_split.png``, ``states.png``,
    ``cumulative.png``) in ``out``."""
    name = summ["objective"]
    title = f"{_label(name)} — {summ['mission']}"
    out = Path(out)
    return [
        power_split({name: traj}, title, out / "power_split.png"),
        states({name: traj}, title, out / "states.png"),
        cumulative({name: traj}, title, out / "cumulative.png"),
    ]


def comparison_figures(trajs: Mapping[str, pd.DataFrame], mission: str, out: Path) -> list[Path]:
    """The power split, the states and the cumulative totals of the strategies on one
    mission, named after the paper's figures (``fig15_power_split.png`` …) on its three
    missions and plainly (``power_split.png`` …) on any other. Returns the paths."""
    numbers = PAPER_FIGURES.get(mission)
    kinds = (
        (power_split, "power_split", "Power split"),
        (states, "states", "SOC and T_gen"),
        (cumulative, "cumulative", "Cumulative fuel and exergy"),
    )
    paths = []
    for i, (draw, stem, title) in enumerate(kinds):
        if numbers:
            path, title = Path(out) / f"fig{numbers[i]}_{stem}.png", f"Fig. {numbers[i]} — {title}"
        else:
            path = Path(out) / f"{stem}.png"
        paths.append(draw(trajs, f"{title} — {mission}", path))
    return paths


def bars(summaries: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """Fig. 24: fuel, destruction and heat exergy per objective and mission."""
    missions = sorted({s["mission"] for s in summaries})
    objs = [o for o in OBJECTIVES if any(s["objective"] == o for s in summaries)]
    fig, ax = pyplot().subplots(1, 3, figsize=(12, 4))
    keys = (("fuel_kg", "Fuel [kg]"), ("exergy_destruction_mj", "|X_dest| [MJ]"),
            ("heat_exergy_mj", "|X_heat| [MJ]"))  # fmt: skip
    width = 0.8 / max(len(objs), 1)
    for a, (key, lab) in zip(ax, keys, strict=True):
        for n, o in enumerate(objs):
            vals = [next((s[key] for s in summaries if s["mission"] == m and s["objective"] == o),
                         np.nan) for m in missions]  # fmt: skip
            a.bar(np.arange(len(missions)) + n * width, vals, width, label=_label(o),
                  color=STRATEGY_COLOR.get(o))  # fmt: skip
        a.set_xticks(np.arange(len(missions)) + width * (len(objs) - 1) / 2, missions,
                     rotation=15, fontsize=8)  # fmt: skip
        a.set_ylabel(lab)
    ax[0].legend(fontsize=7)
    return save(fig, path, dpi=120)


def write_results(out: str | Path, traj: pd.DataFrame, summ: Mapping[str, Any]) -> Path:
    """Write one solve's ``trajectory.csv``, ``summary.json`` and figures into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    traj.to_csv(out / "trajectory.csv", index=False)
    (out / "summary.json").write_text(json.dumps(summ, indent=2))
    solve_figures(traj, summ, out)
    return out


def machine_text(machine: Mapping[str, Any]) -> str:
    """``machine`` (:func:`dp_benchmark.results.machine_name`) in words: CPU, cores, memory."""
    mem = machine.get("memory_gb")
    memory = f", {mem:.0f} GB" if mem is not None else ""
    return f"{machine['cpu']}, {machine['cores']} cores{memory}"


def table3_markdown(
    summaries: Sequence[Mapping[str, Any]], refused: Mapping[str, Any], *, mission: str, grid: str,
    costs: str, machine: Mapping[str, Any],
) -> str:  # fmt: skip
    """Table 3 (computational time) of one mission's solves, as Markdown.

    ``refused`` maps an objective to the :class:`~dp_benchmark.solver.InfeasibleProblemError`
    that refused it (its ``reason`` and ``stage`` are shown)."""
    lines = [
        f"# Table 3 — computational time ({mission}, grid {grid}, costs {costs})",
        "",
        f"Machine: {machine_text(machine)}",
        "",
        "| objective | solve time [s] | evaluations/s | fuel [kg] | X_dest [MJ] | X_heat [MJ] |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for s in summaries:
        lines.append(
            f"| {s['objective']} | {s['solve_time_s']:.1f} | {s['evaluations_per_s']:.3g} | "
            f"{s['fuel_kg']:.3f} | {s['exergy_destruction_mj']:.2f} | {s['heat_exergy_mj']:.2f} |"
        )
    for objective, err in refused.items():
        lines.append(f"| {objective} | {err.verdict} ({err.reason} at stage {err.stage}) | | | | |")
    return "\n".join(lines) + "\n"
