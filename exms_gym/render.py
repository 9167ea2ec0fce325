"""The dashboard of ``ExergyHEV-v0``: power split, SOC, T_gen and cumulative cost.

A callback object, not code inside ``step()``: the environment hands it each step's
``info`` (:meth:`Dashboard.record`, a few array writes) and asks for a frame on
``render()`` (:meth:`Dashboard.draw`, matplotlib on the Agg canvas for ``rgb_array``,
a window for ``human``). Without a display (a non-interactive matplotlib backend, as on a
cluster node) ``human`` warns once and draws off-screen: ``render()`` then returns
``None`` as it does with a window, so that checkers and scripts run headless.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from exms_gym.objectives import cost_unit

__all__ = ["Dashboard"]

_FIELDS = ("p_req_w", "p_gen_w", "p_batt_w", "soc", "t_gen_c", "cum_cost")
_NON_INTERACTIVE = ("agg", "pdf", "svg", "ps", "cairo", "pgf", "template")


class Dashboard:
    """Histories of one episode and their figure (4 panels, ``width_px`` × ``height_px``)."""

    def __init__(self, env, human: bool = False, width_px: int = 640, height_px: int = 480):
        import matplotlib

        backend = matplotlib.get_backend().lower()
        window = human and backend not in _NON_INTERACTIVE
        if human and not window:
            warnings.warn(
                f"render_mode='human' has no display (matplotlib backend {backend!r}): the "
                "dashboard is drawn off-screen; use render_mode='rgb_array' for its frames",
                stacklevel=3,
            )
        self.env = env
        self.human = human
        self._window = window  # a human dashboard with a window to draw in
        self.width_px, self.height_px = width_px, height_px
        n = int(env.core.mission_steps.max())
        self._hist = np.full((len(_FIELDS), n), np.nan)
        self._n = 0
        self._fig: Any = None

    def reset(self) -> None:
        self._hist[:] = np.nan
        self._n = 0

    def record(self, info: dict) -> None:
        if self._n < self._hist.shape[1]:
            for j, key in enumerate(_FIELDS):
                self._hist[j, self._n] = info[key]
            self._n += 1

    def _figure(self):
        if self._fig is None:
            if self._window:
                import matplotlib.pyplot as plt

                self._fig = plt.figure(figsize=(self.width_px / 100, self.height_px / 100))
            else:
                from matplotlib.backends.backend_agg import FigureCanvasAgg
                from matplotlib.figure import Figure

                self._fig = Figure(figsize=(self.width_px / 100, self.height_px / 100), dpi=100)
                FigureCanvasAgg(self._fig)
        return self._fig

    def draw(self):
        fig = self._figure()
        fig.clear()
        h = self._hist[:, : self._n]
        t = np.arange(self._n)
        ax = fig.subplots(2, 2, sharex=True)
        ax[0, 0].plot(t, h[0] / 1e3, label="P_req")
        ax[0, 0].plot(t, h[1] / 1e3, label="P_gen")
        ax[0, 0].plot(t, h[2] / 1e3, label="P_batt")
        ax[0, 0].set_ylabel("power (kW)")
        ax[0, 0].legend(loc="upper right", fontsize=6)
        ax[0, 1].plot(t, h[3])
        ax[0, 1].set_ylabel("SOC (-)")
        ax[1, 0].plot(t, h[4])
        ax[1, 0].set_ylabel("T_gen (°C)")
        ax[1, 0].set_xlabel("t (s)")
        unit = cost_unit(self.env.core.objective)[1]
        ax[1, 1].plot(t, h[5])
        ax[1, 1].set_ylabel(f"cumulative {self.env.core.objective} ({unit})")
        ax[1, 1].set_xlabel("t (s)")
        fig.tight_layout()
        if self._window:
            import matplotlib.pyplot as plt

            plt.pause(1.0 / self.env.metadata["render_fps"])
            return None
        fig.canvas.draw()
        if self.human:  # off-screen: drawn, nothing returned
            return None
        rgba = np.asarray(fig.canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[..., :3])

    def close(self) -> None:
        if self._fig is not None and self._window:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
        self._fig = None
