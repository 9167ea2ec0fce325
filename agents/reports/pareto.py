"""The Pareto front figure: the weighted-sum optima of a pair, the named strategies marked."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from agents.reports.plotting import STRATEGY_LABEL, pyplot, save

__all__ = ["TERM_AXIS", "front_figure"]

#: each term's column in front.csv and its axis label
TERM_AXIS = {
    "fuel": ("fuel_kg", "fuel [kg]"),
    "exergy_destruction": ("exergy_destruction_mj", "|X_dest,genset| [MJ]"),
    "heat_exergy": ("heat_exergy_mj", "|X_heat,genset| [MJ]"),
}


def front_figure(
    df: pd.DataFrame, pair: tuple[str, str], named: Mapping[str, Mapping[str, Any]], path: Path
) -> Path:
    """The front of ``pair`` (one term per axis) with the named strategies' points."""
    plt = pyplot()
    (xa, xl), (ya, yl) = TERM_AXIS[pair[0]], TERM_AXIS[pair[1]]
    ok = df[df.error.fillna("") == ""]
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    ax.plot(ok[xa], ok[ya], "o-", color="0.3", label="weighted-sum optima")
    for _, r in ok.iterrows():
        ax.annotate(f"{r.w_second:.2f}", (r[xa], r[ya]), textcoords="offset points",
                    xytext=(4, 4), fontsize=7)  # fmt: skip
    for marker, (obj, s) in zip("s^D", sorted(named.items()), strict=False):
        ax.plot(s[xa], s[ya], marker, ms=9, label=STRATEGY_LABEL.get(obj, obj))
    ax.set_xlabel(xl)
    ax.set_ylabel(yl)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.text(0.01, 0.01, f"labels: weight of {pair[1]}; weighted sums find only the convex part "
            "of a front", transform=ax.transAxes, fontsize=7, va="bottom")  # fmt: skip
    mission = str(df.mission.iloc[0]) if len(df) else ""
    return save(fig, path, f"Pareto front {pair[0]} – {pair[1]} — {mission}")
