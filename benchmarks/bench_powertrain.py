"""Genset maps (cold build vs warm load) and powertrain throughput, each against a baseline
doing the same work in the same process, best of three runs.

- maps: building the maps and writing the cache file, against reading that file back
  (the two paths of :func:`exms_gym.maps.load_maps` without its in-memory copy);
- powertrain: :meth:`Powertrain.step` on N points at once against N calls of the compiled
  :meth:`Powertrain.step_scalar` on the same points (points per second, a speed-up); then
  ``step()`` called once per point, a separate line: the cost of the numpy API's Python
  overhead per call, not a speed-up of the kernel.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numba
import numpy as np

from benchmarks.timing import best_of, rate

N_POINTS = 200_000  # points of the grid and calls of step_scalar
N_PYTHON = 5_000  # per-point calls of step() (tens of microseconds each)
REPEAT = 3


@numba.njit
def _no_work(soc, t_gen_c, p_batt_w, p_req_w, dt_s, battery, genset):
    """Takes :func:`exms_gym.kernels.step_elem`'s arguments and does nothing: the cost of
    calling a compiled function with them from Python."""
    return soc


def bench_maps(cfg) -> dict[str, float]:
    from exms_gym.maps import GensetMaps, build_maps

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "genset_maps.npz"
        holder: dict = {}

        def cold():
            holder["maps"] = build_maps(cfg)
            holder["maps"].save(path)

        cold_s = best_of(cold, REPEAT)
        GensetMaps.load(path)
        warm_s = best_of(lambda: GensetMaps.load(path), REPEAT)
    return {"cold_s": cold_s, "warm_s": warm_s, "maps": holder["maps"]}


def _points(n: int):
    rng = np.random.default_rng(0)
    return (rng.uniform(0.4, 0.8, n), rng.uniform(25.0, 130.0, n),
            rng.uniform(-60e3, 60e3, n), rng.uniform(-50e3, 250e3, n))  # fmt: skip


def bench_step(pt, n: int = N_POINTS, n_python: int = N_PYTHON) -> dict[str, float]:
    soc, tg, pb, pr = _points(n)
    rows = list(zip(soc.tolist(), tg.tolist(), pb.tolist(), pr.tolist(), strict=True))
    grid_out = pt.step(soc, tg, pb, pr)
    scalar = pt.step_scalar
    # the two do the same arithmetic: compare the next states before timing them
    s_soc = np.array([scalar(*r).soc_next for r in rows[:1000]])
    s_t = np.array([scalar(*r).t_gen_next_c for r in rows[:1000]])
    same = bool(np.array_equal(s_soc, grid_out.soc_next[:1000]) and
                np.array_equal(s_t, grid_out.t_gen_next_c[:1000]))  # fmt: skip

    def scalar_loop():
        for r in rows:
            scalar(*r)

    def python_loop():
        for r in rows[:n_python]:
            pt.step(*r)

    kp = pt.kernel_params

    def call_loop():
        for r in rows:
            _no_work(*r, 1.0, kp.battery, kp.genset)

    grid_s = best_of(lambda: pt.step(soc, tg, pb, pr), REPEAT)
    scalar_s = best_of(scalar_loop, REPEAT)
    call_loop()
    call_s = best_of(call_loop, REPEAT)
    python_loop()
    python_s = best_of(python_loop, REPEAT)
    return {"n": n, "n_python": n_python, "grid_s": grid_s, "scalar_s": scalar_s,
            "python_s": python_s, "call_s": call_s, "same": same}  # fmt: skip


def main() -> None:
    from exms_gym.config import load_vehicle_config
    from exms_gym.powertrain import Powertrain

    cfg = load_vehicle_config()
    m = bench_maps(cfg)
    print(f"genset maps (best of {REPEAT}): cold build and save {m['cold_s']:.2f} s, warm load "
          f"{m['warm_s'] * 1e3:.1f} ms; ratio {m['cold_s'] / m['warm_s']:.0f}x")  # fmt: skip
    for obj, fit in m["maps"].fits.items():
        print(
            f"  fit {obj:<20s} degree {fit.degree:2d}  RMSE {fit.rmse_pct:6.2f} %  "
            f"(paper {fit.paper_rmse_pct:.2f} %)"
        )

    pt = Powertrain(cfg, "fuel", maps=m["maps"])
    s = bench_step(pt)
    n, np_ = s["n"], s["n_python"]
    grid, scal, py = rate(n, s["grid_s"]), rate(n, s["scalar_s"]), rate(np_, s["python_s"])
    print(f"powertrain, {n:,} random points, best of {REPEAT} (results identical: {s['same']}):")
    print(f"  step() on all {n:,} points at once: {s['grid_s'] * 1e3:8.1f} ms  "
          f"{grid / 1e6:7.2f} M points/s  ({1e9 / grid:.0f} ns/point)")  # fmt: skip
    print(f"  step_scalar() called {n:,} times: {s['scalar_s'] * 1e3:8.1f} ms  "
          f"{scal / 1e6:7.2f} M points/s  ({1e9 / scal:.0f} ns/point)")  # fmt: skip
    print(f"  speed-up of the grid over compiled per-point calls: {grid / scal:.1f}x "
          f"(of each call, {s['call_s'] / n * 1e6:.2f} us is calling a compiled function with "
          f"these arguments from Python, doing nothing)")  # fmt: skip
    print(
        f"  overhead, not speed-up: step() called once per point ({np_:,} calls) "
        f"{1e6 / py:.1f} us/call, {py:,.0f} points/s; the grid is {grid / py:.0f}x that rate"
    )


if __name__ == "__main__":
    main()
