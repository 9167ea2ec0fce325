"""Against the reference grid, no online policy beats the DP by more than the reference's
own error: a gap below −(the reference grid's measured error against the paper grid) would
say that the reference, not the policy, is off (docs/modelling.md §10.4).

The stored errors (``agents/data/reference_error.json``) must be of this model on all nine
Munson pairs: a change of the physics re-measures them with ``exms dp convergence
--publish``. The gaps are measured here on one pair, munson-slope for heat exergy (the
thermal-signature objective, where the genset runs hottest), with every online policy of
the bench as ``exms evaluate`` runs them by default (the reference grid, its DP solved
once into the test session's cache: about two minutes on 2 cores, each further pair as
much again); ``exms evaluate`` on all nine pairs (README) gives the whole table.
"""

from __future__ import annotations

import pytest

from agents.evaluate import evaluate
from agents.reference_errors import reference_error
from exms_gym.config import load_vehicle_config
from exms_gym.objectives import OBJECTIVES

MUNSON = ("munson", "munson-slope", "munson-slope-aux40")
#: every policy of the bench that acts step by step on the state (not mpc_dp, which takes the
#: offline DP's cost-to-go); ecms, its factor tuned on whole runs of the mission, is no
#: online result, yet no more than any of them may it beat the DP
POLICIES = ("thermostat", "power_follower", "ecms", "aecms", "mpc", "ppo", "sac", "rl_prior")


#: the pair whose gaps are measured here
MEASURED, OBJECTIVE = "munson-slope", "heat_exergy"


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference-gaps")
    return evaluate(["dp", *POLICIES], [MEASURED], [OBJECTIVE], out, grid="reference",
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
    assert set(results.objective) == {OBJECTIVE} and set(results.mission) == {MEASURED}
    assert sorted(results.policy) == sorted({"dp", *POLICIES})
    err = reference_error(MEASURED, OBJECTIVE, digest, "reference")
    assert (results.dp_reference_error_pct == err).all()
    assert (results.infeasible_steps == 0).all(), results[["policy", "infeasible_steps"]]


@pytest.mark.xfail(
    strict=True,
    reason="finding (docs/modelling.md §10.4): online policies beat the reference DP by "
    "more than the grid's error against the paper grid, through the SOC correction's "
    "price of a final surplus (A-ECMS, ending near SOC 0.61) and, by a few hundredths "
    "of a percent, at final SOCs within 0.001 of the DP's: a bias the grids share, which "
    "their convergence does not see (on munson-slope for heat exergy: A-ECMS -0.24 %, "
    "ECMS -0.04 %; elsewhere A-ECMS -0.14 % on exergy destruction, ECMS -0.04 % on fuel)",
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
