"""How a learned policy's action r in [-1, 1] becomes the genset command.

Two maps, both centred on a charge-sustaining SOC feedback c (docs/modelling.md §10.6):

* ``residual``: P_gen = P_req + (r + c) · span, a residual on power following;
* ``equivalence``: the agent sets the equivalence factor of ECMS,
  s = s0 · g^(r + c), and the genset command is the one of least equivalent cost at that
  factor among the feasible ones (:class:`agents.policies.ecms.ECMS`), beyond the band
  (|c| ≥ 1) among those that do not move SOC further from the reference. ECMS's
  instantaneous minimization finds the genset's bang-bang optimum of a concave running
  cost (heat exergy, §7) by itself; the agent learns the price of charge, which varies
  slowly with the state and the demand ahead.

The feedback: c = (SOC_ref − SOC) / b(τ), with

* b(τ) = b_end + (b_start − b_end) · τ^p, τ the fraction of the mission remaining: where
  SOC has drifted b(τ) from SOC_ref the centre alone is ±1, so the band narrows from
  b_start to b_end at the end of the mission;
* SOC_ref = SOC_0 − k · ½ m v² / (Q_batt · OCV(SOC_0)): the charge the vehicle's kinetic
  energy brings back when it stops, a share k of it reaching the battery (a
  velocity-dependent SOC reference, after Ambühl and Guzzella, IEEE Trans. Veh. Technol.
  58(9), 2009). At a standstill SOC_ref = SOC_0; at speed it lies lower by what the stop
  will regenerate, so a mission that ends braking does not end above SOC_0.

One map drives training (:class:`MappedAction`) and evaluation
(:class:`agents.policies.rl.RLPolicy`): read from the hyperparameters' ``action_map``,
written to ``meta.json``'s and read back from it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import gymnasium as gym
import numpy as np

from agents.policies.interface import Policy, PolicyError, PolicyInput

__all__ = ["KINDS", "EquivalenceMap", "MapPolicy", "MappedAction", "ResidualMap", "SocFeedback",
           "from_hyperparams", "from_meta"]  # fmt: skip

KINDS = ("residual", "equivalence")
#: observation entries the feedback reads (exms_gym.env: speed third from last, τ last)
OBS_SPEED, OBS_REMAINING = -3, -1
#: the observation's speed normalization (exms_gym.env_missions.SPEED_BOUND_MPS)
SPEED_SCALE_MPS = 40.0


def _real(value: Any, what: str) -> float:
    if isinstance(value, bool):
        raise PolicyError(f"{what} must be a number; got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise PolicyError(f"{what} must be a number; got {value!r}") from None
    if not math.isfinite(x):
        raise PolicyError(f"{what} must be finite; got {value!r}")
    return x


@dataclass(frozen=True)
class SocFeedback:
    """The centre c of the module's docstring.

    Args:
        band: (b_start, b_end), b_start ≥ b_end > 0.
        exponent: p of b(τ) (> 0; 1 narrows the band linearly).
        kinetic_share: k of SOC_ref, in [0, 1] (0: SOC_ref = SOC_0).
    """

    band: tuple[float, float]
    exponent: float = 1.0
    kinetic_share: float = 0.0

    def __post_init__(self) -> None:
        try:
            b_start, b_end = (_real(x, "soc_feedback_band") for x in self.band)
        except (TypeError, ValueError):
            raise PolicyError(
                f"soc_feedback_band must be a pair (start, end); got {self.band!r}"
            ) from None
        if not (b_start >= b_end > 0.0):
            raise PolicyError(f"soc_feedback_band needs start >= end > 0; got {self.band!r}")
        object.__setattr__(self, "band", (b_start, b_end))
        p = _real(self.exponent, "soc_feedback_exponent")
        if not p > 0.0:
            raise PolicyError(f"soc_feedback_exponent must be positive; got {self.exponent}")
        object.__setattr__(self, "exponent", p)
        k = _real(self.kinetic_share, "soc_reference_kinetic_share")
        if not 0.0 <= k <= 1.0:
            raise PolicyError(f"soc_reference_kinetic_share must lie in [0, 1]; got {k}")
        object.__setattr__(self, "kinetic_share", k)

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any]) -> SocFeedback | None:
        band = m.get("soc_feedback_band")
        if band is None:
            return None
        return cls(
            band, m.get("soc_feedback_exponent", 1.0), m.get("soc_reference_kinetic_share", 0.0)
        )

    def record(self) -> dict[str, Any]:
        return {"soc_feedback_band": list(self.band), "soc_feedback_exponent": self.exponent,
                "soc_reference_kinetic_share": self.kinetic_share}  # fmt: skip

    def soc_reference(self, pt, soc_initial: float, speed_mps: float) -> float:
        """SOC_ref: SOC_0 less the share k of the kinetic energy's charge."""
        if self.kinetic_share == 0.0:
            return float(soc_initial)
        e_kin = 0.5 * float(pt.cfg.vehicle.mass_kg) * float(speed_mps) ** 2
        q_v = float(pt.battery.capacity_c) * float(pt.battery.ocv_pack_v(soc_initial))
        return float(soc_initial) - self.kinetic_share * e_kin / q_v

    def centre(self, pt, inp: PolicyInput, soc_initial: float) -> float:
        """c at this step, from its SOC and observation (speed, time remaining)."""
        if inp.obs is None:
            raise PolicyError("the SOC feedback needs the environment's observation")
        b_start, b_end = self.band
        tau = min(max(float(inp.obs[OBS_REMAINING]), 0.0), 1.0)
        b = b_end + (b_start - b_end) * tau**self.exponent
        ref = self.soc_reference(pt, soc_initial, float(inp.obs[OBS_SPEED]) * SPEED_SCALE_MPS)
        return (ref - float(inp.soc)) / b


