"""DP speed and memory, every ratio against a baseline doing the same work in the same process.

1. One paper-grid stage on a band of SOC rows spread over the whole axis (evenly spaced
   blocks, the same rows for every kernel): the stencil kernel against the plain fused
   numba kernel ``stage_kernel`` on one thread and on all threads, and against
   ``stage_numpy`` (single-threaded) on one thread; the torch stage on the CPU
   (:class:`dp_benchmark.torch_stage.TorchStage`, plain ops and through ``torch.compile``,
   its compile time apart) beside them on the same threads; then the stencil kernel on the
   whole stage, all threads, as a figure.
2. Whole solves of the quick grid on munson-slope: the current kernel (``"numba"``) against
   the same solve on the fused kernel (``"fused"``), with the relative difference of the
   forward cost (the optimum must not move), and once on the torch stage (CPU); with ``--paper``, one solve of the paper grid
   (minutes, one run, no ratio).

Every time is the best of three runs (:func:`benchmarks.timing.best_of`). Figures are
printed, not asserted; the benchmark stops if two kernels did not do the same work.

Run: ``python -m benchmarks.bench_dp [--paper] [--mission NAME] [--objective NAME]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks.timing import best_of, max_threads, rate, threads

BAND_BLOCKS = 32  # blocks of the stage band, evenly spaced over the SOC axis
BAND_BLOCK_ROWS = 16  # rows per block (a multiple of the stencil kernel's row block)
REPEAT = 3


def _model(mission: str, objective: str):
    from dp_benchmark.problem import PowertrainStageModel
    from exms_gym.demand import compute_demand
    from exms_gym.missions import load_mission
    from exms_gym.powertrain import Powertrain

    pt = Powertrain(objective=objective)
    demand = compute_demand(load_mission(mission), pt.cfg)
    return pt, demand, PowertrainStageModel(pt, demand.p_req_w, demand.dt_s)


def band_rows(n_rows: int, blocks: int = BAND_BLOCKS, size: int = BAND_BLOCK_ROWS) -> np.ndarray:
    """``blocks`` blocks of ``size`` consecutive rows, evenly spaced from the first row to
    the last (so the band sees the short rows near the SOC bounds and the long ones
    in between in the grid's own proportion)."""
    size = min(size, n_rows)
    starts = np.unique(np.linspace(0, n_rows - size, blocks).round().astype(np.int64))
    rows = np.unique(np.concatenate([np.arange(s, s + size) for s in starts]))
    return rows.astype(np.int64)


def _stage_inputs(model):
    """One mid-mission paper-grid stage: random J_{k+1}, the SOC and T tables, the
    clipped control ranges, the stencil coefficients and the padded J_{k+1}."""
    from dp_benchmark import kernels as K
    from dp_benchmark.grid import load_grid, make_axes
    from dp_benchmark.tables import soc_tables, temp_tables

    axes = make_axes(load_grid("paper"), model)
    st = soc_tables(model, axes)
    tt = temp_tables(model, axes, model.n_stages // 2, model.dt_s)
    n_s, n_t, _ = axes.shape
    j = np.random.default_rng(0).uniform(0.0, 10.0, (n_s + 2, n_t)).astype(np.float32)
    j[n_s:] = K.BIG
    u_lo = np.maximum(st.u_lo, tt.u_first).astype(np.int32)
    u_hi = np.maximum(np.minimum(st.u_hi, tt.u_last), u_lo).astype(np.int32)
    coef = K.stencil_coefficients(tt.t_idx, tt.t_w, tt.t_cost, K.padded_width(n_t))
    return axes, st, tt, j, u_lo, u_hi, coef, K.pad_cost_to_go(j)


def bench_stage(model) -> dict:
    """One paper-grid stage on the band: seconds and evaluations per kernel and threads."""
    from dp_benchmark import kernels as K
    from dp_benchmark.backward import ROW_BLOCK

    axes, st, tt, j, u_lo, u_hi, coef, jp = _stage_inputs(model)
    if coef is None:
        raise RuntimeError("the mid-mission paper-grid stage has no stencil form")
    n_s, n_t, _ = axes.shape
    rows = band_rows(n_s)
    nr = rows.size
    s_idx = np.ascontiguousarray(st.s_idx[rows])
    s_w = np.ascontiguousarray(st.s_w[rows])
    lo, hi = np.ascontiguousarray(u_lo[rows]), np.ascontiguousarray(u_hi[rows])
    tol = np.float32(0.0)
    outs: dict[str, tuple[np.ndarray, np.ndarray, int]] = {}
    res: dict = {"grid": axes.shape, "rows": nr, "n_soc": n_s}

    def runner(name: str, n_threads: int):
        out = np.empty((nr, n_t), np.float32)
        pol = np.zeros((nr, n_t), np.uint16)
        torch_fn = _torch_stage(name, n_threads)

        def run():
            if torch_fn is not None:
                ev = torch_fn(j, s_idx, s_w, lo, hi, tt.t_idx, tt.t_w, tt.t_cost, 0, nr, 0, n_t,
                              tol, out, pol)  # fmt: skip
            elif name == "stencil":
                ev = K.stage_kernel_stencil(j, s_idx, s_w, lo, hi, coef, 0, nr, 0, n_t, tol,
                                            ROW_BLOCK, out, pol, jp)  # fmt: skip
            else:
                fn = K.stage_kernel if name == "fused" else K.stage_numpy
                ev = fn(j, s_idx, s_w, lo, hi, tt.t_idx, tt.t_w, tt.t_cost, 0, nr, 0, n_t, tol,
                        out, pol)  # fmt: skip
            outs[name] = (out, pol, int(ev))

        return run

    res["threads"] = sorted({1, max_threads()})
    for n_threads in res["threads"]:
        with threads(n_threads):
            names = ("stencil", "fused") + (("numpy",) if n_threads == 1 else ()) + TORCH
            for name in names:
                run = runner(name, n_threads)
                t0 = time.perf_counter()
                run()  # compile or load the compiled kernel
                if name == "torch-compiled":
                    res["compile_s", n_threads] = time.perf_counter() - t0
                res[name, n_threads] = best_of(run, REPEAT)
    ev = {name: o[2] for name, o in outs.items()}
    if len(set(ev.values())) != 1:
        raise RuntimeError(f"the kernels did not do the same work on the band: {ev}")
    res["evaluations"] = ev["stencil"]
    ref = outs["fused"][0].astype(np.float64)
    feas = ref < K.INFEASIBLE
    res["max_rel_diff"] = {
        name: float(np.max(np.abs(o[0][feas] - ref[feas]) / np.maximum(np.abs(ref[feas]), 1e-30),
                           initial=0.0))
        for name, o in outs.items() if name != "fused"
    }  # fmt: skip
    res["policy_diff"] = {
        name: float(np.mean(o[1][feas] != outs["fused"][1][feas]))
        for name, o in outs.items() if name != "fused"
    }  # fmt: skip
    width = np.maximum(u_hi - u_lo, 0)
    res["controls_per_row"] = (float(width[rows].mean()), float(width.mean()))

    # the whole stage, stencil kernel on all threads (a figure, no ratio)
    out = np.empty_like(j)
    pol = np.zeros((n_s, n_t), np.uint16)
    with threads(None) as used:

        def full():
            res["full_evaluations"] = int(K.stage_kernel_stencil(
                j, st.s_idx, st.s_w, u_lo, u_hi, coef, 0, n_s, 0, n_t, tol, ROW_BLOCK, out, pol,
                jp))  # fmt: skip

        full()
        res["full_stage_s"] = best_of(full, REPEAT)
        res["full_threads"] = used
    return res


TORCH = ("torch", "torch-compiled")  # the torch stage on the CPU: plain ops, compiled


def _torch_stage(name: str, n_threads: int):
    """The torch stage of ``name`` on the CPU on ``n_threads`` threads (None: not torch)."""
    if name not in TORCH:
        return None
    from dp_benchmark.torch_stage import TorchStage

    return TorchStage("cpu", "float32", compile=name == "torch-compiled", threads=n_threads)


def print_stage(s: dict) -> None:
    ev = s["evaluations"]
    band, whole = s["controls_per_row"]
    print(f"paper-grid stage {s['grid']}, band of {s['rows']} of {s['n_soc']} SOC rows "
          f"({BAND_BLOCKS} evenly spaced blocks; {band:.0f} feasible controls per row, whole "
          f"grid {whole:.0f}), {ev:.3g} evaluations per kernel, best of {REPEAT}:")  # fmt: skip
    for key in (k for k in s if isinstance(k, tuple) and isinstance(k[0], str)):
        name, n = key
        if name == "compile_s":
            continue
        print(f"  {name:>14} {n} thread(s): {s[key] * 1e3:8.1f} ms  {rate(ev, s[key]):9.3g} eval/s")
    for n in s["threads"]:
        print(f"  speed-up stencil over fused, {n} thread(s): "
              f"{s['fused', n] / s['stencil', n]:.2f}x")  # fmt: skip
    print(f"  speed-up over numpy, 1 thread: stencil {s['numpy', 1] / s['stencil', 1]:.1f}x, "
          f"fused {s['numpy', 1] / s['fused', 1]:.1f}x")  # fmt: skip
    for n in s["threads"]:
        for name in TORCH:
            print(f"  {name} against numba, {n} thread(s): stencil "
                  f"{s['stencil', n] / s[name, n]:.2f}x, fused {s['fused', n] / s[name, n]:.2f}x "
                  f"the speed")  # fmt: skip
        print(f"  torch.compile: {s['compile_s', n]:.1f} s to compile and run once, "
              f"{s['torch', n] / s['torch-compiled', n]:.2f}x the plain ops' speed after")  # fmt: skip
    diffs = ", ".join(f"{k} {v:.1e} (policy differs at {s['policy_diff'][k]:.1%} of states)"
                      for k, v in s["max_rel_diff"].items())  # fmt: skip
    print(f"  largest relative difference of J_k against the fused kernel: {diffs}")
    print(f"  whole stage, stencil, {s['full_threads']} thread(s): {s['full_stage_s']:.3f} s/stage "
          f"({rate(s['full_evaluations'], s['full_stage_s']):.3g} eval/s)")  # fmt: skip


def bench_solve(model, grid: str, kernel: str, repeat: int = REPEAT) -> dict:
    """Whole solve of ``grid`` with ``kernel``: best wall and backward times of ``repeat``."""
    from dp_benchmark.grid import load_grid
    from dp_benchmark.solver import solve

    runs: list[tuple[float, float, int, int]] = []
    last: dict = {}

    def run():
        sol = solve(model, load_grid(grid), kernel=kernel)
        runs.append((sol.backward_time_s, sol.forward_cost, sol.evaluations, sol.storage_bytes))
        last["sol"] = sol

    wall = best_of(run, repeat)
    costs = {r[1] for r in runs}
    if len(costs) != 1:
        raise RuntimeError(f"repeated {kernel} solves disagree: forward costs {sorted(costs)}")
    return {"grid": grid, "kernel": kernel, "shape": last["sol"].axes.shape, "wall_s": wall,
            "backward_s": min(r[0] for r in runs), "forward_cost": runs[0][1],
            "evaluations": runs[0][2], "storage_mb": runs[0][3] / 1e6, "sol": last["sol"],
            "repeat": repeat}  # fmt: skip


def print_solve(r: dict, label: str) -> None:
    print(f"  {label} {r['kernel']:>5} {r['shape']}: wall {r['wall_s']:.2f} s, backward "
          f"{r['backward_s']:.2f} s ({rate(r['evaluations'], r['backward_s']):.3g} eval/s), "
          f"storage {r['storage_mb']:.0f} MB, forward cost {r['forward_cost']:.6g} "
          f"(best of {r['repeat']})")  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--paper", action="store_true", help="also solve the paper grid (minutes)")
    p.add_argument("--mission", default="munson-slope")
    p.add_argument("--objective", default="fuel")
    args = p.parse_args(argv if argv is not None else [])
    from dp_benchmark.results import machine_name, peak_rss_mb, simulate

    print("machine:", machine_name())
    pt, demand, model = _model(args.mission, args.objective)
    print_stage(bench_stage(model))

    print(f"whole solves, {args.mission} {args.objective}, quick grid (the backward pass picks "
          f"its threads by stage size, the same rule for both kernels):")  # fmt: skip
    cur = bench_solve(model, "quick", "numba")
    prev = bench_solve(model, "quick", "fused")
    print_solve(cur, "current ")
    print_solve(prev, "previous")
    rel = abs(cur["forward_cost"] - prev["forward_cost"]) / max(abs(prev["forward_cost"]), 1e-30)
    fuel = float(simulate(pt, demand, cur["sol"])["fuel_g_s"].sum() / 1e3)
    print(f"  speed-up stencil over fused: wall {prev['wall_s'] / cur['wall_s']:.2f}x, backward "
          f"{prev['backward_s'] / cur['backward_s']:.2f}x; forward cost relative difference "
          f"{rel:.1e}; fuel {fuel:.3f} kg")  # fmt: skip
    # the torch stage on the CPU, once (compiled by default at this size, compile included)
    tor = bench_solve(model, "quick", "torch", repeat=1)
    print_solve(tor, "torch   ")
    rel_t = abs(tor["forward_cost"] - cur["forward_cost"]) / max(abs(cur["forward_cost"]), 1e-30)
    print(f"  torch against numba: wall {cur['wall_s'] / tor['wall_s']:.2f}x the speed, forward "
          f"cost relative difference {rel_t:.1e}")  # fmt: skip
    del cur, prev, tor
    if args.paper:
        r = bench_solve(model, "paper", "numba", repeat=1)
        print_solve(r, "paper   ")
    print(f"  peak RSS {peak_rss_mb():.0f} MB")


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
