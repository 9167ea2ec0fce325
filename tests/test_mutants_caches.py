"""The fault-injection driver (``tests/mutants.py``) hands a fault only the unbroken run's
cache files that the fault cannot change: a cache keyed by the digest of some source files
is reused only when the patched module is none of them."""

from __future__ import annotations

import pytest

from tests.mutants import FAULTS, fault, unreachable_caches

MAPS, PHASED = "genset_maps_*.npz", "first_law_*.npz"


@pytest.mark.parametrize(
    ("name", "reused"),
    [
        ("engine-friction-x1.1", ()),  # the engine is a source of both
        ("light-load-fuel-x1.1", ()),
        ("flow-exergy-without-chemical-part", ()),  # thermo, read by the cycle
        ("generator-friction-x1.1", (PHASED,)),  # the maps' source, not the cycle's
        ("maps-line-on-the-wrong-cost", (PHASED,)),
        ("motor-iron-loss-x1.1", (MAPS, PHASED)),  # neither
        ("kernel-soc-step-sign", (MAPS, PHASED)),
        ("dp-no-terminal-penalty", (MAPS, PHASED)),
    ],
)
def test_a_fault_reuses_only_the_caches_its_module_does_not_key(name, reused):
    assert unreachable_caches(fault(name)) == reused


def test_every_fault_of_a_genset_component_builds_its_own_maps():
    components = ("engine", "engine_cycle", "engine_first_law", "published_no_load", "thermo",
                  "generator", "induction_circuit", "genset")  # fmt: skip
    genset = {f"exms_gym.components.{c}" for c in components} | {"exms_gym.maps"}
    checked = [f for f in FAULTS if f.target.partition(":")[0] in genset]
    assert len(checked) >= 20
    for f in checked:
        assert MAPS not in unreachable_caches(f), f.name