def _r(residual) -> float:
    return float(np.asarray(residual, dtype=float).reshape(-1)[0])


def _centre(feedback: SocFeedback | None, pt, inp: PolicyInput, soc_initial: float) -> float:
    """c of ``feedback`` at this step (0 without one)."""
    return 0.0 if feedback is None else feedback.centre(pt, inp, soc_initial)


@dataclass(frozen=True)
class ResidualMap:
    """P_gen = P_req + (r + c) · span_w, clipped into [P_gen,min, P_gen,max].

    Args:
        span_w: the span of r = ±1, W (> 0).
        feedback: the centre c, or ``None`` (c = 0: a residual on power following).
    """

    span_w: float
    feedback: SocFeedback | None = None
    kind: str = field(default="residual", init=False)

    def __post_init__(self) -> None:
        span = _real(self.span_w, "residual span")
        if not span > 0.0:
            raise PolicyError(f"residual span must be positive; got {self.span_w} W")
        object.__setattr__(self, "span_w", span)

    def record(self) -> dict[str, Any]:
        fb = self.feedback.record() if self.feedback else {}
        return {"kind": self.kind, "span_kw": self.span_w / 1e3, **fb}

    def action(self, pt, inp: PolicyInput, soc_initial: float, residual) -> np.ndarray:
        r = _r(residual) + _centre(self.feedback, pt, inp, soc_initial)
        amap = pt.action_map
        a = float(amap.action(amap.residual_p_gen(r, inp.p_req_w, self.span_w)))
        return np.array([min(max(a, -1.0), 1.0)], dtype=np.float32)


@dataclass(frozen=True)
class EquivalenceMap:
    """The genset command of least equivalent cost at s = s0 · gain^(r + c).

    Args:
        s0: the factor at r + c = 0 (> 0): the objective's ECMS factor
            (``configs/agents/aecms.yaml``'s ``s0`` when the hyperparameters leave it out).
        gain: the factor's ratio per unit of r + c (> 1).
        feedback: the centre c, or ``None``.
        step_w: ECMS's candidate step, W.
    """

    s0: float
    gain: float
    feedback: SocFeedback | None = None
    step_w: float = 1000.0
    kind: str = field(default="equivalence", init=False)

    def __post_init__(self) -> None:
        for name, low in (("s0", 0.0), ("gain", 1.0), ("step_w", 0.0)):
            x = _real(getattr(self, name), f"equivalence {name}")
            if not x > low:
                raise PolicyError(f"equivalence {name} must be > {low:g}; got {x}")
            object.__setattr__(self, name, x)

    def record(self) -> dict[str, Any]:
        fb = self.feedback.record() if self.feedback else {}
        return {"kind": self.kind, "s0": self.s0, "gain": self.gain, "step_w": self.step_w, **fb}

    def factor(self, pt, inp: PolicyInput, soc_initial: float, residual) -> float:
        return self._factor(_r(residual), _centre(self.feedback, pt, inp, soc_initial))

    def _factor(self, r: float, c: float) -> float:
        return self.s0 * self.gain ** (r + c)

    def action(self, pt, inp: PolicyInput, soc_initial: float, residual) -> np.ndarray:
        """ECMS's command at the factor; beyond the band (|c| ≥ 1) only among the commands
        that do not move SOC further from the reference (P_gen ≥ P_req below it, ≤ above),
        where any is feasible: the residual map's guarantee, whatever the agent does."""
        from agents.policies.candidates import command_action

        c = _centre(self.feedback, pt, inp, soc_initial)
        s = self._factor(_r(residual), c)
        lo = inp.p_req_w if c >= 1.0 else -np.inf
        hi = inp.p_req_w if c <= -1.0 else np.inf
        return command_action(pt, _ecms(pt, self.step_w).choose(inp, s, lo, hi))


