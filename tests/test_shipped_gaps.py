"""How the shipped policies' meta.json take a fresh measurement of their gap to the DP.
That the stored gaps hold against a fresh ``exms evaluate`` is checked in
``tests/test_reference_gaps.py``, beside the reference-grid solves it shares."""

from __future__ import annotations

import json

import pytest

from agents.shipped_gaps import shipped_folders


def test_refresh_says_when_the_model_was_trained_on_an_earlier_one(tmp_path, monkeypatch):
    """A fresh cost that does not reproduce the stored one: the meta keeps the training-time
    costs, takes the measured gap as the shipped model's, and says it was trained on an
    earlier model; one that does reproduces clears that note and regaps the history."""
    import pandas as pd

    import agents.shipped_gaps as sg

    src = shipped_folders()[0]
    folder = tmp_path / src.name
    folder.mkdir()
    meta = json.loads((src / "meta.json").read_text())
    (folder / "meta.json").write_text(json.dumps(meta))
    stored = min(h["cost_soc_corrected"] for h in meta["eval_history"])
    dp_cost = stored / 1.02
    for cost, reproduced in ((1.05 * stored, False), (stored, True)):
        gap = 100.0 * (cost - dp_cost) / dp_cost
        row = {"folder": folder, "objective": meta["objective"], "mission": meta["eval_mission"],
               "grid": meta["dp_grid"], "cost": cost, "dp_cost": dp_cost, "gap_pct": gap,
               "command": "exms evaluate ..."}  # fmt: skip
        monkeypatch.setattr(sg, "measure", lambda folders=None, out=None, r=row: pd.DataFrame([r]))
        sg.refresh([folder])
        got = json.loads((folder / "meta.json").read_text())
        assert got["measured_gap_to_dp_pct"] == gap
        assert got["best_gap_to_dp_pct"] == pytest.approx(gap, abs=1e-9)
        assert ("trained_on_earlier_model" in got) is not reproduced
        costs = [h["cost_soc_corrected"] for h in got["eval_history"]]
        assert costs == [h["cost_soc_corrected"] for h in meta["eval_history"]]
        assert got["gap_evaluation"]["vehicle_config"]


def test_ship_promotes_the_kept_model_and_drops_the_rest_of_training(tmp_path):
    from agents.shipped_gaps import HELD_OUT_MISSIONS, ship

    folder = tmp_path / "ppo-fuel"
    (folder / "best").mkdir(parents=True)
    (folder / "checkpoints").mkdir()
    (folder / "tb").mkdir()
    (folder / "model.zip").write_bytes(b"final")
    (folder / "vecnormalize.pkl").write_bytes(b"final-norm")
    (folder / "replay_buffer.pkl").write_bytes(b"buffer")
    (folder / "best" / "model.zip").write_bytes(b"best")
    (folder / "best" / "vecnormalize.pkl").write_bytes(b"best-norm")
    (folder / "meta.json").write_text(json.dumps({"missions": ["munson-slope", "random-1"]}))
    ship(folder)
    assert sorted(p.name for p in folder.iterdir()) == [
        "meta.json",
        "model.zip",
        "vecnormalize.pkl",
    ]
    assert (folder / "model.zip").read_bytes() == b"best"
    assert (folder / "vecnormalize.pkl").read_bytes() == b"best-norm"
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["held_out_missions"] == list(HELD_OUT_MISSIONS) and "smallest" in meta["shipped"]
    with pytest.raises(FileNotFoundError, match="best"):
        ship(folder)  # shipped already
    (folder / "best").mkdir()
    (folder / "best" / "model.zip").write_bytes(b"x")
    (folder / "meta.json").write_text(json.dumps({"missions": ["munson-slope", "udds"]}))
    with pytest.raises(ValueError, match="udds"):
        ship(folder)
