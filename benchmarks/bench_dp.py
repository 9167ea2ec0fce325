"""DP speed and memory, every ratio against a baseline doing the same work in the same process.

1. One paper-grid stage on a band of SOC rows spread over the whole axis (evenly spaced
   blocks, the same rows for every kernel): the lane kernel (``"lanes"``, the default)
   against the stencil kernel (``"numba"``, the previous default) and the plain gather
   kernel ``stage_kernel`` on one thread and on all threads, ``stage_numpy`` on one
   thread, and the torch stage on the CPU (:class:`dp_benchmark.torch_stage.TorchStage`,
   plain ops and through ``torch.compile``, its compile time apart) on the same threads;
   then the whole stage, lanes against stencil, on all threads.
2. Whole solves of the quick grid on munson-slope: ``"lanes"`` against ``"numba"``,
   alternating, with the relative difference of the forward cost; ``"auto"`` (the
   default, :mod:`dp_benchmark.auto_kernel`) among them, with the kernel it chose and its
   time against the faster of the two; and once on the torch stage (CPU).
3. The quick grid on every (mission, objective) pair of the three Munson missions: one
   solve per kernel, lanes against numba, each pair checked to give the same cost-to-go,
   policy and trajectory to the bit (or the same refusal); then one whole solve of the
   reference grid (``exms evaluate``'s default) on ``--mission`` / ``--objective`` with
   the default kernel, its wall time against the quick grid's.
4. With ``--paper`` (or ``EXMS_BENCH_PAPER=1``): one paper-grid solve of ``--mission`` /
   ``--objective`` with the default kernel, alone in a child process (minutes; its wall
   time and peak resident memory, no ratio).

Every time in 1 and 2 is the best of three runs (:func:`benchmarks.timing.best_of`).
Figures are printed, not asserted; the benchmark stops if two kernels did not do the
same work or did not give the same result.

Run: ``python -m benchmarks.bench_dp [--paper] [--mission NAME] [--objective NAME]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

from benchmarks.timing import best_of, max_threads, rate, threads

BAND_BLOCKS = 32  # blocks of the stage band, evenly spaced over the SOC axis
BAND_BLOCK_ROWS = 16  # rows per block (a multiple of both numba kernels' row blocks)
REPEAT = 3
MISSIONS = ("munson", "munson-slope", "munson-slope-aux40")
OBJECTIVES = ("fuel", "exergy_destruction", "heat_exergy")
TORCH = ("torch", "torch-compiled")  # the torch stage on the CPU: plain ops, compiled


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
    clipped control ranges."""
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
    return axes, st, tt, j, u_lo, u_hi


class _Stage:
    """One kernel on given rows of the stage: ``run()`` fills ``out``/``pol``, keeps the
    evaluation count."""

    def __init__(self, name, n_threads, j, st, tt, lo, hi):
        from dp_benchmark import kernels as K
        from dp_benchmark import lanes as L
        from dp_benchmark.torch_stage import TorchStage

        n_t = j.shape[1]
        self.name, self.ev = name, 0
        self.out = np.empty((st.s_idx.shape[0], n_t), np.float32)
        self.pol = np.zeros(self.out.shape, np.uint16)
        tol, n = np.float32(0.0), st.s_idx.shape[0]
        args = (j, st.s_idx, st.s_w, lo, hi)
        t_side = (tt.t_idx, tt.t_w, tt.t_cost, 0, n, 0, n_t, tol, self.out, self.pol)
        if name == "lanes":
            lt, coef = L.lane_tables(st), L.lane_coefficients(*t_side[:3])
            tiles = L.tile_buffer(*j.shape)
            self.fn = lambda: L.stage_lanes(j, st.s_idx, lt, lo, hi, coef, 0, n, 0, n_t, tol,
                                            self.out, self.pol, tiles)  # fmt: skip
        elif name == "stencil":
            from dp_benchmark.backward import ROW_BLOCK

            coef = K.stencil_coefficients(*t_side[:3], K.padded_width(n_t))
            jp = K.pad_cost_to_go(j)
            self.fn = lambda: K.stage_kernel_stencil(*args, coef, 0, n, 0, n_t, tol, ROW_BLOCK,
                                                     self.out, self.pol, jp)  # fmt: skip
        elif name in TORCH:
            ts = TorchStage("cpu", "float32", compile=name == "torch-compiled", threads=n_threads)
            self.fn = lambda: ts(*args, *t_side)
        else:
            fn = K.stage_kernel if name == "fused" else K.stage_numpy
            self.fn = lambda: fn(*args, *t_side)

    def run(self) -> None:
        self.ev = int(self.fn())