@lru_cache(maxsize=16)
def _ecms(pt, step_w: float):
    from agents.policies.ecms import ECMS

    return ECMS(pt, s=1.0, step_w=step_w)


ActionMap = ResidualMap | EquivalenceMap


def from_hyperparams(hp: Mapping[str, Any], objective: str) -> ActionMap | None:
    """The map of a hyperparameter set's ``action_map`` mapping, or ``None`` when it has
    none (the agent then acts on the environment's absolute action)."""
    m = hp.get("action_map")
    if m is None:
        return None
    if not isinstance(m, Mapping):
        raise PolicyError(f"action_map must be a mapping; got {m!r}")
    m = dict(m)
    if "s0" not in m and m.get("kind") == "equivalence":
        from agents.policies.ecms import load_aecms_params

        m["s0"] = load_aecms_params(objective)["s0"]
    return _build(m)


def from_meta(meta: Mapping[str, Any]) -> ActionMap | None:
    """The map a ``meta.json`` records (``action_map``), or ``None`` where it has none."""
    m = meta.get("action_map")
    return None if m is None else _build(dict(m))


_KEYS = {
    "residual": {"kind", "span_kw", "soc_feedback_band", "soc_feedback_exponent",
                 "soc_reference_kinetic_share"},
    "equivalence": {"kind", "s0", "gain", "step_w", "soc_feedback_band",
                    "soc_feedback_exponent", "soc_reference_kinetic_share"},
}  # fmt: skip


def _build(m: dict[str, Any]) -> ActionMap:
    kind = m.get("kind")
    if kind not in KINDS:
        raise PolicyError(f"action_map kind must be one of {', '.join(KINDS)}; got {kind!r}")
    unknown = sorted(set(m) - _KEYS[kind])
    if unknown:
        raise PolicyError(f"action_map ({kind}): unknown keys {', '.join(unknown)}")
    fb = SocFeedback.from_mapping(m)
    if kind == "residual":
        if "span_kw" not in m:
            raise PolicyError("action_map (residual) needs span_kw")
        return ResidualMap(_real(m["span_kw"], "span_kw") * 1e3, fb)
    for key in ("s0", "gain"):
        if key not in m:
            raise PolicyError(f"action_map (equivalence) needs {key}")
    return EquivalenceMap(m["s0"], m["gain"], fb, m.get("step_w", 1000.0))


class MappedAction(gym.Wrapper):
    """Training wrapper: the agent's action is the r of an action map."""

    def __init__(self, env, amap: ActionMap):
        super().__init__(env)
        self.amap = amap
        self._inp: PolicyInput | None = None
        self._soc0 = 0.0

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        u: Any = self.env.unwrapped  # an ExergyHEVEnv
        self._soc0 = float(info["soc_initial"])
        self._inp = PolicyInput(0, 0.0, float(info["soc"]), float(info["t_gen_c"]), u.p_req_w,
                                1.0, obs)  # fmt: skip
        return obs, info

    def step(self, action):
        u: Any = self.env.unwrapped  # an ExergyHEVEnv
        if self._inp is None:
            raise PolicyError("MappedAction: step before reset")
        out = self.env.step(self.amap.action(u.pt, self._inp, self._soc0, action))
        obs, info, k = out[0], out[4], self._inp.k + 1
        if not out[2]:
            self._inp = PolicyInput(k, float(k), float(info["soc"]), float(info["t_gen_c"]),
                                    u.p_req_w, 1.0, obs)  # fmt: skip
        return out


class MapPolicy(Policy):
    """An action map with the agent's action held at r = 0: where a learned policy starts
    from, and so the baseline that tells what its learning adds (``rl_prior`` in
    ``exms evaluate``, the map of the shipped PPO model of the objective)."""

    name = "rl_prior"

    def __init__(self, pt, amap: ActionMap):
        self.pt, self.objective, self.amap = pt, pt.objective, amap
        self._soc0: float | None = None

    def reset(self, *, seed: int | None = None) -> None:
        self._soc0 = None

    def act(self, inp: PolicyInput) -> np.ndarray:
        if inp.k == 0 or self._soc0 is None:
            self._soc0 = float(inp.soc)
        return self.amap.action(self.pt, inp, self._soc0, np.zeros(1))

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "action_map": self.amap.record()}
