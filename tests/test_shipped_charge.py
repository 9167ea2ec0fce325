"""Every shipped RL policy is charge-sustaining on the Munson missions on its own:
|SOC_f − SOC_0| ≤ 0.02 without the SOC correction (docs/modelling.md §10.4, §10.6), and
meets every constraint there (no infeasible step)."""

from __future__ import annotations

import json

import pytest

from agents.policies import action_maps
from agents.policies.rl import RLPolicy
from agents.policies.rollout import make_env, simulate
from agents.shipped_gaps import shipped_folders
from exms_gym.powertrain import Powertrain

BAND = 0.02
MUNSON = ("munson", "munson-slope", "munson-slope-aux40")


@pytest.mark.parametrize("folder", shipped_folders(), ids=lambda f: f.name)
def test_shipped_policy_sustains_charge_on_the_munson_missions(folder):
    meta = json.loads((folder / "meta.json").read_text())
    amap = action_maps.from_meta(meta)
    assert amap is not None and amap.feedback is not None, folder.name
    pt = Powertrain(objective=meta["objective"])
    pol = RLPolicy(folder).bind(pt)
    for mission in MUNSON:
        tr = simulate(pol, make_env(pt, mission))
        dev = tr.soc_final - tr.soc[0]
        assert abs(dev) <= BAND, (folder.name, mission, dev)
        assert int(tr.extra.get("unsustainable_steps", 0)) == 0, (folder.name, mission)
