"""Wall time of an evaluation run one after another against the same runs as Ray tasks.

Prints the wall time of ``exms evaluate``'s work (:func:`agents.evaluate.evaluate`, no
figures) over the three Munson missions and three objectives with the policies below, the
DP references cached by a warm-up first: once in this process (``workers=1``), once on a
local Ray of this machine's cores (``workers=N``, its start included), and the ratio. One
run of each: an evaluation takes minutes. The results of the two are compared too (they
must agree to the bit but for the times).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

MISSIONS = ["munson", "munson-slope", "munson-slope-aux40"]
OBJECTIVES = ["fuel", "exergy_destruction", "heat_exergy"]
POLICIES = ["dp", "thermostat", "power_follower", "ecms", "aecms", "mpc", "ppo", "rl_prior"]


def _timed(out: Path, workers: int):
    from agents.evaluate import evaluate

    t0 = time.perf_counter()
    df = evaluate(POLICIES, MISSIONS, OBJECTIVES, out, grid="quick", figures=False,
                  progress=False, workers=workers)  # fmt: skip
    return time.perf_counter() - t0, df


def main() -> None:
    from agents.evaluate import evaluate

    n = os.cpu_count() or 1
    with tempfile.TemporaryDirectory(prefix="exms-bench-evaluate-") as tmp:
        # the DP references, solved once and cached
        evaluate(["dp"], MISSIONS, OBJECTIVES, Path(tmp) / "warm", grid="quick",
                 figures=False, progress=False)  # fmt: skip
        runs = len(MISSIONS) * len(OBJECTIVES) * len(POLICIES)
        print(f"{runs} runs ({', '.join(POLICIES)}) on {', '.join(MISSIONS)} x "
              f"{len(OBJECTIVES)} objectives, quick grid, DP references cached:")  # fmt: skip
        one, a = _timed(Path(tmp) / "one", 1)
        print(f"  one after another, in this process: {one:.1f} s")
        many, b = _timed(Path(tmp) / "ray", n)
        print(f"  {n} at once, as Ray tasks (Ray's start included): {many:.1f} s, "
              f"{one / many:.2f}x")  # fmt: skip
        times = ["wall_time_s", "ms_per_step"]
        same = a.drop(columns=times).equals(b.drop(columns=times))
        print(f"  the two give the same results: {same}")


if __name__ == "__main__":
    main()
