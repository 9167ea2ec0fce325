"""The residual action of the learned policies: one map from the agent's r to the command.

A learned policy commands P_gen = P_req + (r + c) · span, r in [-1, 1] its action and c a
charge-sustaining centre, the SOC feedback (SOC_ref − SOC) / b(τ) (docs/modelling.md
§10.6):

* b(τ) = b_end + (b_start − b_end) · τ^p, τ the fraction of the mission remaining: where
  SOC has drifted b(τ) from SOC_ref the centre alone is ±1 and no residual holds the
  genset off charge-sustaining, so the band b narrows from b_start to b_end at the end;
* SOC_ref = SOC_0 − k · ½ m v² / (Q_batt · OCV(SOC_0)): the charge the vehicle's kinetic
  energy brings back when it stops, a share k of it reaching the battery (a
  velocity-dependent SOC reference, after Ambühl and Guzzella, IEEE Trans. Veh. Technol.
  58(9), 2009). At a standstill SOC_ref = SOC_0; at speed it lies lower by what the
  stop will regenerate, so a mission that ends braking does not end above SOC_0.

The same :class:`ResidualMap` drives training (:class:`ResidualAction`) and evaluation
(:class:`agents.policies.rl.RLPolicy`), read from the hyperparameters and written to, then
read back from, ``meta.json``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from agents.policies.interface import PolicyError

__all__ = ["ResidualAction", "ResidualMap"]

#: observation entries the map reads (exms_gym.env: SOC first, speed third from last, τ last)
OBS_SOC, OBS_SPEED, OBS_REMAINING = 0, -3, -1
#: the observation's speed normalization (exms_gym.env_missions.SPEED_BOUND_MPS)
SPEED_SCALE_MPS = 40.0


def _real(value: Any, what: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise PolicyError(f"{what} must be a number; got {value!r}") from None
    if not math.isfinite(x):
        raise PolicyError(f"{what} must be finite; got {value!r}")
    return x


@dataclass(frozen=True)
class ResidualMap:
    """P_gen = P_req + (r + c) · span_w, c the SOC feedback of the module's docstring.

    Args:
        span_w: the span of r = ±1, W (> 0).
        band: (b_start, b_end) with b_start ≥ b_end > 0, or ``None`` for no feedback (c = 0).
        band_exponent: p of b(τ) (> 0; 1 narrows the band linearly).
        kinetic_share: k of SOC_ref, in [0, 1] (0: SOC_ref = SOC_0).
    """

    span_w: float
    band: tuple[float, float] | None = None
    band_exponent: float = 1.0
    kinetic_share: float = 0.0

    def __post_init__(self) -> None:
        span = _real(self.span_w, "residual span")
        if not span > 0.0:
            raise PolicyError(f"residual span must be positive; got {self.span_w} W")
        object.__setattr__(self, "span_w", span)
        object.__setattr__(self, "band", _check_band(self.band))
        p = _real(self.band_exponent, "soc_feedback_exponent")
        if not p > 0.0:
            raise PolicyError(f"soc_feedback_exponent must be positive; got {self.band_exponent}")
        object.__setattr__(self, "band_exponent", p)
        k = _real(self.kinetic_share, "soc_reference_kinetic_share")
        if not 0.0 <= k <= 1.0:
            raise PolicyError(f"soc_reference_kinetic_share must lie in [0, 1]; got {k}")
        object.__setattr__(self, "kinetic_share", k)

    # --- where a map comes from and goes to ----------------------------------------------
    @classmethod
    def from_hyperparams(cls, hp: Mapping[str, Any]) -> ResidualMap | None:
        """The map of a hyperparameter set (``residual_span_kw`` and the ``soc_*`` keys),
        or ``None`` when it sets no span (the agent then acts on the absolute action)."""
        span = hp.get("residual_span_kw")
        if not span:
            return None
        return cls(
            span_w=_real(span, "residual_span_kw") * 1e3,
            band=hp.get("soc_feedback_band"),
            band_exponent=hp.get("soc_feedback_exponent", 1.0),
            kinetic_share=hp.get("soc_reference_kinetic_share", 0.0),
        )

    @classmethod
    def from_meta(cls, meta: Mapping[str, Any]) -> ResidualMap | None:
        """The map a ``meta.json`` records (:meth:`record`); models saved before the
        exponent and the kinetic reference existed read p = 1 and k = 0, as trained."""
        span = meta.get("residual_span_w")
        if not span:
            return None
        return cls(
            span_w=span,
            band=meta.get("soc_feedback_band"),
            band_exponent=meta.get("soc_feedback_exponent", 1.0),
            kinetic_share=meta.get("soc_reference_kinetic_share", 0.0),
        )

    def record(self) -> dict[str, Any]:
        """The ``meta.json`` keys of this map."""
        return {
            "residual_span_w": self.span_w,
            "soc_feedback_band": list(self.band) if self.band else None,
            "soc_feedback_exponent": self.band_exponent,
            "soc_reference_kinetic_share": self.kinetic_share,
        }

    # --- the map ---------------------------------------------------------------------------
    def soc_reference(self, pt, soc_initial: float, speed_mps: float) -> float:
        """SOC_ref: SOC_0 less the share k of the kinetic energy's charge."""
        if self.kinetic_share == 0.0:
            return float(soc_initial)
        e_kin = 0.5 * float(pt.cfg.vehicle.mass_kg) * float(speed_mps) ** 2
        q_v = float(pt.battery.capacity_c) * float(pt.battery.ocv_pack_v(soc_initial))
        return float(soc_initial) - self.kinetic_share * e_kin / q_v

    def centre(self, pt, obs, soc_initial: float) -> float:
        """c, the feedback in units of the span, from the observation and SOC_0."""
        if self.band is None:
            return 0.0
        b_start, b_end = self.band
        tau = min(max(float(obs[OBS_REMAINING]), 0.0), 1.0)
        b = b_end + (b_start - b_end) * tau**self.band_exponent
        ref = self.soc_reference(pt, soc_initial, float(obs[OBS_SPEED]) * SPEED_SCALE_MPS)
        return (ref - float(obs[OBS_SOC])) / b

    def action(self, pt, obs, soc_initial: float, p_req_w: float, residual) -> np.ndarray:
        """The environment's action for the agent's residual r at this observation; the
        command is clipped into [P_gen,min, P_gen,max], the genset's range."""
        r = float(np.asarray(residual, dtype=float).reshape(-1)[0])
        r += self.centre(pt, obs, soc_initial)
        amap = pt.action_map
        a = float(amap.action(amap.residual_p_gen(r, p_req_w, self.span_w)))
        return np.array([min(max(a, -1.0), 1.0)], dtype=np.float32)


def _check_band(band) -> tuple[float, float] | None:
    """``None`` or a (b_start, b_end) pair with b_start >= b_end > 0, as floats."""
    if band is None:
        return None
    try:
        b_start, b_end = (float(x) for x in band)
    except (TypeError, ValueError):
        raise PolicyError(f"soc_feedback_band must be a pair (start, end); got {band!r}") from None
    if not (b_start >= b_end > 0.0):
        raise PolicyError(f"soc_feedback_band needs start >= end > 0; got {band!r}")
    return (b_start, b_end)


class ResidualAction(gym.Wrapper):
    """Training wrapper: the agent's action is the residual r of a :class:`ResidualMap`."""

    def __init__(self, env, rmap: ResidualMap):
        super().__init__(env)
        self.rmap = rmap
        self._obs: np.ndarray | None = None
        self._soc0 = 0.0

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs, self._soc0 = obs, float(info["soc_initial"])
        return obs, info

    def step(self, action):
        u: Any = self.env.unwrapped  # an ExergyHEVEnv
        if self._obs is None:
            raise PolicyError("ResidualAction: step before reset")
        out = self.env.step(self.rmap.action(u.pt, self._obs, self._soc0, u.p_req_w, action))
        self._obs = out[0]
        return out
