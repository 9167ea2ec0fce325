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


@pytest.fixture(scope="module")
def short_case(tmp_path_factory):
    """A folder with a 120 s mission (``short.csv``: a ramp to 10 m/s and back, on a
    rolling grade) and a coarse DP grid (``grid.yaml``), for the evaluation's tests."""
    import numpy as np
    import pandas as pd

    folder = tmp_path_factory.mktemp("short")
    t = np.arange(121.0)
    v = 10.0 * np.clip(np.minimum(t / 15.0, (120.0 - t) / 15.0), 0.0, 1.0)
    pd.DataFrame({"time_s": t, "speed_mps": v, "grade": 0.03 * np.sin(t / 20.0)}).to_csv(
        folder / "short.csv", index=False
    )
    (folder / "grid.yaml").write_text("d_soc: 0.002\nd_temp_c: 5.0\nd_p_batt_w: 2000.0\n")
    return folder


@pytest.fixture(scope="session")
def html_tables():
    """A reader of the tables of an HTML page: a list of tables, each a list of rows
    (``dict`` header -> cell text), the header taken from the ``<th>`` cells."""
    from html.parser import HTMLParser

    class _Tables(HTMLParser):
        def __init__(self):
            super().__init__()
            self.tables, self._row, self._cell = [], None, None

        def handle_starttag(self, tag, attrs):
            if tag == "table":
                self.tables.append([])
            elif tag == "tr":
                self._row = []
            elif tag in ("td", "th"):
                self._cell = []

        def handle_endtag(self, tag):
            if tag in ("td", "th") and self._cell is not None:
                self._row.append("".join(self._cell).strip())
                self._cell = None
            elif tag == "tr" and self._row is not None:
                self.tables[-1].append(self._row)
                self._row = None

        def handle_data(self, data):
            if self._cell is not None:
                self._cell.append(data)

    def read(text: str) -> list[list[dict[str, str]]]:
        parser = _Tables()
        parser.feed(text)
        return [[dict(zip(t[0], row, strict=True)) for row in t[1:]] for t in parser.tables if t]

    return read