def bench_stage(model) -> dict:
    """One paper-grid stage on the band: seconds and evaluations per kernel and threads."""
    from dp_benchmark import kernels as K
    from dp_benchmark.tables import SocTables

    axes, st, tt, j, u_lo, u_hi = _stage_inputs(model)
    n_s, n_t, _ = axes.shape
    rows = band_rows(n_s)
    band = SocTables(np.ascontiguousarray(st.s_idx[rows]), np.ascontiguousarray(st.s_w[rows]),
                     st.s_next[rows], st.reason[rows], st.u_lo[rows], st.u_hi[rows])  # fmt: skip
    lo, hi = np.ascontiguousarray(u_lo[rows]), np.ascontiguousarray(u_hi[rows])
    res: dict = {"grid": axes.shape, "rows": rows.size, "n_soc": n_s, "threads": []}
    runs: dict[str, _Stage] = {}
    res["threads"] = sorted({1, max_threads()})
    for n_threads in res["threads"]:
        with threads(n_threads):
            names = ("lanes", "stencil", "fused") + (("numpy",) if n_threads == 1 else ()) + TORCH
            for name in names:
                runs[name] = _Stage(name, n_threads, j, band, tt, lo, hi)
                t0 = time.perf_counter()
                runs[name].run()  # compile or load the compiled kernel
                if name == "torch-compiled":
                    res["compile_s", n_threads] = time.perf_counter() - t0
            for _ in range(REPEAT):  # the kernels alternate: a busy spell slows them alike
                for name in names:
                    t = best_of(runs[name].run, 1)
                    res[name, n_threads] = min(res.get((name, n_threads), np.inf), t)
    ev = {name: r.ev for name, r in runs.items()}
    if len(set(ev.values())) != 1:
        raise RuntimeError(f"the kernels did not do the same work on the band: {ev}")
    res["evaluations"] = ev["lanes"]
    ref = runs["fused"]
    feas = ref.out < K.INFEASIBLE
    for name, r in runs.items():
        if name in ("lanes", "stencil") and not (
            np.array_equal(r.out, ref.out) and np.array_equal(r.pol, ref.pol)
        ):
            raise RuntimeError(f"the {name} kernel does not give the gather kernel's stage")
    res["max_rel_diff"] = {
        name: float(np.max(np.abs(r.out[feas] - ref.out[feas])
                           / np.maximum(np.abs(ref.out[feas]), 1e-30), initial=0.0))
        for name, r in runs.items() if name != "fused"
    }  # fmt: skip
    res["policy_diff"] = {
        name: float(np.mean(r.pol[feas] != ref.pol[feas])) for name, r in runs.items() if name != "fused"
    }  # fmt: skip
    width = np.maximum(u_hi - u_lo, 0)
    res["controls_per_row"] = (float(width[rows].mean()), float(width.mean()))
    with threads(None) as used:  # the whole stage on all threads, lanes against stencil
        whole = {name: _Stage(name, used, j, st, tt, u_lo, u_hi) for name in ("lanes", "stencil")}
        for r in whole.values():
            r.run()
        for _ in range(REPEAT):
            for name, r in whole.items():
                res["full", name] = min(res.get(("full", name), np.inf), best_of(r.run, 1))
        res["full_evaluations"], res["full_threads"] = whole["lanes"].ev, used
    return res


