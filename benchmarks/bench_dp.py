"""DP speed and memory: one paper-grid stage (numba kernel vs plain numpy, same process),
and whole solves of the quick grid (and, with ``--paper``, the paper grid) on munson-slope.

Run: ``python -m benchmarks.bench_dp [--paper] [--mission NAME] [--objective NAME]``.
Figures are printed, not asserted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _model(mission: str, objective: str):
    from dp_benchmark.problem import PowertrainStageModel
    from exms_gym.demand import compute_demand
    from exms_gym.missions import load_mission
    from exms_gym.powertrain import Powertrain

    pt = Powertrain(objective=objective)
    demand = compute_demand(load_mission(mission), pt.cfg)
    return pt, demand, PowertrainStageModel(pt, demand.p_req_w, demand.dt_s)


def bench_stage(model, numpy_rows: int = 200) -> dict[str, float]:
    """Evaluations per second of one paper-grid stage, numba kernel vs plain numpy."""
    from dp_benchmark import kernels as K
    from dp_benchmark.backward import ROW_BLOCK
    from dp_benchmark.grid import load_grid, make_axes
    from dp_benchmark.tables import soc_tables, temp_tables

    axes = make_axes(load_grid("paper"), model)
    st = soc_tables(model, axes)
    k = model.n_stages // 2
    tt = temp_tables(model, axes, k, model.dt_s)
    n_s, n_t, _ = axes.shape
    rng = np.random.default_rng(0)
    j = rng.uniform(0.0, 10.0, (n_s + 2, n_t)).astype(np.float32)
    j[n_s:] = K.BIG
    u_lo = np.maximum(st.u_lo, tt.u_first).astype(np.int32)
    u_hi = np.maximum(np.minimum(st.u_hi, tt.u_last), u_lo).astype(np.int32)
    out = np.empty_like(j)
    pol = np.zeros((n_s, n_t), np.uint16)
    coef = K.stencil_coefficients(tt.t_idx, tt.t_w, tt.t_cost, K.padded_width(n_t))
    tol = np.float32(0.0)

    def numba_stage():
        if coef is not None:
            return K.stage_kernel_stencil(j, st.s_idx, st.s_w, u_lo, u_hi, coef, 0, n_s, 0, n_t,
                                          tol, ROW_BLOCK, out, pol)  # fmt: skip
        return K.stage_kernel(j, st.s_idx, st.s_w, u_lo, u_hi, tt.t_idx, tt.t_w, tt.t_cost,
                              0, n_s, 0, n_t, tol, out, pol)  # fmt: skip

    numba_stage()  # compile
    t0 = time.perf_counter()
    ev_nb = numba_stage()
    dt_nb = time.perf_counter() - t0
    rows = min(numpy_rows, n_s)
    t0 = time.perf_counter()
    ev_np = K.stage_numpy(j, st.s_idx, st.s_w, u_lo, u_hi, tt.t_idx, tt.t_w, tt.t_cost, 0, rows,
                          0, n_t, tol, out.copy(), pol.copy())  # fmt: skip
    dt_np = time.perf_counter() - t0
    rate_nb, rate_np = ev_nb / dt_nb, ev_np / dt_np
    return {"grid": axes.shape, "stage_s": dt_nb, "numba_eval_per_s": rate_nb,
            "numpy_eval_per_s": rate_np, "ratio": rate_nb / rate_np,
            "stencil": coef is not None}  # fmt: skip


def bench_solve(pt, demand, model, grid: str) -> dict[str, float]:
    from dp_benchmark.grid import load_grid
    from dp_benchmark.results import peak_rss_mb, simulate
    from dp_benchmark.solver import solve

    t0 = time.perf_counter()
    sol = solve(model, load_grid(grid), progress=True)
    wall = time.perf_counter() - t0
    traj = simulate(pt, demand, sol)
    return {"grid": grid, "shape": sol.axes.shape, "wall_s": wall,
            "backward_s": sol.backward_time_s, "eval_per_s": sol.evaluations_per_s,
            "storage_mb": sol.storage_bytes / 1e6, "peak_rss_mb": peak_rss_mb(),
            "fuel_kg": float(traj["fuel_g_s"].sum() / 1e3)}  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--paper", action="store_true", help="also solve the paper grid (minutes)")
    p.add_argument("--mission", default="munson-slope")
    p.add_argument("--objective", default="fuel")
    args = p.parse_args(argv if argv is not None else [])
    from dp_benchmark.results import machine_name

    print("machine:", machine_name())
    pt, demand, model = _model(args.mission, args.objective)
    s = bench_stage(model)
    print(f"paper-grid stage {s['grid']}: numba {s['numba_eval_per_s']:.3g} eval/s "
          f"({s['stage_s']:.2f} s/stage, stencil={s['stencil']}), numpy "
          f"{s['numpy_eval_per_s']:.3g} eval/s, ratio {s['ratio']:.1f}x")  # fmt: skip
    grids = ["quick", "paper"] if args.paper else ["quick"]
    for g in grids:
        r = bench_solve(pt, demand, model, g)
        print(f"{args.mission} {args.objective} {g} {r['shape']}: wall {r['wall_s']:.1f} s "
              f"(backward {r['backward_s']:.1f} s, {r['eval_per_s']:.3g} eval/s), storage "
              f"{r['storage_mb']:.0f} MB, peak RSS {r['peak_rss_mb']:.0f} MB, fuel "
              f"{r['fuel_kg']:.3f} kg")  # fmt: skip


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
