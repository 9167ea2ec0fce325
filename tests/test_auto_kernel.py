"""Kernel "auto" (the solver's default): it times the lane and stencil kernels on the
solve's own large stages, runs the rest on the faster one, and changes no result."""

from __future__ import annotations

import time

import numpy as np
import pytest

import dp_benchmark.auto_kernel as auto_kernel
import dp_benchmark.backward as backward
from dp_benchmark.auto_kernel import CANDIDATES, MIN_BOX_SHARE, RECHECK, TRIALS, AutoKernel
from dp_benchmark.grid import DPGrid
from dp_benchmark.kernels import stage_kernel_stencil
from dp_benchmark.lanes import stage_lanes
from dp_benchmark.problem import TableStageModel
from dp_benchmark.solver import solve
from dp_benchmark.synthetic import synthetic_arrays

KEYS = ("cost_to_go", "policy", "t_viable_c", "p_batt_w", "soc", "t_gen_c", "stage_cost")


@pytest.fixture(scope="module")
def problem():
    return TableStageModel(synthetic_arrays(n_stages=40, seed=5)), DPGrid(0.002, 2.0, 2000.0)


def _counted(monkeypatch, delay_s: dict[str, float]):
    """Count each vector kernel's calls; ``delay_s`` slows a kernel by that much per call."""
    calls = {name: 0 for name in CANDIDATES}
    real = {"lanes": stage_lanes, "numba": stage_kernel_stencil}
    attr = {"lanes": "stage_lanes", "numba": "stage_kernel_stencil"}
    for name in CANDIDATES:

        def run(*args, _name=name):
            calls[_name] += 1
            time.sleep(delay_s.get(_name, 0.0))
            return real[_name](*args)

        monkeypatch.setattr(backward, attr[name], run)
    return calls


def test_auto_gives_both_kernels_results_to_the_bit_and_names_its_choice(problem):
    m, grid = problem
    auto, lanes, stencil = (solve(m, grid, kernel=k) for k in ("auto", "lanes", "numba"))
    for key in KEYS:
        np.testing.assert_array_equal(getattr(auto, key), getattr(lanes, key), err_msg=key)
        np.testing.assert_array_equal(getattr(auto, key), getattr(stencil, key), err_msg=key)
    assert auto.evaluations == lanes.evaluations
    assert auto.kernel in CANDIDATES and (lanes.kernel, stencil.kernel) == ("lanes", "numba")
    for name in CANDIDATES:
        assert auto.timings[f"auto_{name}_ns_per_evaluation"] > 0.0


@pytest.mark.parametrize("slow", CANDIDATES)
def test_auto_runs_the_other_stages_on_the_faster_kernel(problem, monkeypatch, slow):
    """A kernel slowed by 20 ms a call loses its trials; after them it runs only on the
    rechecks (every 4th stage here), and every stage runs one of the two."""
    m, grid = problem
    fast = next(c for c in CANDIDATES if c != slow)
    calls = _counted(monkeypatch, {slow: 0.02})
    monkeypatch.setattr(auto_kernel, "RECHECK", 4)
    sol = solve(m, grid, kernel="auto")
    assert sol.kernel == fast
    untimed, rechecks = _schedule(problem, 4)
    assert rechecks > 0
    assert calls[slow] == TRIALS + (slow == CANDIDATES[0]) * untimed + rechecks
    assert sum(calls.values()) == m.n_stages
    ns = {c: sol.timings[f"auto_{c}_ns_per_evaluation"] for c in CANDIDATES}
    assert ns[slow] > ns[fast]
    assert sol.timings[f"auto_{slow}_timed_stages"] == TRIALS + rechecks


