"""Shared fixtures: the M-ATV configuration and its genset maps (built once per session)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

# property tests draw the same examples on every run, so a result does not depend on luck
settings.register_profile("exms", derandomize=True, deadline=None)
settings.load_profile("exms")

# the disk cache of derived data lives inside the test session's temporary area unless set
os.environ.setdefault("EXMS_CACHE_DIR", str(Path(__file__).resolve().parents[1] / ".exms_cache"))


@pytest.fixture(scope="session")
def cfg():
    from exms_gym.config import load_vehicle_config

    return load_vehicle_config()


@pytest.fixture(scope="session")
def maps(cfg):
    from exms_gym.maps import load_maps

    return load_maps(cfg)
