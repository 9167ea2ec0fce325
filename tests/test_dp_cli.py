"""`exms dp export`, `solve --problem` and `compare` on a short cycle."""

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from agents.cli import app


def _cycle(tmp_path):
    t = np.arange(41.0)
    v = np.minimum(0.4 * t, 8.0)
    path = tmp_path / "short.csv"
    pd.DataFrame({"time_s": t, "speed_mps": v, "grade": 0.01}).to_csv(path, index=False)
    return path


def test_export_then_solve_the_exported_problem(tmp_path):
    cyc = _cycle(tmp_path)
    run = CliRunner().invoke
    res = run(app, ["dp", "export", "--cycle", str(cyc), "--objective", "heat_exergy",
                    "--out", str(tmp_path / "p.npz"), "--no-progress"])  # fmt: skip
    assert res.exit_code == 0, res.output
    with np.load(tmp_path / "p.npz") as z:
        for key in ("p_req_w", "soc_grid", "running_cost", "gen_loss_w", "optimal_cost"):
            assert key in z.files and np.isfinite(z[key]).all(), key
        optimal = float(z["optimal_cost"])
    res = run(app, ["dp", "solve", "--problem", str(tmp_path / "p.npz"),
                    "--out", str(tmp_path / "sol"), "--no-progress"])  # fmt: skip
    assert res.exit_code == 0, res.output
    summ = json.loads((tmp_path / "sol" / "summary.json").read_text())
    assert summ["stored_optimal_cost"] == optimal
    assert abs(summ["optimal_cost"] - optimal) <= 1e-9 * abs(optimal)
    # the written controls are a feasible path of the exported problem whose stage costs
    # add up to the summary's forward cost, and that ends in the terminal window
    from dp_benchmark.problem import TableStageModel

    p_batt = np.loadtxt(tmp_path / "sol" / "p_batt_w.csv", delimiter=",")
    with np.load(tmp_path / "p.npz") as z:
        model = TableStageModel(dict(z))
    assert p_batt.shape == (model.n_stages,)
    soc, t, total = model.soc_initial, model.t_gen_initial_c, 0.0
    for k, pb in enumerate(p_batt):
        s, g = (
            model.soc_side(np.array(soc), np.array(pb)),
            model.temp_side(k, np.array(t), np.array(pb)),
        )
        assert int(s.reason) == 0 and int(g.reason) == 0, k
        total += float(g.cost) * model.dt_s
        soc, t = float(s.soc_next), float(g.t_next_c)
    assert model.soc_final_min <= soc <= model.soc_final_max
    assert total == pytest.approx(summ["forward_cost"], rel=1e-9)
    assert summ["soc_final"] == pytest.approx(soc, abs=1e-12)


def test_compare_writes_the_three_strategies_and_resumes(tmp_path):
    cyc = _cycle(tmp_path)
    out = tmp_path / "cmp"
    args = ["dp", "compare", "--cycle", str(cyc), "--out", str(out), "--no-progress"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    for name in (
        "fig24_summary.png",
        "power_split.png",
        "states.png",
        "cumulative.png",
        "table3.md",
    ):
        assert (out / name).is_file(), name
    heat = {o: json.loads((out / o / "summary.json").read_text())["heat_exergy_mj"]
            for o in ("fuel", "exergy_destruction", "heat_exergy")}  # fmt: skip
    assert heat["heat_exergy"] <= min(heat.values()) * (1 + 1e-3)
    _table3_holds_the_summaries(out)
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0 and again.output.count("already solved") == 3
    assert "| solve time [s] |" in again.output  # the table printed as written, unmangled


def _table3_holds_the_summaries(out):
    """Each row of table3.md shows the numbers of its objective's summary.json."""
    rows = [line.strip("|").split("|") for line in (out / "table3.md").read_text().splitlines()
            if line.startswith("| ") and not line.startswith(("| objective", "| ---"))]  # fmt: skip
    assert [r[0].strip() for r in rows] == ["fuel", "exergy_destruction", "heat_exergy"]
    for objective, *cells in rows:
        s = json.loads((out / objective.strip() / "summary.json").read_text())
        shown = [c.strip() for c in cells]
        assert shown == [f"{s['solve_time_s']:.1f}", f"{s['evaluations_per_s']:.3g}",
                         f"{s['fuel_kg']:.3f}", f"{s['exergy_destruction_mj']:.2f}",
                         f"{s['heat_exergy_mj']:.2f}"], objective  # fmt: skip


def test_compare_reports_an_infeasible_objective_and_draws_the_others(tmp_path, monkeypatch):
    import agents.dp_runs as dp_runs
    from dp_benchmark.diagnostics import InfeasibleProblemError

    solve_one = dp_runs.solve_mission

    def refuse_destruction(out, **kwargs):
        if kwargs["objective"] == "exergy_destruction":
            raise InfeasibleProblemError("infeasible problem: T_GEN_HIGH", 7, "T_GEN_HIGH")
        return solve_one(out, **kwargs)

    monkeypatch.setattr(dp_runs, "solve_mission", refuse_destruction)
    out = tmp_path / "cmp"
    res = CliRunner().invoke(app, ["dp", "compare", "--cycle", str(_cycle(tmp_path)),
                                   "--out", str(out), "--no-progress"])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "exergy_destruction: infeasible problem" in res.output
    table = (out / "table3.md").read_text()
    assert "| exergy_destruction | infeasible (T_GEN_HIGH at stage 7) |" in table
    assert (out / "fig24_summary.png").is_file() and (out / "power_split.png").is_file()
    assert not (out / "exergy_destruction" / "summary.json").exists()


def test_bad_inputs_exit_with_code_2_and_the_reason(tmp_path):
    import pytest

    from agents.dp_runs import build_problem

    run = CliRunner().invoke
    res = run(app, ["dp", "solve", "--out", str(tmp_path / "a"), "--no-progress"])
    assert res.exit_code == 2 and "exactly one of --mission or --cycle" in res.output
    res = run(app, ["dp", "solve", "--mission", "nope", "--out", str(tmp_path / "b")])
    assert res.exit_code == 2 and "unknown mission 'nope'" in res.output
    with pytest.raises(ValueError, match="exactly one"):
        build_problem(mission="munson", cycle=str(_cycle(tmp_path)))


def test_a_cuda_device_torch_does_not_see_is_refused_before_any_work(monkeypatch):
    import torch

    from agents.dp_runs import solver_kernel
    from agents.inputs import InputError

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(InputError, match="sees no CUDA device; give --device cpu") as err:
        solver_kernel("torch", "cuda")
    assert err.value.argument == "device"
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    with pytest.raises(InputError, match=r"torch sees 2 CUDA device\(s\), cuda:0 to cuda:1"):
        solver_kernel("torch", "cuda:2")
    assert solver_kernel("torch", "cuda:1") == "torch"
    assert solver_kernel("torch", "cpu") == "torch"