def _schedule(problem, recheck: int) -> tuple[int, int]:
    """(the stages run untimed before both kernels have their trials, the rechecks after)
    of the test problem, on whose every stage both kernels apply."""
    m, grid = problem
    from dp_benchmark.grid import make_axes
    from dp_benchmark.reachability import reachable_box
    from dp_benchmark.tables import soc_tables

    axes = make_axes(grid, m)
    box, _ = reachable_box(m, axes, soc_tables(m, axes))
    b = box[: m.n_stages]
    area = (b[:, 1] - b[:, 0]) * (b[:, 3] - b[:, 2])
    large = area >= MIN_BOX_SHARE * area.max()
    order = list(range(m.n_stages - 1, -1, -1))
    timed = [k for k in order if large[k]]
    last_trial = timed[2 * TRIALS - 1]
    untimed = sum(1 for k in order if k > last_trial and not large[k])
    rechecks = sum(1 for k in timed if k < last_trial and k % recheck == 0)
    return untimed, rechecks


def test_trials_alternate_on_large_stages_and_rechecks_keep_timing_the_other():
    # stage 120 small, 0..119 large (the backward pass starts at the last stage)
    box = np.array([[0, 10, 0, 10, 0, 10]] * 120 + [[0, 1, 0, 10, 0, 1]])
    race = AutoKernel(box)
    both = CANDIDATES
    assert race.needs(120) == both
    assert race.kernel_at(120, both) == (CANDIDATES[0], False)  # under MIN_BOX_SHARE
    assert race.kernel_at(119, ("numba",)) == ("numba", False)  # only one applies
    assert race.kernel_at(119, ()) == (CANDIDATES[0], False)  # neither: the gather kernel
    order = []
    times = {"lanes": [5.0, 1.0, 9.0], "numba": [2.0, 2.0, 2.0]}
    for k in range(119, 113, -1):
        name, timed = race.kernel_at(k, both)
        assert timed
        order.append(name)
        race.record(name, times[name].pop(0), 1)
    assert order == ["lanes", "numba"] * TRIALS
    # the lanes' fastest time (1.0) beats the stencil's (2.0), though not on average
    assert race.chosen == race.result() == "lanes"  # 3 timed stages each: the first
    assert race.needs(113) == ("lanes",) and race.needs(RECHECK) == both
    assert race.kernel_at(113, both) == ("lanes", True)
    assert race.kernel_at(113, ("numba",)) == ("numba", False)  # its coefficients only
    assert race.kernel_at(RECHECK, both) == ("numba", True)
    # the lanes slow down: their last three times are all above the stencil's best
    for _ in range(TRIALS):
        race.record("lanes", 3.0, 1)
    assert race.chosen == "numba" and race.kernel_at(RECHECK, both) == ("lanes", True)
    assert race.result() == "lanes"  # the kernel of the most timed stages so far
    assert race.timings() == {
        "auto_lanes_ns_per_evaluation": 3e9, "auto_lanes_timed_stages": 6.0,
        "auto_numba_ns_per_evaluation": 2e9, "auto_numba_timed_stages": 3.0,
    }  # fmt: skip


def test_without_enough_stages_for_the_trials_the_first_candidate_stands():
    race = AutoKernel(np.array([[0, 4, 0, 4, 0, 4]] * 3))
    for k in (2, 1, 0):
        name, _ = race.kernel_at(k, CANDIDATES)
        race.record(name, 1.0, 10)
    assert race.chosen is None and race.result() == CANDIDATES[0]
    assert AutoKernel(np.array([[0, 4, 0, 4, 0, 4]])).result() == CANDIDATES[0]


def test_the_backend_option_names_auto_first():
    from agents.dp_runs import BACKENDS, solver_kernel
    from agents.inputs import InputError

    assert BACKENDS[0] == "auto" and set(BACKENDS) == {"auto", *CANDIDATES, "torch"}
    assert [solver_kernel(b) for b in BACKENDS] == list(BACKENDS)
    assert set(BACKENDS) <= set(backward.KERNELS)
    for kernel in ("auto", "lanes"):
        for bad in ((kernel, "cuda", "float32"), (kernel, "cpu", "float64")):
            with pytest.raises(InputError, match=f"the {kernel} backend runs in float32 on"):
                solver_kernel(*bad)
    with pytest.raises(InputError, match="expected auto, lanes, numba or torch"):
        solver_kernel("jax")
