"""Problem export and import: the arrays round-trip and the file solves to the same cost."""

from __future__ import annotations

import numpy as np
import pytest

from dp_benchmark.export import axes_from_arrays, read_problem, write_problem
from dp_benchmark.grid import DPGrid, make_axes
from dp_benchmark.problem import PROBLEM_KEYS, ProblemError, TableStageModel
from dp_benchmark.solver import solve
from dp_benchmark.synthetic import synthetic_arrays


@pytest.mark.parametrize("suffix", [".npz", ".mat"])
def test_export_round_trip_solves_to_the_stored_cost(tmp_path, suffix):
    arrays = synthetic_arrays(n_stages=20)
    model = TableStageModel(arrays)
    axes = make_axes(DPGrid(0.004, 5.0, 4000.0), model)
    sol = solve(model, axes)
    arrays.update(
        soc_grid=axes.soc, temp_grid_c=axes.temp_c, p_batt_grid_w=axes.p_batt_w,
        optimal_cost=sol.optimal_cost_grid,
    )  # fmt: skip
    path = write_problem(tmp_path / f"problem{suffix}", arrays)
    data = read_problem(path)
    assert set(PROBLEM_KEYS) <= set(data)
    again = TableStageModel(data)
    sol2 = solve(again, axes_from_arrays(data))
    assert sol2.optimal_cost_grid == pytest.approx(float(np.ravel(data["optimal_cost"])[0]))
    np.testing.assert_array_equal(sol2.control_index, sol.control_index)


def test_export_refuses_missing_and_non_finite_arrays(tmp_path):
    arrays = synthetic_arrays(n_stages=5)
    with pytest.raises(ProblemError, match="optimal_cost"):
        write_problem(tmp_path / "p.npz", arrays)
    arrays["optimal_cost"] = np.nan
    with pytest.raises(ProblemError, match="non-finite"):
        write_problem(tmp_path / "p.npz", arrays)
    arrays["optimal_cost"] = 1.0
    with pytest.raises(ProblemError, match="file type"):
        write_problem(tmp_path / "p.csv", arrays)
