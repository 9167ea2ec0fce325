"""Kernel ``"auto"``: the faster of the two vector kernels, measured on the solve itself.

The lane kernel (:mod:`dp_benchmark.lanes`) and the stencil kernel
(:func:`dp_benchmark.kernels.stage_kernel_stencil`) give the same cost-to-go and policy to
the bit (``tests/test_dp_lanes.py``), under the same condition (every feasible next
temperature within one cell). Which one is faster depends on the processor and on the
stage (the measurements are in docs/modelling.md §9.7), so ``"auto"`` keeps timing both.

Only stages whose reachable box holds at least :data:`MIN_BOX_SHARE` of the largest box's
states are timed, from the start of the stage's work (its viable T_gen bound) to the end
of its kernel, per evaluation. The first of them alternate between the kernels until each
has :data:`TRIALS` times; the faster then runs the rest, every stage of it timed, while
every :data:`RECHECK`-th stage runs on the other one. A kernel's speed is its fastest of
its last :data:`TRIALS` times (a stage slowed by another process says nothing of the
kernel), and the kernel with the faster speed is chosen again after every time. Stages
too small to be timed run on the kernel chosen so far (the lanes before any choice). The
choice cannot change a result, only the time it takes.
"""

from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["CANDIDATES", "MIN_BOX_SHARE", "RECHECK", "TRIALS", "AutoKernel"]

#: the kernels ``"auto"`` chooses between; the first runs the stages before any choice
CANDIDATES = ("lanes", "numba")
#: the times that make a kernel's speed (its last ones)
TRIALS = 3
#: once chosen, every RECHECK-th stage (stage index k a multiple of it) runs the other kernel
RECHECK = 60
#: a timed stage's box holds at least this share of the largest box's states
MIN_BOX_SHARE = 0.5


class AutoKernel:
    """The kernel of each stage under ``"auto"`` and the times that choose it.

    Args:
        box: the reachable box of each stage 0..n−1, rows (i0, i1, j0, j1, ...) as in
            :func:`dp_benchmark.reachability.reachable_box` (without its terminal row).
    """

    def __init__(self, box: np.ndarray):
        box = np.asarray(box)
        area = np.maximum(box[:, 1] - box[:, 0], 0) * np.maximum(box[:, 3] - box[:, 2], 0)
        self._large = area >= MIN_BOX_SHARE * max(int(area.max(initial=0)), 1)
        self._times: dict[str, deque[float]] = {c: deque(maxlen=TRIALS) for c in CANDIDATES}
        self._stages = dict.fromkeys(CANDIDATES, 0)
        self.chosen: str | None = None

    def _other(self) -> str:
        return next(c for c in CANDIDATES if c != self.chosen)

    def _recheck(self, k: int) -> bool:
        return self.chosen is not None and k % RECHECK == 0 and bool(self._large[k])

    def needs(self, k: int) -> tuple[str, ...]:
        """The kernels whose coefficients stage ``k`` needs (asked before the stage after
        it has run: both wherever the choice may be other than the present one)."""
        if self.chosen is None or self._recheck(k):
            return CANDIDATES
        return (self.chosen,)

    def kernel_at(self, k: int, have: tuple[str, ...]) -> tuple[str, bool]:
        """(the kernel to run stage ``k`` on, whether its time is to be recorded), of the
        kernels in ``have`` (those that apply to the stage, their coefficients ready)."""
        if not have:
            return CANDIDATES[0], False  # neither applies: the gather kernel runs
        timed = bool(self._large[k])
        if self.chosen is None:
            if timed and len(have) == len(CANDIDATES):  # the kernel with fewer times first
                return min(CANDIDATES, key=lambda c: len(self._times[c])), True
            return have[0], False
        if self._recheck(k) and self._other() in have:
            return self._other(), True
        if self.chosen in have:
            return self.chosen, timed
        return have[0], False

    def record(self, name: str, seconds: float, evaluations: int) -> None:
        """A timed stage; once each kernel has :data:`TRIALS` times, the faster is chosen."""
        self._times[name].append(seconds / max(evaluations, 1))
        self._stages[name] += 1
        if all(len(t) == TRIALS for t in self._times.values()):
            self.chosen = min(CANDIDATES, key=lambda c: min(self._times[c]))

    def result(self) -> str:
        """The kernel that ran the most timed stages (the first candidate if none was
        timed)."""
        return max(CANDIDATES, key=lambda c: self._stages[c])

    def timings(self) -> dict[str, float]:
        """Each timed kernel's speed (ns per evaluation) and number of timed stages."""
        out: dict[str, float] = {}
        for name, t in self._times.items():
            if t:
                out[f"auto_{name}_ns_per_evaluation"] = 1e9 * min(t)
                out[f"auto_{name}_timed_stages"] = float(self._stages[name])
        return out
