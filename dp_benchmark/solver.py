"""Dynamic Programming over (SOC, T_gen) with control P_batt: the solver's entry point.

Backward pass (Bellman, :mod:`dp_benchmark.backward`): J_N = 0 on the terminal window of
SOC, rising linearly outside it; J_k(x) = min_u c_k(x, u)·dt + J_{k+1}(f_k(x, u)),
J_{k+1} interpolated bilinearly on the grid (:mod:`dp_benchmark.kernels`), the two halves
of the stage model tabulated on the grid by :mod:`dp_benchmark.tables`. Reachability
pruning (:mod:`dp_benchmark.reachability`) restricts every stage to the box of grid states
that are both reachable from (SOC_0, T_0) (forward bounds) and able to reach the terminal
window (backward bounds on SOC). The cost-to-go of every stage is kept in float32 and the
policy as uint16 control indices, on the host.

The stage kernel is chosen by ``kernel=``: ``"auto"`` (the default: whichever of the next
two runs this solve's stages faster, timed on its own large stages,
:mod:`dp_benchmark.auto_kernel`), ``"lanes"`` (SOC rows as SIMD lanes,
:mod:`dp_benchmark.lanes`), ``"numba"`` (the fused parallel stencil kernel),
``"fused"``, ``"numpy"`` (the plain reference) or ``"torch"``
(:mod:`dp_benchmark.torch_stage`: the same stage in torch, with ``device="cpu"`` or
``"cuda"``); ``dtype="float64"`` keeps the cost-to-go and does the stage arithmetic in
float64 (kernels ``"torch"`` and ``"numpy"``). Every kernel solves the same problem over the
same tables with the same tie rule: in float32 they agree to rounding, and the forward pass
(numpy, the same for every kernel) reads the cost-to-go from the same host array.

Forward pass (:mod:`dp_benchmark.forward`): from the continuous initial state, at every
stage every control is evaluated at the actual state and the one minimizing
c_k·dt + J_{k+1} (interpolated) is applied; the state follows the model's continuous
dynamics, not the grid. The backward pass also keeps, per stage and SOC row, the highest
T_gen from which the rest of the mission can be run without breaking a T-side constraint
(the viable bound); the forward pass prefers controls whose next state stays below it and
backtracks (bounded) when it meets a dead end anyway
(:func:`dp_benchmark.forward.forward_pass`).

An infeasible problem is refused with :class:`InfeasibleProblemError`
(:mod:`dp_benchmark.diagnostics`), naming the stage and the binding constraint: before the
backward pass where the forward bounds show it (no feasible control from any reachable
state, or the terminal window out of reach), otherwise at the first stage (from the end)
where no grid state is feasible, or in the forward pass at a dead end it cannot undo.

What the two costs of a solution guarantee, with V0 the true optimum of the continuous
problem (tested against exhaustive enumeration in ``tests/test_dp_enumeration.py``):

- the forward cost F is the cost of a feasible path of the continuous model, so F >= V0;
- J0 (``optimal_cost_grid``) bounds V0 in neither direction. The interpolated cost-to-go
  between grid states is the weighted mean of its neighbours' optimal costs, while the
  true cost-to-go can exceed all of them (the neighbours' discrete-control plans may miss
  the terminal window from the state in between, and where the best control switches the
  cost-to-go has a concave kink that the chord passes below). J0 is the optimum of a
  relaxation in which the state jumps to a grid neighbour with the interpolation
  weights, and it undershoots V0 on coarse grids (by up to 3.5 % on the test problems).
  What holds is J0 <= V0 + J_N(x*_N) − Σ_k σ_k(x*_k), σ_k the interpolation defect along
  the optimal path, so that both |J0 − V0| and F − V0 are at most
  B = |F − J0| + max(0, J_N(x*_N) − Σ σ), a bound that shrinks with the grid.

:func:`solve` sets the problem up (axes, SOC tables, reachable box, penalty slopes), runs
the backward pass, then the forward pass, and gathers both in a :class:`DPSolution`. With
a :class:`~dp_benchmark.checkpoint.Checkpointing` the backward pass is checkpointed under
its folder, keyed by the problem's digest: an interrupted solve
(:class:`~dp_benchmark.checkpoint.SolveInterrupted`) run again resumes where it stopped,
to the same result, and the checkpoint is removed once the solve is complete.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dp_benchmark.backward import backward_pass, terminal_slope
from dp_benchmark.checkpoint import BackwardCheckpoint, Checkpointing, problem_key
from dp_benchmark.diagnostics import InfeasibleProblemError
from dp_benchmark.forward import forward_pass
from dp_benchmark.grid import DPGrid, GridAxes, load_grid, make_axes
from dp_benchmark.problem import StageModel
from dp_benchmark.reachability import reachable_box
from dp_benchmark.tables import soc_tables

__all__ = [
    "T_PENALTY_FACTOR",
    "TERMINAL_STAGES",
    "DPSolution",
    "InfeasibleProblemError",
    "solve",
]

# Slope of the T_gen penalty past the feasible T range, as the fraction of the cost bound
# that one T cell costs. Bilinear interpolation with sub-cell moves smears the penalty's
# kink over a few cells (upwind numerical diffusion), so a steep slope would leak into
# states that never come near the limit; the forward pass enforces the limit exactly.
T_PENALTY_FACTOR = 0.01
# Stages' worth of the most expensive running cost that missing the terminal window by its
# tolerance costs (the terminal penalty's slope, see solve()).
TERMINAL_STAGES = 10.0


@dataclass
class DPSolution:
    """Everything a solve produces; the trajectory is the forward pass at continuous state."""

    axes: GridAxes
    cost_to_go: np.ndarray  # float32 (float64) [n_stages + 1, n_soc + 2, n_temp], 2 padding rows
    policy: np.ndarray | None  # uint16 [n_stages, n_soc, n_temp]
    # int64 [n_stages + 1, 6]: solved SOC rows [lo, hi), T_gen columns [lo, hi), SOC rows
    # reachable from SOC_0 [lo, hi) (see :func:`dp_benchmark.reachability.reachable_box`)
    box: np.ndarray
    p_batt_w: np.ndarray  # [n_stages] chosen controls
    control_index: np.ndarray  # [n_stages]
    soc: np.ndarray  # [n_stages + 1]
    t_gen_c: np.ndarray  # [n_stages + 1]
    stage_cost: np.ndarray  # [n_stages], running cost · dt along the forward pass
    optimal_cost_grid: float  # J_0 interpolated at the initial state
    forward_cost: float  # sum of stage costs of the forward pass
    backward_time_s: float
    forward_time_s: float
    evaluations: int
    storage_bytes: int
    kernel: str
    timings: dict[str, float] = field(default_factory=dict)
    # float64 [n_stages + 1, n_soc + 1]: the viable T_gen bound per stage and SOC row (a −inf
    # padding row last); see :func:`dp_benchmark.kernels.viable_temp_kernel`
    t_viable_c: np.ndarray | None = None
    backtracks: int = 0  # stages the forward pass undid after meeting a dead end
    device: str = "cpu"  # where the stage kernel ran
    dtype: str = "float32"  # of the cost-to-go and the stage arithmetic

    @property
    def solve_time_s(self) -> float:
        return self.backward_time_s + self.forward_time_s + self.timings.get("setup_s", 0.0)

    @property
    def evaluations_per_s(self) -> float:
        return self.evaluations / max(self.backward_time_s, 1e-12)


def solve(
    model: StageModel,
    grid: DPGrid | GridAxes | str | Path,
    *,
    progress: bool = False,
    store_policy: bool = True,
    kernel: str = "auto",
    tie_rtol: float = 4e-7,
    checkpoint: Checkpointing | None = None,
    device: str = "cpu",
    dtype: str = "float32",
) -> DPSolution:
    """Solve the DP problem of ``model`` on ``grid``.

    Args:
        model: the stage model (:class:`~dp_benchmark.problem.PowertrainStageModel` or
            :class:`~dp_benchmark.problem.TableStageModel`).
        grid: a :class:`DPGrid` (bounds resolved against the model), ready axes, or a
            grid's name or YAML file (:func:`dp_benchmark.grid.load_grid`).
        progress: show a progress bar with stages per second and the time left.
        store_policy: keep the uint16 policy of every stage (not needed by the forward
            pass, which re-minimizes; ``False`` saves 2 bytes per state and stage).
        kernel: ``"auto"`` (the faster of ``"lanes"`` and ``"numba"``, measured on the
            solve's own stages; the solution's ``kernel`` names the one chosen),
            ``"lanes"`` (SOC rows as SIMD lanes where every next temperature is
            within one cell of its grid temperature, else the gather kernel), ``"numba"``
            (fused parallel kernel, the stencil form under the same condition),
            ``"fused"`` (the fused parallel gather kernel at every stage) or ``"numpy"``
            (plain vectorized) or ``"torch"`` (the same stage in torch, on ``device``); see
            :func:`dp_benchmark.backward.backward_pass`.
        tie_rtol: ties within this fraction of the cost-to-go scale go to the lowest
            control index.
        device: where the ``"torch"`` kernel runs: ``"cpu"`` or ``"cuda"`` (``"cuda:N"``).
        dtype: ``"float32"`` or ``"float64"`` (kernels ``"torch"`` and ``"numpy"``): the
            type of the cost-to-go and of the stage arithmetic.
        checkpoint: checkpoint the backward pass (and resume it) under this folder.

    Raises:
        InfeasibleProblemError: the DP finds no feasible control sequence on the grid.
        SolveInterrupted: interrupted with a ``checkpoint``, the completed stages saved.
    """
    t_setup = time.perf_counter()
    if isinstance(grid, str | Path):
        grid = load_grid(grid)
    if not isinstance(grid, DPGrid | GridAxes):
        raise TypeError(
            f"grid must be a DPGrid, GridAxes, or a grid's name or file (quick, reference, "
            f"paper, FILE.yaml), got {type(grid).__name__}"
        )
    axes = grid if isinstance(grid, GridAxes) else make_axes(grid, model)
    n = model.n_stages
    n_u = axes.shape[2]
    if n_u > np.iinfo(np.uint16).max:
        raise ValueError(f"{n_u} controls do not fit the uint16 policy; coarsen d_p_batt_w")
    st = soc_tables(model, axes)
    box, cost_bound = reachable_box(model, axes, st)
    tol = max(0.5 * (model.soc_final_max - model.soc_final_min), axes.soc[1] - axes.soc[0])
    # Missing the SOC window by its tolerance costs as much as the TERMINAL_STAGES most
    # expensive stages: far more than that much charge is worth, yet a slope of the order of
    # the cost-to-go's own, so that bilinear interpolation does not smear a cliff into the
    # interior (a slope of ten whole-mission costs per tolerance biased the cost-to-go by
    # 10-20 % and made the optimum lose to a charge-sustaining ECMS by about 5 %).
    slope = terminal_slope(cost_bound / max(n, 1), tol, TERMINAL_STAGES)
    slope_t = terminal_slope(cost_bound, axes.temp_c[1] - axes.temp_c[0], T_PENALTY_FACTOR)
    ckpt = None
    if checkpoint is not None:
        from dp_benchmark.source import source_digest

        # one folder per problem; a checkpoint of another version of the solver in it is
        # not resumed (its key differs) but replaced
        name = problem_key(model, axes, st, box, slope, slope_t, kernel, tie_rtol,
                           store_policy, checkpoint.key)  # fmt: skip
        ckpt = BackwardCheckpoint(Path(checkpoint.folder) / name, f"{name}-{source_digest()}",
                                  checkpoint.every_s, checkpoint.resume)  # fmt: skip
    setup_s = time.perf_counter() - t_setup

    try:
        bw = backward_pass(
            model, axes, st, box, slope, slope_t,
            progress=progress, store_policy=store_policy, kernel=kernel, tie_rtol=tie_rtol,
            device=device, dtype=dtype, checkpoint=ckpt,
        )  # fmt: skip
        tf = time.perf_counter()
        fwd = forward_pass(model, axes, bw.cost_to_go, tie_rtol, bw.t_viable_c)
        forward_s = time.perf_counter() - tf
    except KeyboardInterrupt:  # the checkpoint is kept for the rerun
        if ckpt is not None:
            ckpt.close()
        raise
    except BaseException:  # an infeasible problem (or a failure) has nothing to resume
        if ckpt is not None:
            ckpt.discard()
        raise
    cost_to_go, policy, t_viable = bw.cost_to_go, bw.policy, bw.t_viable_c
    timings = {"setup_s": setup_s, "temp_side_s": bw.temp_side_s, **(bw.kernel_timings or {})}
    if ckpt is not None:
        ckpt.close()
        timings.update(checkpoint_s=bw.checkpoint_s, checkpoint_write_s=ckpt.write_s,
                       checkpoint_saves=float(ckpt.saves),
                       checkpoint_disk_mb=ckpt.disk_bytes() / 1e6,
                       resumed_stages=float(bw.resumed_stages))  # fmt: skip
        ckpt.discard()
    storage = cost_to_go.nbytes + t_viable.nbytes + (policy.nbytes if policy is not None else 0)
    return DPSolution(
        axes=axes,
        cost_to_go=cost_to_go,
        policy=policy,
        box=box,
        backward_time_s=bw.time_s,
        forward_time_s=forward_s,
        evaluations=bw.evaluations,
        storage_bytes=int(storage),
        kernel=bw.kernel,
        timings=timings,
        t_viable_c=t_viable,
        device=device,
        dtype=dtype,
        **fwd,
    )
