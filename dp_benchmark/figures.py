"""Figures of DP results: counterparts of the paper's Figs. 15–24 (power split, SOC and
T_gen, cumulative fuel, exergy destruction and heat exergy, the three-mission bar chart)."""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd

LABELS = MappingProxyType(
    {
        "fuel": "EMS (min fuel)",
        "exergy_destruction": "ExMS 1 (min X_dest)",
        "heat_exergy": "ExMS 2 (min X_heat)",
    }
)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _cumulative(traj: pd.DataFrame) -> dict[str, np.ndarray]:
    return {
        "Fuel [kg]": np.cumsum(traj["fuel_g_s"].to_numpy()) / 1e3,
        "|X_dest,genset| [MJ]": np.cumsum(np.abs(traj["x_dest_genset_w"].to_numpy())) / 1e6,
        "|X_heat,genset| [MJ]": np.cumsum(np.abs(traj["x_heat_genset_w"].to_numpy())) / 1e6,
    }


def _finish(plt, fig, title: str, path: Path) -> None:
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def power_split(trajs: dict[str, pd.DataFrame], title: str, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    first = next(iter(trajs.values()))
    ax[0].plot(first["t_s"], first["p_wheel_w"] / 1e3, "k", lw=0.8)
    ax[0].set_ylabel("P_w [kW]")
    for name, tr in trajs.items():
        ax[1].plot(tr["t_s"], tr["p_gen_w"] / 1e3, lw=0.8, label=LABELS.get(name, name))
        ax[2].plot(tr["t_s"], tr["p_batt_w"] / 1e3, lw=0.8)
    ax[1].set_ylabel("P_gen [kW]")
    ax[2].set_ylabel("P_batt [kW]")
    ax[2].set_xlabel("t [s]")
    ax[1].legend(fontsize=8)
    _finish(plt, fig, title, path)


def states(trajs: dict[str, pd.DataFrame], title: str, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for name, tr in trajs.items():
        ax[0].plot(tr["t_s"], tr["soc"], lw=0.8, label=LABELS.get(name, name))
        ax[1].plot(tr["t_s"], tr["t_gen_c"], lw=0.8)
    ax[0].set_ylabel("SOC [-]")
    ax[1].set_ylabel("T_gen [°C]")
    ax[1].set_xlabel("t [s]")
    ax[0].legend(fontsize=8)
    _finish(plt, fig, title, path)


def cumulative(trajs: dict[str, pd.DataFrame], title: str, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for name, tr in trajs.items():
        for a, (lab, y) in zip(ax, _cumulative(tr).items(), strict=True):
            a.plot(tr["t_s"], y, lw=0.9, label=LABELS.get(name, name))
            a.set_ylabel(lab)
    ax[-1].set_xlabel("t [s]")
    ax[0].legend(fontsize=8)
    _finish(plt, fig, title, path)


def solve_figures(traj: pd.DataFrame, summ: dict[str, Any], out: Path) -> None:
    name = summ["objective"]
    title = f"{LABELS.get(name, name)} — {summ['mission']}"
    power_split({name: traj}, title, out / "power_split.png")
    states({name: traj}, title, out / "states.png")
    cumulative({name: traj}, title, out / "cumulative.png")


# the paper's figure numbers of the three comparisons on its three missions
PAPER_FIGURES = MappingProxyType(
    {
        "munson": (15, 16, 17),
        "munson-slope": (18, 19, 20),
        "munson-slope-aux40": (21, 22, 23),
    }
)


def comparison_figures(trajs: dict[str, pd.DataFrame], mission: str, out: Path) -> list[Path]:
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
            path, title = out / f"fig{numbers[i]}_{stem}.png", f"Fig. {numbers[i]} — {title}"
        else:
            path = out / f"{stem}.png"
        draw(trajs, f"{title} — {mission}", path)
        paths.append(path)
    return paths


def bars(summaries: list[dict[str, Any]], path: Path) -> None:
    """Fig. 24: fuel, destruction and heat exergy per objective and mission."""
    plt = _plt()
    missions = sorted({s["mission"] for s in summaries})
    objs = [o for o in LABELS if any(s["objective"] == o for s in summaries)]
    fig, ax = plt.subplots(1, 3, figsize=(12, 4))
    keys = (("fuel_kg", "Fuel [kg]"), ("exergy_destruction_mj", "|X_dest| [MJ]"),
            ("heat_exergy_mj", "|X_heat| [MJ]"))  # fmt: skip
    width = 0.8 / max(len(objs), 1)
    for a, (key, lab) in zip(ax, keys, strict=True):
        for n, o in enumerate(objs):
            vals = [next((s[key] for s in summaries if s["mission"] == m and s["objective"] == o),
                         np.nan) for m in missions]  # fmt: skip
            a.bar(np.arange(len(missions)) + n * width, vals, width, label=LABELS[o])
        a.set_xticks(np.arange(len(missions)) + width * (len(objs) - 1) / 2, missions,
                     rotation=15, fontsize=8)  # fmt: skip
        a.set_ylabel(lab)
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