def print_stage(s: dict) -> None:
    ev = s["evaluations"]
    band, whole = s["controls_per_row"]
    print(f"paper-grid stage {s['grid']}, band of {s['rows']} of {s['n_soc']} SOC rows "
          f"({BAND_BLOCKS} evenly spaced blocks; {band:.0f} feasible controls per row, whole "
          f"grid {whole:.0f}), {ev:.3g} evaluations per kernel, best of {REPEAT}:")  # fmt: skip
    for key in (k for k in s if isinstance(k, tuple) and k[0] not in ("compile_s", "full")):
        name, n = key
        print(f"  {name:>14} {n} thread(s): {s[key] * 1e3:8.1f} ms  {rate(ev, s[key]):9.3g} eval/s")
    for n in s["threads"]:
        print(f"  {n} thread(s): lanes {s['stencil', n] / s['lanes', n]:.2f}x the speed of the "
              f"stencil kernel, {s['fused', n] / s['lanes', n]:.2f}x the gather kernel's; "
              + ", ".join(f"{t} {s['lanes', n] / s[t, n]:.2f}x the lanes speed" for t in TORCH))  # fmt: skip
        print(f"  torch.compile, {n} thread(s): {s['compile_s', n]:.1f} s to compile and run "
              f"once, {s['torch', n] / s['torch-compiled', n]:.2f}x the plain ops' speed after")  # fmt: skip
    print(f"  against numpy, 1 thread: lanes {s['numpy', 1] / s['lanes', 1]:.1f}x, stencil "
          f"{s['numpy', 1] / s['stencil', 1]:.1f}x the speed")  # fmt: skip
    diffs = ", ".join(f"{k} {v:.1e} (policy differs at {s['policy_diff'][k]:.1%} of states)"
                      for k, v in s["max_rel_diff"].items())  # fmt: skip
    print(f"  largest relative difference of J_k against the gather kernel: {diffs}")
    fe, ft = s["full_evaluations"], s["full_threads"]
    for name in ("lanes", "stencil"):
        t = s["full", name]
        print(f"  whole stage, {name}, {ft} thread(s): {t:.3f} s/stage ({rate(fe, t):.3g} eval/s)")
    print(f"  whole stage: lanes {s['full', 'stencil'] / s['full', 'lanes']:.2f}x the speed")


def _solve_once(model, grid: str, kernel: str):
    from dp_benchmark.grid import load_grid
    from dp_benchmark.solver import solve

    t0 = time.perf_counter()
    sol = solve(model, load_grid(grid), kernel=kernel)
    return sol, time.perf_counter() - t0


def bench_solves(model, kernels: tuple[str, ...], repeat: int = REPEAT) -> dict:
    """Whole quick-grid solves, the kernels alternating: best wall and backward times."""
    out: dict = {k: {"wall_s": np.inf, "backward_s": np.inf} for k in kernels}
    for _ in range(repeat):
        for k in kernels:
            sol, wall = _solve_once(model, "quick", k)
            r = out[k]
            if "forward_cost" in r and r["forward_cost"] != sol.forward_cost:
                raise RuntimeError(f"repeated {k} solves disagree")
            r.update(wall_s=min(r["wall_s"], wall), backward_s=min(r["backward_s"],
                     sol.backward_time_s), forward_cost=sol.forward_cost, sol=sol,
                     evaluations=sol.evaluations, storage_mb=sol.storage_bytes / 1e6)  # fmt: skip
    return out


def print_solve(r: dict, kernel: str, repeat: int = REPEAT) -> None:
    sol = r["sol"]
    print(f"  {kernel:>6} {sol.axes.shape}: wall {r['wall_s']:.2f} s, backward "
          f"{r['backward_s']:.2f} s ({rate(r['evaluations'], r['backward_s']):.3g} eval/s), "
          f"storage {r['storage_mb']:.0f} MB, forward cost {r['forward_cost']:.6g} "
          f"(best of {repeat})")  # fmt: skip


def _same(a, b) -> bool:
    keys = ("cost_to_go", "policy", "t_viable_c", "p_batt_w", "soc", "t_gen_c")
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in keys)


def bench_missions() -> list[tuple]:
    """Every (mission, objective) pair on the quick grid, lanes then numba: times and
    whether they agree to the bit (or refuse alike)."""
    from dp_benchmark.diagnostics import InfeasibleProblemError

    rows = []
    for mission in MISSIONS:
        for objective in OBJECTIVES:
            model = _model(mission, objective)[2]
            got = {}
            for kernel in ("lanes", "numba"):
                t0 = time.perf_counter()
                try:
                    got[kernel] = _solve_once(model, "quick", kernel)
                except InfeasibleProblemError as err:
                    got[kernel] = (str(err), time.perf_counter() - t0)
            (a, ta), (b, tb) = got["lanes"], got["numba"]
            same = a == b if isinstance(a, str) else not isinstance(b, str) and _same(a, b)
            if not same:
                raise RuntimeError(f"{mission} {objective}: lanes and numba disagree")
            rows.append((mission, objective, ta, tb, "refused alike" if isinstance(a, str)
                         else f"forward cost {a.forward_cost:.6g}, bit-identical"))  # fmt: skip
            del got, a, b
    return rows


