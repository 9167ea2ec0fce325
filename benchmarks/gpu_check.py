"""The DP's torch backend on a GPU: one prepared check of speed, memory and the optimum.

Target: the paper grid on munson-slope (fuel) solved in at most 30 s on one H100, table
building, transfers and the forward pass included. The check prints, and writes as JSON:

1. stage: one mid-mission paper-grid stage over the whole SOC axis (a random J_{k+1}):
   the torch stage on the GPU, plain ops and through ``torch.compile`` (its compile time
   apart), against the numba stencil and fused kernels on all the host's threads; seconds,
   evaluations per second and the largest relative difference of J_k and the share of
   differing controls against the fused kernel;
2. solve: the whole solve with ``kernel="torch"`` on the GPU (after a short solve that
   compiles the block function): wall time, backward time and where it went (the torch
   stage, the viable-bound kernel, the T tables on their own thread), evaluations per
   second, the GPU's peak memory, J0 and the forward cost;
3. reference: the same solve with the numba kernels on the host (``--reference numba``,
   minutes on the paper grid) or figures from an earlier run (``--reference FILE.json``,
   this script's own output), and the relative differences of J0 and of the forward cost
   and the share of equal controls along the optimal path.

Run: ``python -m benchmarks.gpu_check [--grid paper] [--stages N] [--reference numba]``;
``--stages N`` solves the first N stages only (a cheaper check), ``--out FILE`` names the
JSON (default ``gpu_check.json`` in ``$OUT`` when set, else in the working directory).

Set-up where the GPU machine's Python has torch, numba, numpy, scipy, pandas and yaml but
not the rest of the project's dependencies (the configuration needs pydantic, the package
imports gymnasium, the genset maps are built with cantera unless cached):

1. on a machine with the project installed, ``python -m benchmarks.gpu_check --prepare DIR``
   writes the maps of the default configuration into DIR (a folder git ignores), and
   ``pip download --no-deps`` fetches wheels of pydantic, pydantic-core, annotated-types,
   typing-inspection, gymnasium and farama-notifications for the GPU machine's Python;
2. on the GPU machine, with those wheels installed (``pip install --no-deps --target``)
   and on ``PYTHONPATH`` beside the repository root:
   ``EXMS_CACHE_DIR=DIR python -m benchmarks.gpu_check --reference numba``
   (the stage check, the torch solve and the numba solve of the paper grid: a few minutes
   on 16 host cores; ``--stages 300`` for a shorter one).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.timing import best_of, rate, threads

REPEAT = 3
WARM_STAGES = 20  # the short solve that compiles the block function before the timed one


def _model(mission: str, objective: str, stages: int | None):
    from dp_benchmark.problem import PowertrainStageModel
    from exms_gym.demand import compute_demand
    from exms_gym.missions import load_mission
    from exms_gym.powertrain import Powertrain

    pt = Powertrain(objective=objective)
    demand = compute_demand(load_mission(mission), pt.cfg)
    p = demand.p_req_w if stages is None else demand.p_req_w[:stages]
    return PowertrainStageModel(pt, p, demand.dt_s)


def stage_check(model, grid: str, device: str, dtype: str) -> dict[str, Any]:
    """One mid-mission stage over the whole SOC axis, every kernel on the same inputs."""
    import torch

    from dp_benchmark import kernels as K
    from dp_benchmark.backward import ROW_BLOCK
    from dp_benchmark.grid import load_grid, make_axes
    from dp_benchmark.tables import soc_tables, temp_tables
    from dp_benchmark.torch_stage import TorchStage

    axes = make_axes(load_grid(grid), model)
    st = soc_tables(model, axes)
    tt = temp_tables(model, axes, model.n_stages // 2, model.dt_s)
    n_s, n_t, _ = axes.shape
    j = np.random.default_rng(0).uniform(0.0, 10.0, (n_s + 2, n_t)).astype(np.float32)
    j[n_s:] = K.BIG
    u_lo = np.maximum(st.u_lo, tt.u_first).astype(np.int32)
    u_hi = np.maximum(np.minimum(st.u_hi, tt.u_last), u_lo).astype(np.int32)
    coef = K.stencil_coefficients(tt.t_idx, tt.t_w, tt.t_cost, K.padded_width(n_t))
    jp = K.pad_cost_to_go(j)
    tol = np.float32(0.0)
    res: dict[str, Any] = {"grid": list(axes.shape), "device": device, "dtype": dtype}
    outs: dict[str, tuple[np.ndarray, np.ndarray, int]] = {}
    args = (st.s_idx, st.s_w, u_lo, u_hi, tt.t_idx, tt.t_w, tt.t_cost, 0, n_s, 0, n_t, tol)
    jd = j.astype(dtype)

    def runner(name: str):
        out = np.full(j.shape, K.BIG, jd.dtype if name.startswith("torch") else np.float32)
        pol = np.zeros((n_s, n_t), np.uint16)
        fn: Any = None
        if name.startswith("torch"):
            fn = TorchStage(device, dtype, compile=name == "torch-compiled")

        def run():
            if fn is not None:
                ev = fn(jd, *args, out, pol)
                if device.startswith("cuda"):
                    torch.cuda.synchronize()
            elif name == "stencil":
                ev = K.stage_kernel_stencil(j, st.s_idx, st.s_w, u_lo, u_hi, coef, 0, n_s, 0,
                                            n_t, tol, ROW_BLOCK, out, pol, jp)  # fmt: skip
            else:
                ev = K.stage_kernel(j, *args, out, pol)
            outs[name] = (out, pol, int(ev))

        return run

    with threads(None) as used:
        res["host_threads"] = used
        for name in ("stencil", "fused", "torch", "torch-compiled"):
            run = runner(name)
            t0 = time.perf_counter()
            run()  # compile (numba: load) first
            res[f"{name}_first_call_s"] = time.perf_counter() - t0
            res[f"{name}_s"] = best_of(run, REPEAT)
    ev = {name: o[2] for name, o in outs.items()}
    if len(set(ev.values())) != 1:
        raise RuntimeError(f"the kernels did not do the same work: {ev}")
    res["evaluations"] = ev["fused"]
    ref = outs["fused"]
    feas = ref[0][:n_s] < K.INFEASIBLE
    for name, (o, pol, _) in outs.items():
        res[f"{name}_eval_per_s"] = rate(res["evaluations"], res[f"{name}_s"])
        if name == "fused":
            continue
        a = o[:n_s][feas].astype(np.float64)
        b = ref[0][:n_s][feas].astype(np.float64)
        res[f"{name}_max_rel_diff"] = float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-30)))
        res[f"{name}_policy_diff"] = float(np.mean(pol[feas] != ref[1][feas]))
    return res


def _timed(obj: Any, attr: str, totals: dict[str, float], key: str) -> None:
    """Wrap ``obj.attr`` so that its seconds add up in ``totals[key]``."""
    fn = getattr(obj, attr)

    def wrapper(*a, **kw):
        t0 = time.perf_counter()
        try:
            return fn(*a, **kw)
        finally:
            totals[key] = totals.get(key, 0.0) + time.perf_counter() - t0

    setattr(obj, attr, wrapper)


def solve_check(model, grid: str, device: str, dtype: str) -> tuple[dict[str, Any], Any]:
    """The whole solve on the GPU, after a short one that compiles the block function."""
    import torch

    from dp_benchmark import backward
    from dp_benchmark.grid import load_grid
    from dp_benchmark.problem import PowertrainStageModel
    from dp_benchmark.solver import solve
    from dp_benchmark.torch_stage import TorchStage

    warm = PowertrainStageModel(model.pt, model.p_req_w[:WARM_STAGES], model.dt_s)
    t0 = time.perf_counter()
    solve(warm, load_grid(grid), kernel="torch", device=device, dtype=dtype)
    warm_s = time.perf_counter() - t0
    totals: dict[str, float] = {}
    _timed(TorchStage, "__call__", totals, "torch_stage_s")
    _timed(backward, "viable_temp_kernel", totals, "viable_bound_s")
    _timed(backward, "temp_tables", totals, "t_tables_s (own thread)")
    if device.startswith("cuda"):
        torch.cuda.reset_peak_memory_stats()
    t0 = time.perf_counter()
    sol = solve(model, load_grid(grid), kernel="torch", device=device, dtype=dtype)
    wall = time.perf_counter() - t0
    res: dict[str, Any] = {
        "grid": list(sol.axes.shape),
        "stages": model.n_stages,
        "device": device,
        "dtype": dtype,
        "warm_up_solve_s": warm_s,
        "wall_s": wall,
        "backward_s": sol.backward_time_s,
        "forward_s": sol.forward_time_s,
        "setup_s": sol.timings["setup_s"],
        **totals,
        "evaluations": sol.evaluations,
        "eval_per_s": sol.evaluations_per_s,
        "host_storage_mb": sol.storage_bytes / 1e6,
        "optimal_cost_grid": sol.optimal_cost_grid,
        "forward_cost": sol.forward_cost,
        "control_index": sol.control_index.tolist(),
    }
    if device.startswith("cuda"):
        res["gpu_peak_mb"] = torch.cuda.max_memory_allocated() / 1e6
        res["gpu"] = torch.cuda.get_device_name()
    return res, sol


def reference_check(model, grid: str, how: str) -> dict[str, Any]:
    """The numba solve of the same problem, or the figures of an earlier run."""
    if how != "numba":
        data = json.loads(Path(how).read_text())
        return data.get("reference", data.get("solve", data))
    from dp_benchmark.grid import load_grid
    from dp_benchmark.solver import solve

    with threads(None) as used:
        t0 = time.perf_counter()
        sol = solve(model, load_grid(grid))
        wall = time.perf_counter() - t0
    return {
        "kernel": "numba",
        "host_threads": used,
        "stages": model.n_stages,
        "wall_s": wall,
        "backward_s": sol.backward_time_s,
        "eval_per_s": sol.evaluations_per_s,
        "optimal_cost_grid": sol.optimal_cost_grid,
        "forward_cost": sol.forward_cost,
        "control_index": sol.control_index.tolist(),
    }


def compare(got: dict[str, Any], ref: dict[str, Any]) -> dict[str, Any]:
    """Relative differences of J0 and the forward cost, and the share of equal controls."""
    if got["stages"] != ref["stages"]:
        raise ValueError(f"the reference has {ref['stages']} stages, the solve {got['stages']}")

    def rel(key: str) -> float:
        return abs(got[key] - ref[key]) / max(abs(ref[key]), 1e-30)

    a, b = np.asarray(got["control_index"]), np.asarray(ref["control_index"])
    return {
        "optimal_cost_rel_diff": rel("optimal_cost_grid"),
        "forward_cost_rel_diff": rel("forward_cost"),
        "equal_controls": float(np.mean(a == b)),
        "speed_up_wall": ref["wall_s"] / got["wall_s"],
    }


def prepare(folder: str) -> None:
    """Write the genset maps of the default configuration into ``folder``."""
    from exms_gym.config import load_vehicle_config
    from exms_gym.maps import load_maps, maps_cache_path

    cfg = load_vehicle_config()
    load_maps(cfg)
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    shutil.copy2(maps_cache_path(cfg), out / maps_cache_path(cfg).name)
    print(f"wrote {out / maps_cache_path(cfg).name}")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--grid", default="paper")
    p.add_argument("--mission", default="munson-slope")
    p.add_argument("--objective", default="fuel")
    p.add_argument("--device", default="cuda")
    p.add_argument("--dtype", default="float32")
    p.add_argument("--stages", type=int, default=None, help="solve the first N stages only")
    p.add_argument("--reference", default="none", help="numba | none | FILE.json")
    p.add_argument("--skip-stage", action="store_true", help="no single-stage check")
    p.add_argument("--out", default=None)
    p.add_argument("--prepare", default=None, metavar="DIR", help="write the maps and stop")
    args = p.parse_args(argv if argv is not None else [])
    if args.prepare:
        prepare(args.prepare)
        return
    import torch

    out = Path(args.out or Path(os.environ.get("OUT", ".")) / "gpu_check.json")
    report: dict[str, Any] = {"torch": torch.__version__, "args": vars(args)}
    if args.device.startswith("cuda"):
        report["gpu"] = torch.cuda.get_device_name()
    model = _model(args.mission, args.objective, args.stages)

    def save() -> None:
        out.write_text(json.dumps(report, indent=1))

    if not args.skip_stage:
        report["stage"] = stage_check(model, args.grid, args.device, args.dtype)
        s = report["stage"]
        print(f"stage {s['grid']}: {s['evaluations']:.3g} evaluations")
        for name in ("stencil", "fused", "torch", "torch-compiled"):
            diff = ""
            if name != "fused":
                diff = (f", J rel diff {s[name + '_max_rel_diff']:.1e}, controls differ at "
                        f"{s[name + '_policy_diff']:.2%}")  # fmt: skip
            print(f"  {name:>14}: {s[name + '_s'] * 1e3:8.1f} ms {s[name + '_eval_per_s']:9.3g} "
                  f"eval/s (first call {s[name + '_first_call_s']:.1f} s){diff}")  # fmt: skip
        save()
    got, _ = solve_check(model, args.grid, args.device, args.dtype)
    report["solve"] = got
    print(f"solve {got['grid']} x {got['stages']} stages on {args.device} ({args.dtype}): wall "
          f"{got['wall_s']:.1f} s (target 30 s), backward {got['backward_s']:.1f} s, "
          f"{got['eval_per_s']:.3g} eval/s, J0 {got['optimal_cost_grid']:.9g}, forward cost "
          f"{got['forward_cost']:.9g}, GPU peak {got.get('gpu_peak_mb', 0):.0f} MB")  # fmt: skip
    for key in ("torch_stage_s", "viable_bound_s", "t_tables_s (own thread)", "forward_s"):
        print(f"  {key}: {got.get(key, 0.0):.1f} s")
    save()
    if args.reference != "none":
        ref = reference_check(model, args.grid, args.reference)
        report["reference"] = ref
        report["comparison"] = compare(got, ref)
        c = report["comparison"]
        print(f"reference ({ref.get('kernel', args.reference)}): wall {ref['wall_s']:.1f} s; "
              f"J0 rel diff {c['optimal_cost_rel_diff']:.1e}, forward cost rel diff "
              f"{c['forward_cost_rel_diff']:.1e}, equal controls {c['equal_controls']:.2%}, "
              f"speed-up {c['speed_up_wall']:.1f}x")  # fmt: skip
        save()
    print(f"wrote {out}")


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
