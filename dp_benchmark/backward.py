"""The backward pass (Bellman) over (SOC, T_gen) with control P_batt.

J_N is zero on the terminal window of SOC and rises linearly outside it
(:func:`terminal_cost`); J_k(x) = min_u c_k(x, u)·dt + J_{k+1}(f_k(x, u)), J_{k+1}
interpolated bilinearly on the grid (:mod:`dp_benchmark.kernels`), over the box of
:func:`dp_benchmark.reachability.reachable_box` only. Past the solved box the cost-to-go
carries linear penalties: rows that cannot reach the terminal window the terminal
slope's extension of the nearest solved row, cells past a row's feasible T_gen range the
T_gen penalty's. The cost-to-go of every stage is kept in float32 (float64 on request)
and the policy as uint16 control indices, both on the host; the T side of the next stage
is tabulated on another thread while the kernel runs. Alongside, every stage keeps the
viable T_gen bound per SOC row for the forward pass
(:func:`dp_benchmark.kernels.viable_temp_kernel`). With a checkpoint
(:mod:`dp_benchmark.checkpoint`) the completed stages and the loop's scalars are saved
every so often and on an interrupt, and a rerun resumes from them to the same result.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass

import numba
import numpy as np

from dp_benchmark.auto_kernel import CANDIDATES, AutoKernel
from dp_benchmark.checkpoint import BackwardCheckpoint, LoopState, SolveInterrupted
from dp_benchmark.diagnostics import empty_box_error
from dp_benchmark.grid import GridAxes
from dp_benchmark.kernels import (
    BIG,
    INFEASIBLE,
    abs_max_feasible,
    extend_temp_kernel,
    pad_cost_to_go,
    padded_width,
    stage_kernel,
    stage_kernel_stencil,
    stage_numpy,
    stencil_coefficients,
    viable_temp_kernel,
)
from dp_benchmark.lanes import lane_coefficients, lane_tables, stage_lanes, tile_buffer
from dp_benchmark.problem import StageModel
from dp_benchmark.tables import SocTables, TempTables, temp_tables
from dp_benchmark.torch_stage import DTYPES, TorchStage

__all__ = [
    "KERNELS",
    "PARALLEL_MIN_EVALUATIONS",
    "ROW_BLOCK",
    "BackwardPass",
    "backward_pass",
    "terminal_cost",
    "terminal_slope",
]

ROW_BLOCK = 8  # SOC rows per block of the stencil kernel
# the stage kernels backward_pass can run
KERNELS = ("auto", "lanes", "numba", "fused", "numpy", "torch")
# Below this many evaluations per stage the kernel runs on one thread (a thread team's
# start-up and barrier cost more than they save, worst on a busy machine); the next
# stage's tables are built on another thread meanwhile.
PARALLEL_MIN_EVALUATIONS = 30_000_000


@dataclass
class BackwardPass:
    """What the backward pass hands to the forward pass and to the solution."""

    cost_to_go: np.ndarray  # float32/64 [n_stages + 1, n_soc + 2, n_temp] (2 padding rows)
    policy: np.ndarray | None  # uint16 [n_stages, n_soc, n_temp]
    t_viable_c: np.ndarray  # float64 [n_stages + 1, n_soc + 1], −inf padding row last
    evaluations: int
    time_s: float
    temp_side_s: float  # of which tabulating the T side (on its own thread)
    resumed_stages: int = 0  # stages read back from a checkpoint instead of solved
    checkpoint_s: float = 0.0  # time spent saving checkpoints (this run)
    kernel: str = ""  # the kernel the stages ran on ("auto": the one it chose)
    kernel_timings: dict[str, float] | None = None  # "auto"'s trials (AutoKernel.timings)


def terminal_slope(cost_bound: float, tol: float, factor: float = 10.0) -> float:
    """Slope of a penalty: overshooting by ``tol`` costs ``factor`` times ``cost_bound``."""
    return factor * max(cost_bound, 1e-12) / tol


def terminal_cost(
    soc: np.ndarray, model: StageModel, slope: float, dtype: str = "float32"
) -> np.ndarray:
    """J_N: zero on the terminal window, rising linearly (``slope`` per unit SOC) outside it.

    A linear penalty rather than a big-M: bilinear interpolation reproduces it exactly
    between grid points, so the terminal constraint does not shrink the feasible set by a
    grid cell per stage (which a big-M with conservative interpolation would, when one
    step moves SOC by less than one cell). The forward pass enforces the window exactly.
    """
    dist = np.maximum(model.soc_final_min - soc, 0.0) + np.maximum(soc - model.soc_final_max, 0.0)
    return (slope * dist).astype(dtype)


def backward_pass(
    model: StageModel,
    axes: GridAxes,
    st: SocTables,
    box: np.ndarray,
    slope: float,
    slope_t: float,
    *,
    progress: bool = False,
    store_policy: bool = True,
    kernel: str = "auto",
    tie_rtol: float = 4e-7,
    checkpoint: BackwardCheckpoint | None = None,
    device: str = "cpu",
    dtype: str = "float32",
) -> BackwardPass:
    """Solve J_k for every stage, from the last back to the first.

    Args:
        model: the stage model.
        axes: the grid.
        st: the SOC side on the grid (:func:`dp_benchmark.tables.soc_tables`).
        box: the reachable box per stage (:func:`dp_benchmark.reachability.reachable_box`).
        slope: the terminal penalty's slope per unit SOC (J_N and the unsolved rows).
        slope_t: the T_gen penalty's slope per kelvin past a row's feasible range.
        progress: show a progress bar with stages per second and the time left.
        store_policy: keep the uint16 policy of every stage.
        kernel: ``"auto"`` (the faster of ``"lanes"`` and ``"numba"`` on this solve's own
            stages, :mod:`dp_benchmark.auto_kernel`), ``"lanes"``
            (:func:`~dp_benchmark.lanes.stage_lanes`, SOC rows as SIMD
            lanes, where every next temperature is within one cell, else ``"fused"``),
            ``"numba"`` (the fused parallel stencil kernel under the same condition, else
            ``"fused"``), ``"fused"`` (the fused parallel gather kernel
            :func:`~dp_benchmark.kernels.stage_kernel` at every stage), ``"numpy"`` or
            ``"torch"`` (:class:`~dp_benchmark.torch_stage.TorchStage`). In float32 all
            of them give the same cost-to-go and policy.
        tie_rtol: ties within this fraction of the cost-to-go scale go to the lowest
            control index.
        checkpoint: resume from it if it holds completed stages, save into it every so
            often and on an interrupt.
        device: where the ``"torch"`` kernel runs (``"cpu"``, ``"cuda"``); the other
            kernels run on the CPU.
        dtype: of the cost-to-go and the stage arithmetic, ``"float32"`` or ``"float64"``
            (kernels ``"numpy"`` and ``"torch"``; the tables, tabulated in float32, are
            widened first).

    Raises:
        ValueError: for a kernel not in :data:`KERNELS`, a dtype not in :data:`DTYPES`, a
            dtype or a device the kernel does not run in.
        InfeasibleProblemError: at the first stage (from the end) whose whole box is
            infeasible.
        SolveInterrupted: on an interrupt (SIGINT) with a ``checkpoint``, once the stages
            completed are saved.
    """
    if kernel not in KERNELS:
        raise ValueError(f"unknown kernel {kernel!r}; expected one of {', '.join(KERNELS)}")
    n, dt = model.n_stages, model.dt_s
    n_s, n_t, _ = axes.shape
    per_stage = int(np.maximum(st.u_hi - st.u_lo, 0).sum()) * n_t
    threads = 1 if per_stage < PARALLEL_MIN_EVALUATIONS else numba.get_num_threads()
    stage_fn = _stage_function(kernel, device, dtype, threads, per_stage * n)
    cost_to_go = np.full((n + 1, n_s + 2, n_t), BIG, dtype)
    policy = np.zeros((n, n_s, n_t), np.uint16) if store_policy else None
    scratch_pol = None if store_policy else np.zeros((n_s, n_t), np.uint16)
    cost_to_go[n, :n_s] = terminal_cost(axes.soc, model, slope, dtype)[:, None]
    n_tp = padded_width(n_t)
    jp = np.zeros((n_s + 2, n_tp), np.float32)  # padded copy of J_{k+1} for the stencil kernel
    # the lane kernel's vector code exists only compiled: without numba's JIT (debugging)
    # its stages run on the gather kernel, and so do "auto"'s
    jit = not numba.config.DISABLE_JIT  # type: ignore[attr-defined]
    use_lanes = kernel in ("lanes", "auto") and jit
    auto = AutoKernel(box[:n]) if kernel == "auto" and jit else None
    lanes = lane_tables(st) if use_lanes else None
    tiles = tile_buffer(n_s + 2, n_t) if use_lanes else None  # J_{k+1} for "lanes"
    evaluations = 0
    t0 = time.perf_counter()
    t_side_s = 0.0

    def tables(k: int, needs: tuple[str, ...]) -> tuple[TempTables, dict, float]:
        """Stage k's T side and the coefficients of the kernels in ``needs`` (``None``
        where the kernel does not apply)."""
        ts = time.perf_counter()
        tt = temp_tables(model, axes, k, dt)
        coef = {}
        if "numba" in needs:
            coef["numba"] = stencil_coefficients(tt.t_idx, tt.t_w, tt.t_cost, n_tp)
        if "lanes" in needs and use_lanes:
            coef["lanes"] = lane_coefficients(tt.t_idx, tt.t_w, tt.t_cost)
        return tt, coef, time.perf_counter() - ts

    def needs(k: int) -> tuple[str, ...]:
        return auto.needs(k) if auto is not None else (kernel,)

    scale_next = abs_max_feasible(cost_to_go[n])
    t_viable = np.full((n + 1, n_s + 1), -np.inf)
    t_viable[n, :n_s] = model.t_gen_max_c
    arrays = {"cost_to_go": cost_to_go, "policy": policy, "t_viable": t_viable}
    prior_s, k_start = 0.0, n - 1
    restored = checkpoint.restore(arrays) if checkpoint is not None else None
    if restored is not None:
        k_start, scale_next = int(restored["next_stage"]), float(restored["scale_next"])
        evaluations, prior_s = int(restored["evaluations"]), float(restored["elapsed_s"])
        t_side_s = float(restored["temp_side_s"])
    # the loop's scalars after the last completed stage (what a checkpoint saves)
    state = LoopState(next_stage=k_start, scale_next=scale_next, evaluations=evaluations,
                      elapsed_s=prior_s, temp_side_s=t_side_s)  # fmt: skip
    pool = ThreadPoolExecutor(max_workers=1)
    saving = _saved_on_interrupt(checkpoint, arrays, state)
    with _progress(progress, n) as bar, pool, _numba_threads(threads), saving:
        task = bar.add_task("backward", total=n, rate="-", completed=n - 1 - k_start)
        if k_start >= 0:
            ahead = pool.submit(tables, k_start, needs(k_start))
        for k in range(k_start, -1, -1):
            tt, coef, t_tab = ahead.result()
            t_side_s += t_tab
            if k > 0:
                ahead = pool.submit(tables, k - 1, needs(k - 1))  # built while this one runs
            i0, i1, j0, j1, f0, f1 = (int(v) for v in box[k])
            j_next = cost_to_go[k + 1]
            scale = scale_next
            scale += abs_max_feasible(tt.t_cost)
            tie_tol = np.float32(tie_rtol * scale)
            sk = st
            u_lo = np.maximum(sk.u_lo, tt.u_first).astype(np.int32)
            u_hi = np.minimum(sk.u_hi, tt.u_last).astype(np.int32)
            u_hi = np.maximum(u_hi, u_lo)
            pol = policy[k] if policy is not None else scratch_pol
            name, timed = kernel, False
            if auto is not None:
                have = tuple(c for c in CANDIDATES if coef.get(c) is not None)
                name, timed = auto.kernel_at(k, have)
            tk = time.perf_counter()
            # the viable T_gen bound of this stage, for the forward pass
            viable_temp_kernel(
                t_viable[k + 1], sk.s_idx, sk.s_w, u_lo, u_hi, tt.t_next_c, axes.temp_c,
                model.t_gen_max_c, 0, n_s, t_viable[k],
            )  # fmt: skip
            if name == "lanes" and coef.get("lanes") is not None and lanes is not None:
                ev = stage_lanes(
                    j_next, sk.s_idx, lanes, u_lo, u_hi, coef["lanes"], i0, i1, j0, j1,
                    tie_tol, cost_to_go[k], pol, tiles,
                )  # fmt: skip
            elif name == "numba" and coef.get("numba") is not None:
                pad_cost_to_go(j_next, jp)
                ev = stage_kernel_stencil(
                    j_next, sk.s_idx, sk.s_w, u_lo, u_hi, coef["numba"], i0, i1, j0, j1,
                    tie_tol, ROW_BLOCK, cost_to_go[k], pol, jp,
                )  # fmt: skip
            else:
                ev = stage_fn(
                    j_next, sk.s_idx, sk.s_w, u_lo, u_hi, tt.t_idx, tt.t_w, tt.t_cost,
                    i0, i1, j0, j1, tie_tol, cost_to_go[k], pol,
                )  # fmt: skip
            if timed and auto is not None:
                auto.record(name, time.perf_counter() - tk, int(ev))
            evaluations += int(ev)
            if not (cost_to_go[k, i0:i1, j0:j1] < INFEASIBLE).any():
                raise empty_box_error(model, axes, st, tt, cost_to_go, box, k)
            _extend_rows(cost_to_go[k], axes.soc, i0, i1, j0, j1, f0, f1, slope)
            # the tie tolerance scales with the solved cost-to-go, not with the T penalty
            scale_next = abs_max_feasible(cost_to_go[k])
            extend_temp_kernel(cost_to_go[k], axes.temp_c, min(f0, i0), max(f1, i1), slope_t)
            el = time.perf_counter() - t0
            state.update(next_stage=k - 1, scale_next=scale_next, evaluations=evaluations,
                         elapsed_s=prior_s + el, temp_side_s=t_side_s)  # fmt: skip
            if checkpoint is not None and checkpoint.due():
                checkpoint.save(arrays, state)
            bar.update(task, advance=1, rate=f"{(k_start + 1 - k) / max(el, 1e-9):.1f}")
    backward_s = prior_s + time.perf_counter() - t0
    return BackwardPass(
        cost_to_go, policy, t_viable, evaluations, backward_s, t_side_s,
        resumed_stages=n - 1 - k_start,
        checkpoint_s=checkpoint.save_s if checkpoint is not None else 0.0,
        kernel=auto.result() if auto is not None else kernel,
        kernel_timings=auto.timings() if auto is not None else None,
    )  # fmt: skip


@contextmanager
def _saved_on_interrupt(checkpoint: BackwardCheckpoint | None, arrays: dict, state: LoopState):
    """On an interrupt, save the stages completed into ``checkpoint`` and raise
    :class:`SolveInterrupted` (a plain interrupt without a checkpoint)."""
    try:
        yield
    except KeyboardInterrupt:
        if checkpoint is None:
            raise
        checkpoint.save(arrays, state, wait=True)
        n = arrays["t_viable"].shape[0] - 1
        raise SolveInterrupted(n - 1 - int(state["next_stage"]), n, checkpoint.folder) from None


def _stage_function(kernel: str, device: str, dtype: str, threads: int, evaluations: int):
    """The stage function of ``kernel`` (called like :func:`~dp_benchmark.kernels.stage_numpy`)
    in ``dtype`` on ``device`` (torch on the CPU: on ``threads`` threads, as numba, compiled
    for a solve of ``evaluations`` or more); the stencil and lane kernels are called by the
    loop, with this one (the gather kernel) at the stages they do not apply to."""
    if dtype not in DTYPES:
        raise ValueError(f"unknown dtype {dtype!r}; expected one of {', '.join(DTYPES)}")
    if kernel == "torch":
        return TorchStage(device, dtype, threads=threads, evaluations=evaluations)
    if device != "cpu":
        raise ValueError(f"kernel {kernel!r} runs on the CPU only, not on {device!r}")
    if kernel == "numpy":
        return stage_numpy if dtype == "float32" else _widened(stage_numpy, dtype)
    if dtype != "float32":
        raise ValueError(
            f"kernel {kernel!r} runs in float32 only; float64 needs 'torch' or 'numpy'"
        )
    return stage_kernel


def _widened(fn, dtype: str):
    """``fn`` with the tables' weights and costs widened to ``dtype`` first."""

    def stage(j_next, s_idx, s_w, u_lo, u_hi, t_idx, t_w, t_cost, *rest):
        return fn(j_next, s_idx, s_w.astype(dtype), u_lo, u_hi, t_idx, t_w.astype(dtype),
                  t_cost.astype(dtype), *rest)  # fmt: skip

    return stage


def _progress(enabled: bool, total: int):
    """The backward pass's progress bar (a no-op unless ``enabled``)."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn("[bold]DP backward"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[rate]} stages/s"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        disable=not enabled,
        transient=False,
    )


@contextmanager
def _numba_threads(n: int):
    """Run the numba parallel regions of this thread on ``n`` threads, then restore."""
    before = numba.get_num_threads()
    numba.set_num_threads(n)
    try:
        yield
    finally:
        numba.set_num_threads(before)


def _extend_rows(j, soc, i0, i1, j0, j1, f0, f1, slope) -> None:
    """Fill reachable rows that cannot reach the terminal window with the linear extension
    of the nearest solved row (the terminal penalty's slope), clamped at big-M."""
    cols = slice(j0, j1)
    if f0 < i0:
        d = (soc[i0] - soc[f0:i0])[:, None]
        j[f0:i0, cols] = np.minimum(j[i0, cols][None, :] + slope * d, BIG)
    if f1 > i1:
        d = (soc[i1:f1] - soc[i1 - 1])[:, None]
        j[i1:f1, cols] = np.minimum(j[i1 - 1, cols][None, :] + slope * d, BIG)
