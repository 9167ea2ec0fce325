"""The mission figure (the paper's Fig. 13): speed, grade, and the power at the wheels
and on the bus over time."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from agents.reports.plotting import pyplot, save

__all__ = ["mission_figure"]


def mission_figure(mission: Any, cfg: Any, path: str | Path) -> Path:
    """Draw ``mission`` (an :class:`exms_gym.missions.Mission`) for the vehicle ``cfg``.

    The bus demand P_req (Eq. 1) is drawn where the vehicle can drive the mission; the
    wheel power always. Returns ``path``.
    """
    from exms_gym.demand import compute_demand, wheel_steps
    from exms_gym.missions import MissionInfeasibleError

    t_min = mission.time_s / 60.0
    fig, ax = pyplot().subplots(3, 1, figsize=(8, 7), sharex=True)
    ax[0].plot(t_min, mission.speed_mps * 3.6)
    ax[0].set_ylabel("speed [km/h]")
    ax[1].plot(t_min, mission.grade * 100.0)
    ax[1].set_ylabel("grade [%]")
    _, _, _, p_wheel = wheel_steps(mission, cfg.vehicle)
    t_step = mission.time_s[:-1] / 60.0
    ax[2].plot(t_step, p_wheel / 1e3, label="$P_w$ (wheels)")
    try:
        d = compute_demand(mission, cfg)
        ax[2].plot(t_step, d.p_req_w / 1e3, label="$P_{req}$ (bus, Eq. 1)", alpha=0.8)
    except MissionInfeasibleError:
        pass
    ax[2].axhline(0.0, color="k", lw=0.5)
    ax[2].set_ylabel("power [kW]")
    ax[2].set_xlabel("time [min]")
    ax[2].legend(loc="best")
    for a in ax:
        a.grid(True, alpha=0.3)
    return save(fig, path, f"{mission.name}: {mission.distance_m / 1e3:.1f} km", dpi=120)
