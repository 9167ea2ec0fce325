"""The torch stage kernel (CPU) against the numba kernels and the plain numpy stage.

In float32 the torch stage does the numba kernels' arithmetic operation for operation, so
whole solves agree to the bit; the tests ask for what the backend promises: the same
optimal cost (float32: 1e-5 relative, float64 against the float64 numpy stage: 1e-9), the
same controls where the optimum is unique, the same per-stage cost-to-go, and the same
infeasibility verdicts with the same stage and binding constraint.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch

from dp_benchmark.diagnostics import InfeasibleProblemError
from dp_benchmark.grid import DPGrid, load_grid, make_axes
from dp_benchmark.kernels import (
    BIG,
    INFEASIBLE,
    axis_index_weight,
    interp_cost_to_go,
    stage_kernel,
    stage_numpy,
)
from dp_benchmark.problem import PowertrainStageModel, TableStageModel
from dp_benchmark.solver import solve
from dp_benchmark.synthetic import synthetic_arrays
from dp_benchmark.tables import soc_tables, temp_tables
from dp_benchmark.torch_stage import TorchStage


def _stage_inputs(seed: int):
    """A synthetic stage with a random J_{k+1}, some of its grid states infeasible."""
    m = TableStageModel(synthetic_arrays(n_stages=5, seed=seed))
    ax = make_axes(DPGrid(0.004, 3.0, 3000.0), m)
    st = soc_tables(m, ax)
    tt = temp_tables(m, ax, 2, 1.0)
    n_s, n_t, _ = ax.shape
    rng = np.random.default_rng(seed)
    j = rng.uniform(0.0, 1.0, (n_s + 2, n_t)).astype(np.float32)
    j[n_s:] = BIG
    j[rng.random((n_s + 2, n_t)) < 0.05] = BIG
    u_lo = np.maximum(st.u_lo, tt.u_first).astype(np.int32)
    u_hi = np.maximum(np.minimum(st.u_hi, tt.u_last), u_lo).astype(np.int32)
    return st, tt, j, u_lo, u_hi


def _run(fn, st, tt, j, u_lo, u_hi, box, tol, dtype=np.float32):
    out = np.full(j.shape, BIG, dtype)
    pol = np.zeros((j.shape[0] - 2, j.shape[1]), np.uint16)
    s_w, t_w, t_cost = st.s_w, tt.t_w, tt.t_cost
    if dtype == np.float64 and fn is stage_numpy:  # the float64 reference: tables widened
        s_w, t_w, t_cost = s_w.astype(dtype), t_w.astype(dtype), t_cost.astype(dtype)
    ev = fn(j.astype(dtype), st.s_idx, s_w, u_lo, u_hi, tt.t_idx, t_w, t_cost, *box,
            np.float32(tol), out, pol)  # fmt: skip
    return out, pol, ev


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize(
    "block", [None, (5, 700), (3, 1)], ids=["default", "small-blocks", "one-row-blocks"]
)
def test_stage_equals_numba_and_numpy_bit_for_bit(seed, block):
    st, tt, j, u_lo, u_hi = _stage_inputs(seed)
    n_s, n_t = j.shape[0] - 2, j.shape[1]
    box = (2, n_s - 3, 1, n_t - 1)  # a box short of the grid on every side
    # a tolerance of the order of the values' spacing, so that the tie rule decides often
    tol = 2e-3
    ref = _run(stage_kernel, st, tt, j, u_lo, u_hi, box, tol)
    numpy_ref = _run(stage_numpy, st, tt, j, u_lo, u_hi, box, tol)
    got = _run(TorchStage(block=block), st, tt, j, u_lo, u_hi, box, tol)
    assert np.array_equal(ref[0], numpy_ref[0]) and np.array_equal(ref[1], numpy_ref[1])
    feasible = ref[0][:n_s] < INFEASIBLE
    assert feasible.any() and (~feasible[2 : n_s - 3, 1 : n_t - 1]).any()
    assert got[2] == ref[2]
    assert np.array_equal(got[0], ref[0])  # the box solved, the rest left as it was
    assert np.array_equal(got[1], ref[1])


@pytest.mark.parametrize("seed", [0, 1])
def test_float64_stage_equals_the_widened_numpy_stage(seed):
    st, tt, j, u_lo, u_hi = _stage_inputs(seed)
    n_s, n_t = j.shape[0] - 2, j.shape[1]
    box = (0, n_s, 0, n_t)
    ref = _run(stage_numpy, st, tt, j, u_lo, u_hi, box, 1e-3, np.float64)
    got = _run(TorchStage(dtype="float64", block=(7, 2000)), st, tt, j, u_lo, u_hi, box,
               1e-3, np.float64)  # fmt: skip
    feasible = ref[0][:n_s] < INFEASIBLE
    np.testing.assert_allclose(got[0][:n_s][feasible], ref[0][:n_s][feasible], rtol=1e-12)
    assert np.array_equal(got[0] >= INFEASIBLE, ref[0] >= INFEASIBLE)
    assert np.array_equal(got[1], ref[1])
    # and the float32 stage is its rounding, up to the tie tolerance (a near tie that
    # rounding decides the other way moves the value by at most that much)
    f32 = _run(TorchStage(), st, tt, j, u_lo, u_hi, box, 1e-3)
    err = np.abs(f32[0][:n_s][feasible] - ref[0][:n_s][feasible])
    assert (err <= 1e-3 + 1e-6 * np.abs(ref[0][:n_s][feasible])).all()
    assert np.mean(f32[1][:n_s][feasible] == ref[1][:n_s][feasible]) > 0.99


def test_a_failed_compile_falls_back_to_the_plain_ops():
    st, tt, j, u_lo, u_hi = _stage_inputs(0)
    n_s, n_t = j.shape[0] - 2, j.shape[1]
    box = (0, n_s, 0, n_t)
    ref = _run(stage_kernel, st, tt, j, u_lo, u_hi, box, 1e-3)
    stage = TorchStage(compile=True)  # torch.compile compiles at the first call only

    def broken(*args):
        raise RuntimeError("no C compiler")

    stage.fn = broken
    with pytest.warns(UserWarning, match="no C compiler"):
        got = _run(stage, st, tt, j, u_lo, u_hi, box, 1e-3)
    assert not stage.compiled
    assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])
    # the CPU stage compiles by default only for solves large enough to win it back
    assert not TorchStage().compiled and TorchStage(evaluations=10**11).compiled


def test_stage_refuses_a_cost_to_go_of_another_dtype():
    st, tt, j, u_lo, u_hi = _stage_inputs(0)
    with pytest.raises(ValueError, match="float64"):
        _run(TorchStage(dtype="float64"), st, tt, j, u_lo, u_hi, (0, 5, 0, 5), 0.0)


def _assert_same_solution(a, b, rtol):
    """Equal optimal and forward costs (``rtol``), controls and per-stage cost-to-go."""
    assert b.optimal_cost_grid == pytest.approx(a.optimal_cost_grid, rel=rtol)
    assert b.forward_cost == pytest.approx(a.forward_cost, rel=rtol)
    assert np.array_equal(a.control_index, b.control_index)
    assert a.evaluations == b.evaluations
    fa, fb = a.cost_to_go < INFEASIBLE, b.cost_to_go < INFEASIBLE
    assert np.array_equal(fa, fb)
    assert fa[:-1].any(axis=(1, 2)).all()  # every stage has feasible states
    np.testing.assert_allclose(b.cost_to_go[fa], a.cost_to_go[fa], rtol=rtol, atol=0)


def _synthetic(n_stages=60, **kw) -> TableStageModel:
    return TableStageModel(synthetic_arrays(n_stages=n_stages, **kw))


@pytest.fixture(scope="module")
def synthetic_solves():
    m = _synthetic(60)
    grid = DPGrid(0.002, 2.0, 2000.0)
    runs = {
        ("numba", "float32"): solve(m, grid),
        ("torch", "float32"): solve(m, grid, kernel="torch"),
        ("numpy", "float64"): solve(m, grid, kernel="numpy", dtype="float64"),
        ("torch", "float64"): solve(m, grid, kernel="torch", device="cpu", dtype="float64"),
    }
    return m, runs


def test_float32_solve_equals_numba(synthetic_solves):
    _, runs = synthetic_solves
    a, b = runs["numba", "float32"], runs["torch", "float32"]
    assert b.kernel == "torch" and b.device == "cpu" and b.dtype == "float32"
    assert b.cost_to_go.dtype == np.float32
    _assert_same_solution(a, b, rtol=1e-5)
    assert np.array_equal(a.policy, b.policy)
    np.testing.assert_array_equal(a.t_viable_c, b.t_viable_c)


def test_float64_solve_equals_the_float64_numpy_stage(synthetic_solves):
    _, runs = synthetic_solves
    a, b = runs["numpy", "float64"], runs["torch", "float64"]
    assert a.cost_to_go.dtype == b.cost_to_go.dtype == np.float64
    _assert_same_solution(a, b, rtol=1e-9)


def test_float64_solve_is_the_float32_optimum_within_its_rounding(synthetic_solves):
    m, runs = synthetic_solves
    a, b = runs["numba", "float32"], runs["torch", "float64"]
    assert b.optimal_cost_grid == pytest.approx(a.optimal_cost_grid, rel=1e-5)
    assert b.forward_cost == pytest.approx(a.forward_cost, rel=1e-5)
    # float64 is not float32: the cost-to-go differs past float32's rounding somewhere
    fa = a.cost_to_go < INFEASIBLE
    assert not np.array_equal(a.cost_to_go[fa], b.cost_to_go[fa].astype(np.float32))
    # the same controls where the optimum is unique: the forward pass's choice at stage k
    # is clear when the runner-up costs more by several tie tolerances (4e-7 of the cost)
    same = a.control_index == b.control_index
    margin = _decision_margin(m, a)
    clear = margin > 2e-6 * abs(a.optimal_cost_grid)
    assert clear.mean() > 0.2
    assert same[clear].all()


def _decision_margin(m, sol) -> np.ndarray:
    """Per stage, how much the forward pass's second-best control costs more than its
    chosen one (c_k·dt + J_{k+1} at the continuous state)."""
    ax, u = sol.axes, sol.axes.p_batt_w
    out = np.empty(m.n_stages)
    for k in range(m.n_stages):
        s = m.soc_side(np.full(u.size, sol.soc[k]), u)
        t = m.temp_side(k, np.full(u.size, sol.t_gen_c[k]), u)
        si, sw, son = axis_index_weight(s.soc_next, ax.soc[0], ax.soc[1] - ax.soc[0], ax.soc.size)
        ti, tw, ton = axis_index_weight(t.t_next_c, ax.temp_c[0], ax.temp_c[1] - ax.temp_c[0],
                                        ax.temp_c.size)  # fmt: skip
        ok = (s.reason == 0) & (t.reason == 0) & son & ton
        v = np.full(u.size, np.inf)
        v[ok] = t.cost[ok] * m.dt_s + interp_cost_to_go(sol.cost_to_go[k + 1], si[ok], sw[ok],
                                                        ti[ok], tw[ok])  # fmt: skip
        two = np.sort(v)[:2]
        out[k] = two[1] - two[0]
    return out


def test_mission_slice_equals_numba():
    """100 stages of munson-slope (fuel) on the quick grid."""
    from exms_gym.demand import compute_demand
    from exms_gym.missions import load_mission
    from exms_gym.powertrain import Powertrain

    pt = Powertrain(objective="fuel")
    demand = compute_demand(load_mission("munson-slope"), pt.cfg)
    m = PowertrainStageModel(pt, demand.p_req_w[:100], demand.dt_s)
    grid = load_grid("quick")
    a = solve(m, grid)
    b = solve(m, grid, kernel="torch")
    _assert_same_solution(a, b, rtol=1e-5)
    assert a.forward_cost > 0


def _peak_model(t_max_c: float, start: int = 60, stop: int = 80) -> TableStageModel:
    p = np.full(100, 60e3)
    p[start:stop] = 200e3
    arrays = synthetic_arrays(p_req_w=p)
    arrays["t_gen_max_c"] = t_max_c
    return TableStageModel(arrays)


@pytest.mark.parametrize(
    "case",
    ["dead-end", "load-too-high"],
)
def test_same_infeasibility_verdict_stage_and_binding_constraint(case):
    if case == "dead-end":  # a 200 kW peak under a 33 °C limit: found by the forward pass
        m, grid = _peak_model(33.0), DPGrid(0.002, 2.0, 2000.0)
    else:  # a load above what genset and battery give: refused before the backward pass
        p = synthetic_arrays(n_stages=30)["p_req_w"].copy()
        p[7] = 400e3
        m, grid = _synthetic(30, p_req_w=p), DPGrid(0.004, 5.0, 4000.0)
    errors = []
    for kernel, dtype in (("numba", "float32"), ("torch", "float32"), ("torch", "float64")):
        with pytest.raises(InfeasibleProblemError) as err:
            solve(m, grid, kernel=kernel, dtype=dtype)
        errors.append(err.value)
    ref = errors[0]
    assert ref.reason == ("T_GEN_HIGH" if case == "dead-end" else "P_GEN_HIGH")
    for e in errors[1:]:
        assert (e.stage, e.reason, e.binding) == (ref.stage, ref.reason, ref.binding)
    assert str(errors[1]) == str(ref)


def test_kernel_dtype_and_device_are_checked():
    m = _synthetic(5)
    grid = DPGrid(0.004, 5.0, 4000.0)
    with pytest.raises(ValueError, match="float32 only"):
        solve(m, grid, kernel="numba", dtype="float64")
    with pytest.raises(ValueError, match="dtype"):
        solve(m, grid, kernel="torch", dtype="float16")
    with pytest.raises(ValueError, match="CPU only"):
        solve(m, grid, kernel="fused", device="cuda")
    if torch.cuda.is_available():  # a CUDA build on a GPU machine: the same optimum
        a, b = solve(m, grid), solve(m, grid, kernel="torch", device="cuda")
        assert b.optimal_cost_grid == pytest.approx(a.optimal_cost_grid, rel=1e-5)
    else:
        with pytest.raises(ValueError, match="no CUDA device"):
            solve(m, grid, kernel="torch", device="cuda")


def test_importing_the_solver_does_not_import_torch():
    code = (
        "import sys, dp_benchmark.solver, dp_benchmark.backward, dp_benchmark.torch_stage; "
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_cli_solves_with_the_torch_backend(tmp_path):
    import json

    import pandas as pd
    from typer.testing import CliRunner

    from agents.cli import app

    t = np.arange(41.0)
    cycle = tmp_path / "short.csv"
    pd.DataFrame({"time_s": t, "speed_mps": np.minimum(0.4 * t, 8.0), "grade": 0.01}).to_csv(
        cycle, index=False
    )
    run = CliRunner().invoke
    res = run(app, ["dp", "export", "--cycle", str(cycle), "--out", str(tmp_path / "p.npz"),
                    "--no-progress"])  # fmt: skip
    assert res.exit_code == 0, res.output
    written = {}
    for dtype in ("float32", "float64"):
        out = tmp_path / dtype
        res = run(app, ["dp", "solve", "--problem", str(tmp_path / "p.npz"), "--out", str(out),
                        "--backend", "torch", "--device", "cpu", "--dtype", dtype,
                        "--no-progress"])  # fmt: skip
        assert res.exit_code == 0, res.output
        written[dtype] = json.loads((out / "summary.json").read_text())
    stored = written["float32"]["stored_optimal_cost"]  # the numba solve of the export
    assert written["float32"]["optimal_cost"] == pytest.approx(stored, rel=1e-9)
    assert written["float64"]["optimal_cost"] == pytest.approx(stored, rel=1e-5)
    res = run(app, ["dp", "solve", "--problem", str(tmp_path / "p.npz"), "--out",
                    str(tmp_path / "x"), "--backend", "jax", "--no-progress"])  # fmt: skip
    assert res.exit_code == 2 and "unknown backend 'jax'" in res.output
    res = run(app, ["dp", "solve", "--problem", str(tmp_path / "p.npz"), "--out",
                    str(tmp_path / "y"), "--dtype", "float64", "--no-progress"])  # fmt: skip
    assert res.exit_code == 2 and "runs in float32 on the CPU" in res.output
    assert not (tmp_path / "y").exists()  # refused before any work
