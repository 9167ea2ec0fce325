"""Figures and ``report.html`` of an evaluation (:func:`agents.evaluate.evaluate`).

The leaderboard first (:mod:`agents.reports.leaderboard`: the runs ranked within each
mission and objective, the best online policy marked); one figure per mission and
objective, four panels sharing the time axis: the genset's power (every policy over the
DP's), SOC, T_gen and the cumulative running cost (kg or MJ); and a bar chart of the
SOC-corrected gaps to the DP.

The report takes everything it shows as arguments: the results table, the trajectories
and the notes of the evaluation.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from agents.reports import html
from agents.reports.leaderboard import RANKING_RULE, leaderboard, leaderboard_html
from agents.reports.plotting import pyplot, save
from exms_gym.objectives import report_unit

__all__ = ["METHOD", "gap_figure", "trajectories_figure", "write_report"]

METHOD = (
    "Every policy runs one episode of ExergyHEV-v0 per mission and objective; the DP "
    "reference is the DP's optimal P_batt sequence replayed in the same environment. "
    "SOC correction: a run ending at SOC_f is charged the electrochemical energy "
    "Q_batt ∫ OCV dSOC from SOC_f to SOC_0 at the genset's least running cost per "
    "electrical joule along the objective's operating line at T0 (exms_gym.soc_correction, "
    "the environment's terminal term); zero when SOC_f = SOC_0, a penalty when SOC_f < "
    "SOC_0, a credit otherwise. gap_to_dp_pct = 100 (J_policy − J_DP) / J_DP on the "
    "SOC-corrected objectives. A negative gap means a policy beat the DP on its grid."
)


def trajectories_figure(trajs: list, file: Path, title: str) -> Path:
    """Power split, SOC, T_gen and cumulative cost of every trajectory (one objective)."""
    plt = pyplot()
    fig, ax = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    unit = report_unit(trajs[0].objective)[0] if trajs else ""
    for tr in trajs:
        f = report_unit(tr.objective)[1]
        is_dp = tr.policy == "dp"
        style = {"color": "k", "lw": 1.6, "zorder": 5} if is_dp else {"lw": 0.9, "alpha": 0.8}
        t = tr.t_s
        ax[0].plot(t, tr.p_gen_w / 1e3, label=tr.policy, **style)
        ax[1].plot(np.append(t, t[-1] + tr.dt_s), tr.soc, **style)
        ax[2].plot(np.append(t, t[-1] + tr.dt_s), tr.t_gen_c, **style)
        ax[3].plot(t, np.cumsum(tr.cost) * tr.dt_s * f, **style)
    if trajs:
        ax[0].plot(trajs[0].t_s, trajs[0].p_req_w / 1e3, color="0.6", lw=0.6, label="P_req")
    ax[0].set_ylabel("P_gen [kW]")
    ax[1].set_ylabel("SOC [-]")
    ax[2].set_ylabel("T_gen [°C]")
    ax[3].set_ylabel(f"cumulative cost [{unit}]")
    ax[3].set_xlabel("time [s]")
    ax[0].legend(ncol=4, fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    return save(fig, file, title, dpi=90)


def gap_figure(df, file: Path) -> Path | None:
    """Bars of every policy's SOC-corrected gap to the DP; ``None`` (nothing drawn) when
    no policy has a gap."""
    d = df[df["policy"] != "dp"]
    if d.empty or d["gap_to_dp_pct"].isna().all():
        return None
    keys = d[["mission", "objective"]].drop_duplicates().values
    labels = [f"{m}\n{o}" for m, o in keys]
    pols = list(dict.fromkeys(d["policy"]))
    plt = pyplot()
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
    return save(fig, file, dpi=90)


def write_report(out: Path, df, trajs: dict, notes: dict[str, Any]) -> Path:
    """Write the figures and ``report.html`` into ``out``; returns the report's path.

    Args:
        out: the evaluation's folder (figures go into ``out/figures``).
        df: the results table, one row per run (``results.csv``).
        trajs: the trajectories of each (mission, objective), DP first where solved.
        notes: ``grid``, and optionally ``dp_failed``, ``failed``, ``tuned`` and
            ``offline`` (the policies that are not online results; ``notes.json``).
    """
    out = Path(out)
    figs = out / "figures"
    items = []
    for (mission, objective), runs in trajs.items():
        name = f"{mission}_{objective}.png"
        title = f"{mission} — {objective}"
        trajectories_figure(runs, figs / name, title)
        items.append((title, f"figures/{name}"))
    gaps = gap_figure(df, figs / "gaps.png")
    body = [
        "<h1>Online policies against the DP optimum</h1>",
        f"<p>DP reference grid: <code>{html.escape(notes.get('grid'))}</code>.</p>",
        f"<h2>Method</h2><p>{html.escape(METHOD)}</p>",
        "<h2>Leaderboard</h2>",
        f"<p>{html.escape(RANKING_RULE)}</p>",
        leaderboard_html(leaderboard(df)),
        "<h2>Results</h2>",
        html.table(df),
    ]
    if gaps is not None:
        body.append(html.image("figures/gaps.png", "gap to the DP, SOC-corrected", wide=True))
    failed = {**notes.get("dp_failed", {}), **notes.get("failed", {})}
    if failed:
        body += ["<h2>Runs that could not be made</h2>", html.bullets(failed)]
    if notes.get("tuned"):
        body += ["<h2>Per-mission tuning</h2>", html.bullets(notes["tuned"])]
    body.append("<h2>Trajectories</h2>")
    body += [html.image(src, title, wide=True) for title, src in items]
    return html.write_page(out / "report.html", "exms evaluation", body)
