"""The gaps to the DP that the shipped policies' meta.json claim hold against a fresh
``exms evaluate`` (on the mission, objective and grid each claims; the DP reference from
its cache when there)."""

from __future__ import annotations

import json
from pathlib import Path

from agents.shipped_gaps import measure, shipped_folders

TOLERANCE_POINTS = 0.5


def test_every_shipped_gap_matches_a_fresh_evaluation(tmp_path):
    folders = shipped_folders()
    assert {f.name for f in folders} == {f"{a}-{o}" for a in ("ppo", "sac")
                                         for o in ("fuel", "exergy_destruction", "heat_exergy")}  # fmt: skip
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