_PAPER = """
import json, resource, sys, time
from benchmarks.bench_dp import _model
from dp_benchmark.grid import load_grid
from dp_benchmark.solver import solve
model = _model(sys.argv[1], sys.argv[2])[2]
t0 = time.perf_counter()
sol = solve(model, load_grid("paper"))
wall = time.perf_counter() - t0
print(json.dumps({"wall_s": wall, "backward_s": sol.backward_time_s, "kernel": sol.kernel,
                  "evaluations": sol.evaluations, "forward_cost": sol.forward_cost,
                  "optimal_cost_grid": sol.optimal_cost_grid, "storage_mb": sol.storage_bytes / 1e6,
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def bench_paper(mission: str, objective: str) -> dict:
    """One paper-grid solve alone in a child process: its times and peak memory."""
    out = subprocess.run([sys.executable, "-c", _PAPER, mission, objective], check=True,
                         capture_output=True, text=True)  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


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

    print(f"whole solves, {args.mission} {args.objective}, quick grid, the kernels alternating "
          f"(the backward pass picks its threads by stage size, the same rule for both):")  # fmt: skip
    res = bench_solves(model, ("lanes", "numba", "auto"))
    cur, prev, auto = res["lanes"], res["numba"], res["auto"]
    print_solve(cur, "lanes")
    print_solve(prev, "numba")
    print_solve(auto, "auto")
    cur_quick_wall = cur["wall_s"]
    rel = abs(cur["forward_cost"] - prev["forward_cost"]) / max(abs(prev["forward_cost"]), 1e-30)
    fuel = float(simulate(pt, demand, cur["sol"])["fuel_g_s"].sum() / 1e3)
    print(f"  lanes against numba: wall {prev['wall_s'] / cur['wall_s']:.2f}x, backward "
          f"{prev['backward_s'] / cur['backward_s']:.2f}x the speed; forward cost relative "
          f"difference {rel:.1e}, same cost-to-go and policy {_same(cur['sol'], prev['sol'])}; "
          f"fuel {fuel:.3f} kg")  # fmt: skip
    best = min(cur["wall_s"], prev["wall_s"])
    print(f"  auto chose {auto['sol'].kernel}: wall {auto['wall_s'] / best:.2f}x the faster "
          f"kernel's; same cost-to-go and policy {_same(auto['sol'], cur['sol'])}; trials "
          + ", ".join(f"{k.split('_')[1]} {v:.3g} ns/evaluation"
                      for k, v in auto["sol"].timings.items() if k.startswith("auto_")))  # fmt: skip
    # the torch stage on the CPU, once (compiled by default at this size, compile included)
    tor = bench_solves(model, ("torch",), repeat=1)["torch"]
    print_solve(tor, "torch", repeat=1)
    rel_t = abs(tor["forward_cost"] - cur["forward_cost"]) / max(abs(cur["forward_cost"]), 1e-30)
    print(f"  torch against lanes: wall {cur['wall_s'] / tor['wall_s']:.2f}x the speed, forward "
          f"cost relative difference {rel_t:.1e}")  # fmt: skip
    del res, cur, prev, auto, tor
    print("quick grid, every pair, one solve per kernel (lanes, numba):")
    for mission, objective, ta, tb, what in bench_missions():
        print(f"  {mission:>18} {objective:>18}: lanes {ta:6.2f} s, numba {tb:6.2f} s "
              f"({tb / ta:.2f}x); {what}")  # fmt: skip
    ref, ref_wall = _solve_once(model, "reference", "auto")
    print(f"reference grid, {args.mission} {args.objective}, auto ({ref.kernel}) "
          f"{ref.axes.shape}: wall "
          f"{ref_wall:.1f} s ({ref_wall / cur_quick_wall:.1f}x the quick grid's), backward "
          f"{ref.backward_time_s:.1f} s ({rate(ref.evaluations, ref.backward_time_s):.3g} "
          f"eval/s), forward cost {ref.forward_cost:.6g}")  # fmt: skip
    del ref
    print(f"  peak RSS {peak_rss_mb():.0f} MB")
    if args.paper or os.environ.get("EXMS_BENCH_PAPER") == "1":
        r = bench_paper(args.mission, args.objective)
        print(f"paper grid, {args.mission} {args.objective}, {r['kernel']}, alone in a child "
              f"process: wall {r['wall_s']:.1f} s ({r['wall_s'] / 60:.2f} min), backward "
              f"{r['backward_s']:.1f} s ({rate(r['evaluations'], r['backward_s']):.3g} eval/s), "
              f"peak RSS {r['peak_rss_mb']:.0f} MB (storage {r['storage_mb']:.0f} MB), forward "
              f"cost {r['forward_cost']!r}, J0 {r['optimal_cost_grid']!r}")  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1:])
