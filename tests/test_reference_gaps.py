"""Against the reference grid, no online policy beats the DP by more than the reference's
own error: a gap below −(the reference grid's measured error against the paper grid) would
say that the reference, not the policy, is off (docs/modelling.md §10.4).

The stored errors (``agents/data/reference_error.json``) must be of this model on all nine
Munson pairs: a change of the physics re-measures them with ``exms dp convergence
--publish``. The gaps are measured here on munson-slope, its three objectives, with every
online policy of the bench as ``exms evaluate`` runs them by default (the reference grid,
its DP solved once into the test session's cache); ``exms evaluate`` on all nine pairs
(README) gives the whole table.

The gaps that the shipped models' ``meta.json`` claim are checked here too, against a
fresh evaluation: each was measured on munson-slope on the reference grid, so the three
reference solves (minutes on 2 cores) are shared by being in one file, which a parallel
run (``make test``) keeps on one process.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from agents.evaluate import evaluate
from agents.reference_errors import reference_error
from agents.shipped_gaps import measure, shipped_folders
from exms_gym.config import load_vehicle_config
from exms_gym.objectives import OBJECTIVES

MUNSON = ("munson", "munson-slope", "munson-slope-aux40")
#: every policy of the bench that acts step by step on the state (not mpc_dp, which takes the
#: offline DP's cost-to-go); ecms, its factor tuned on whole runs of the mission, is no
#: online result, yet no more than any of them may it beat the DP
POLICIES = ("thermostat", "power_follower", "ecms", "aecms", "mpc", "ppo", "sac", "rl_prior")


#: the mission whose gaps are measured here (three reference-grid solves of about 40 s)
MEASURED = "munson-slope"


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference-gaps")
    return evaluate(["dp", *POLICIES], [MEASURED], list(OBJECTIVES), out, grid="reference",
                    figures=False, progress=False)  # fmt: skip


def test_every_munson_pair_has_a_stored_error_of_this_model():
    digest = load_vehicle_config().digest()
    for mission in MUNSON:
        for objective in OBJECTIVES:
            err = reference_error(mission, objective, digest, "reference")
            assert err is not None, (
                f"no stored reference-grid error for {mission}/{objective} on this model: "
                "run exms dp convergence --out runs/convergence --publish"
            )
            assert err <= 0.05, (mission, objective, err)  # the grid's design target


def test_every_run_is_there_with_its_band_and_no_infeasible_step(results):
    digest = load_vehicle_config().digest()
    for objective in OBJECTIVES:
        cell = results[results.objective == objective]
        assert set(cell.policy) == {"dp", *POLICIES}
        err = reference_error(MEASURED, objective, digest, "reference")
        assert (cell.dp_reference_error_pct == err).all()
        assert (cell.infeasible_steps == 0).all(), cell[["policy", "infeasible_steps"]]


@pytest.mark.xfail(
    strict=True,
    reason="finding (docs/modelling.md §10.4): online policies beat the reference DP by "
    "more than the grid's error against the paper grid, through the SOC correction's "
    "price of a final surplus (A-ECMS on the exergy objectives, ending near SOC 0.61) and, "
    "by a few hundredths of a percent, at final SOCs within 0.001 of the DP's: a bias "
    "the grids share, which their convergence does not see (on munson-slope: A-ECMS "
    "-0.14 % on heat exergy and on exergy destruction, ECMS -0.05 % on fuel)",
)
def test_no_online_policy_beats_the_reference_by_more_than_its_error(results):
    digest = load_vehicle_config().digest()
    below = []
    for r in results[results.policy != "dp"].itertuples():
        err = reference_error(r.mission, r.objective, digest, "reference")
        if err is not None and r.gap_to_dp_pct < -err:
            below.append(f"{r.mission}/{r.objective} {r.policy}: gap {r.gap_to_dp_pct:+.3f} % "
                         f"< -{err:.4f} % (SOC_f {r.soc_final:.3f})")  # fmt: skip
    assert not below, "\n".join(below)


#: how far, in percentage points, a shipped model's stored gap may lie from a fresh one
TOLERANCE_POINTS = 0.5


def test_every_shipped_gap_matches_a_fresh_evaluation(results, tmp_path):
    """After the bench's runs (``results``), whose reference solves it reuses."""
    folders = shipped_folders()
    assert {f.name for f in folders} == {f"{a}-{o}" for a in ("ppo", "sac") for o in OBJECTIVES}
    got = measure(folders, out=tmp_path)
    assert len(got) == len(folders)
    for r in got.itertuples():
        meta = json.loads((Path(r.folder) / "meta.json").read_text())
        assert (r.mission, r.objective, r.grid) == (
            meta["eval_mission"], meta["objective"], meta["dp_grid"],
        )  # fmt: skip
        name = Path(r.folder).name
        for key in ("measured_gap_to_dp_pct", "best_gap_to_dp_pct"):  # the shipped model's
            assert abs(meta[key] - r.gap_pct) <= TOLERANCE_POINTS, (name, key, r.gap_pct)
        assert abs(meta["dp_cost_soc_corrected"] / r.dp_cost - 1.0) <= 5e-3, name
        assert meta["gap_evaluation"]["command"] == r.command
