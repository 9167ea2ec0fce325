"""Figures and ``report.html`` of an evaluation (:func:`agents.evaluate.evaluate`).

One figure per mission and objective, four panels sharing the time axis: the genset's
power (every policy over the DP's), SOC, T_gen and the cumulative running cost
(kg or MJ); and a bar chart of the SOC-corrected gaps to the DP.
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["write_report", "mission_figure"]

_METHOD = (
    "Every policy runs one episode of ExergyHEV-v0 per mission and objective; the DP "
    "reference is the DP's optimal P_batt sequence replayed in the same environment. "
    "SOC correction: a run ending at SOC_f is charged the electrochemical energy "
    "Q_batt ∫ OCV dSOC from SOC_f to SOC_0 at the genset's least running cost per "
    "electrical joule along the objective's operating line at T0 (exms_gym.soc_correction, "
    "the environment's terminal term); zero when SOC_f = SOC_0, a penalty when SOC_f < "
    "SOC_0, a credit otherwise. gap_to_dp_pct = 100 (J_policy − J_DP) / J_DP on the "
    "SOC-corrected objectives. A negative gap means a policy beat the DP on its grid."
)


def mission_figure(trajs: list, file: Path, title: str) -> None:
    """Power split, SOC, T_gen and cumulative cost of every trajectory."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from agents.evaluate import objective_units

    fig, ax = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    for tr in trajs:
        unit, f = objective_units(tr.objective)
        is_dp = tr.policy == "dp"
        style = {"color": "k", "lw": 1.6, "zorder": 5} if is_dp else {"lw": 0.9, "alpha": 0.8}
        t = tr.t_s
        ax[0].plot(t, tr.p_gen_w / 1e3, label=tr.policy, **style)
        ax[1].plot(np.append(t, t[-1] + tr.dt_s), tr.soc, **style)
        ax[2].plot(np.append(t, t[-1] + tr.dt_s), tr.t_gen_c, **style)
        ax[3].plot(t, np.cumsum(tr.cost) * tr.dt_s * f, **style)
    if trajs:
        ax[0].plot(trajs[0].t_s, trajs[0].p_req_w / 1e3, color="0.6", lw=0.6, label="P_req")
        unit = objective_units(trajs[0].objective)[0]
    ax[0].set_ylabel("P_gen [kW]")
    ax[1].set_ylabel("SOC [-]")
    ax[2].set_ylabel("T_gen [°C]")
    ax[3].set_ylabel(f"cumulative cost [{unit}]")
    ax[3].set_xlabel("time [s]")
    ax[0].legend(ncol=4, fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(file, dpi=90)
    plt.close(fig)


def _gap_figure(df, file: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = df[df["policy"] != "dp"]
    if d.empty or d["gap_to_dp_pct"].isna().all():
        return
    labels = [f"{m}\n{o}" for m, o in d[["mission", "objective"]].drop_duplicates().values]
    pols = list(dict.fromkeys(d["policy"]))
    keys = d[["mission", "objective"]].drop_duplicates().values
    fig, ax = plt.subplots(figsize=(max(6, 1.6 * len(labels)), 4))
    w = 0.8 / max(len(pols), 1)
    for i, p in enumerate(pols):
        vals = []
        for m, o in keys:
            v = d[(d.mission == m) & (d.objective == o) & (d.policy == p)]["gap_to_dp_pct"]
            vals.append(float(v.iloc[0]) if len(v) else np.nan)
        ax.bar(np.arange(len(keys)) + i * w, vals, w, label=p)
    ax.set_xticks(np.arange(len(keys)) + 0.4 - w / 2, labels, fontsize=7)
    ax.set_ylabel("gap to DP, SOC-corrected [%]")
    ax.axhline(0, color="k", lw=0.8)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(file, dpi=90)
    plt.close(fig)


def write_report(out: Path, df, trajs: dict, notes: dict[str, Any]) -> Path:
    """Write the figures and ``report.html`` into ``out``; returns the report's path."""
    out = Path(out)
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    items = []
    for (mission, objective), runs in trajs.items():
        name = f"{mission}_{objective}.png"
        mission_figure(runs, figs / name, f"{mission} — {objective}")
        items.append((f"{mission} — {objective}", f"figures/{name}"))
    _gap_figure(df, figs / "gaps.png")
    table = df.to_html(index=False, float_format=lambda x: f"{x:.4g}", border=0)
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>exms evaluation</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
        "table{border-collapse:collapse;font-size:12px}td,th{padding:2px 6px;"
        "border-bottom:1px solid #ddd}</style></head><body>",
        "<h1>Online policies against the DP optimum</h1>",
        f"<p>DP reference grid: <code>{html.escape(str(notes.get('grid')))}</code>.</p>",
        f"<h2>Method</h2><p>{html.escape(_METHOD)}</p>",
        "<h2>Results</h2>",
        table,
    ]
    if (figs / "gaps.png").is_file():
        parts.append("<img src='figures/gaps.png' style='max-width:100%'>")
    failed = {**notes.get("dp_failed", {}), **notes.get("failed", {})}
    if failed:
        parts.append("<h2>Runs that could not be made</h2><ul>")
        for k, v in failed.items():
            parts.append(f"<li>{html.escape(k)}: {html.escape(v)}</li>")
        parts.append("</ul>")
    if notes.get("tuned"):
        parts.append("<h2>Per-mission tuning</h2><ul>")
        for k, v in notes["tuned"].items():
            parts.append(f"<li>{html.escape(k)}: {html.escape(str(v))}</li>")
        parts.append("</ul>")
    parts.append("<h2>Trajectories</h2>")
    for title, src in items:
        parts.append(f"<h3>{html.escape(title)}</h3><img src='{src}' style='max-width:100%'>")
    parts.append("</body></html>")
    file = out / "report.html"
    file.write_text("\n".join(parts))
    return file
