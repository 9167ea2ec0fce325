"""The action of ``ExergyHEV-v0`` and the powers it stands for: one map, one replay path.

Home of the map between the action a ∈ [−1, 1], the genset power command P_gen and the
battery power P_batt (Eq. 1, P_batt = P_req − P_gen), and of the residual map of the
learned policies. The environment, the policies and the RL wrappers all call these
functions; the environment's kernel takes P_batt, the DP's control.

    P_gen = P_gen,min + (a + 1)/2 · (P_gen,max − P_gen,min)
    a     = 2 (P_gen − P_gen,min)/(P_gen,max − P_gen,min) − 1
    P_gen = clip(P_req + r · span, P_gen,min, P_gen,max)        (residual r ∈ [−1, 1])

:func:`replay_p_batt` runs a whole P_batt sequence (e.g. the DP's optimum) through an
environment, step by step, and returns what each step reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple, TypeGuard

import numpy as np

__all__ = [
    "ACTION_TOL",
    "ActionMap",
    "Replay",
    "check_action",
    "is_real",
    "is_real_array",
    "replay_p_batt",
]

#: how far past [−1, 1] an action may lie and still be accepted (then clipped): float32
#: round-off of a computed action
ACTION_TOL = 1e-6


class ActionMap(NamedTuple):
    """The genset's command range; every conversion of the action goes through it."""

    p_gen_min_w: float
    p_gen_max_w: float

    def p_gen(self, action):
        """Genset power command [W] of an action (scalar or array)."""
        if not isinstance(action, float):
            action = np.asarray(action, dtype=np.float64)
        return self.p_gen_min_w + 0.5 * (action + 1.0) * (self.p_gen_max_w - self.p_gen_min_w)

    def action(self, p_gen_w):
        """The action that commands ``p_gen_w`` (unclipped: beyond [−1, 1] outside the range)."""
        if not isinstance(p_gen_w, float):
            p_gen_w = np.asarray(p_gen_w, dtype=np.float64)
        return 2.0 * (p_gen_w - self.p_gen_min_w) / (self.p_gen_max_w - self.p_gen_min_w) - 1.0

    def p_batt(self, action, p_req_w):
        """Battery power [W] of an action at demand ``p_req_w`` (Eq. 1)."""
        return p_req_w - self.p_gen(action)

    def action_of_p_batt(self, p_batt_w, p_req_w):
        """The action whose genset command leaves ``p_batt_w`` to the battery (unclipped)."""
        return self.action(p_req_w - p_batt_w)

    def residual_p_gen(self, residual, p_req_w, span_w: float):
        """The residual map: P_gen = P_req + r · span, clipped into the genset's range."""
        return np.minimum(np.maximum(p_req_w + residual * span_w, self.p_gen_min_w),
                          self.p_gen_max_w)  # fmt: skip


def is_real(value: Any) -> TypeGuard[int | float | np.integer | np.floating]:
    """Whether ``value`` is one real number: a Python or numpy int or float, not a bool."""
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )


def is_real_array(values: Any) -> bool:
    """Whether ``values`` holds real numbers only: a numpy integer or float dtype, or
    Python ints and floats (no bool, complex, text or object; not ragged)."""
    try:
        return np.asarray(values).dtype.kind in "iuf"
    except ValueError:  # a ragged sequence
        return False


def check_action(action: Any) -> float:
    """The action as a float in [−1, 1]; NaN, infinite or out-of-range values raise, as do
    a bool, a complex number, text, or more than one number.

    Raises:
        ValueError: naming the action and the space.
    """
    if isinstance(action, np.ndarray):  # the common case first: it runs at every step
        ok = action.size == 1 and action.dtype.kind in "iuf"
        a = float(action.item()) if ok else math.nan
    elif is_real(action):
        ok, a = True, float(action)
    else:
        ok = is_real_array(action) and np.size(action) == 1
        a = float(np.asarray(action).item()) if ok else math.nan
    if not ok:
        raise ValueError(f"action must be one real number in [-1, 1], got {action!r}")
    if not math.isfinite(a):
        raise ValueError(f"action must be finite, got {a}")
    if a < -1.0 - ACTION_TOL or a > 1.0 + ACTION_TOL:
        raise ValueError(f"action {a} is outside the action space [-1, 1]")
    return min(max(a, -1.0), 1.0)


@dataclass
class Replay:
    """What an environment reported over a replayed P_batt sequence."""

    start_info: dict[str, Any]
    infos: list[dict[str, Any]] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    terminated: bool = False

    @property
    def total_reward(self) -> float:
        return float(sum(self.rewards))


def replay_p_batt(env: Any, p_batt_w: Any, *, seed: int | None = None) -> Replay:
    """Reset ``env`` (an ``ExergyHEV-v0``, wrapped or not) and step it with the battery
    powers ``p_batt_w`` [W], one per step, instead of actions.

    The environment applies them as it applies the battery power of an action: the same
    kernel, the same nearest-feasible rule, the same reward.

    Raises:
        ValueError: if a power is not finite, or the sequence is longer than the mission.
    """
    seq = np.asarray(p_batt_w, dtype=np.float64).reshape(-1)
    if not np.isfinite(seq).all():
        k = int(np.flatnonzero(~np.isfinite(seq))[0])
        raise ValueError(f"p_batt_w[{k}] = {seq[k]} is not finite")
    base = env.unwrapped
    _, info = env.reset(seed=seed)
    out = Replay(start_info=info)
    for k, p in enumerate(seq):
        if out.terminated:
            raise ValueError(f"the mission ended after {k} steps; p_batt_w has {seq.size}")
        _, reward, terminated, _, info = base.step_p_batt(float(p))
        out.infos.append(info)
        out.rewards.append(float(reward))
        out.terminated = bool(terminated)
    return out
