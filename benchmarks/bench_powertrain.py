"""Genset maps (cold build vs warm load) and powertrain throughput (one point vs a grid)."""

from __future__ import annotations

import os
import tempfile
import time

import numpy as np


def main() -> None:
    from exms_gym import maps as maps_mod
    from exms_gym.config import load_vehicle_config
    from exms_gym.powertrain import Powertrain

    cfg = load_vehicle_config()
    with tempfile.TemporaryDirectory() as tmp:
        old = os.environ.get("EXMS_CACHE_DIR")
        os.environ["EXMS_CACHE_DIR"] = tmp
        maps_mod._MEMORY.clear()
        t = time.perf_counter()
        maps = maps_mod.load_maps(cfg)
        cold = time.perf_counter() - t
        maps_mod._MEMORY.clear()
        t = time.perf_counter()
        maps_mod.load_maps(cfg)
        warm = time.perf_counter() - t
        if old is None:
            del os.environ["EXMS_CACHE_DIR"]
        else:
            os.environ["EXMS_CACHE_DIR"] = old
    print(
        f"genset maps: cold build {cold:.2f} s, warm load {warm * 1e3:.1f} ms "
        f"(ratio {cold / warm:.0f}x)"
    )
    for obj, fit in maps.fits.items():
        print(
            f"  fit {obj:<20s} degree {fit.degree:2d}  RMSE {fit.rmse_pct:6.2f} %  "
            f"(paper {fit.paper_rmse_pct:.2f} %)"
        )

    pt = Powertrain(cfg, "fuel", maps=maps)
    pt.step_scalar(0.6, 30.0, 10e3, 50e3)
    pt.step(0.6, 30.0, 10e3, 50e3)
    n = 20000
    t = time.perf_counter()
    for _ in range(n):
        pt.step_scalar(0.6, 30.0, 10e3, 50e3)
    scalar = (time.perf_counter() - t) / n
    m = 2000
    t = time.perf_counter()
    for _ in range(m):
        pt.step(0.6, 30.0, 10e3, 50e3)
    single_array = (time.perf_counter() - t) / m
    rng = np.random.default_rng(0)
    size = 1_000_000
    soc = rng.uniform(0.4, 0.8, size)
    tg = rng.uniform(25.0, 130.0, size)
    pb = rng.uniform(-60e3, 60e3, size)
    pr = rng.uniform(-50e3, 250e3, size)
    pt.step(soc[:10], tg[:10], pb[:10], pr[:10])
    t = time.perf_counter()
    pt.step(soc, tg, pb, pr)
    grid = time.perf_counter() - t
    print(
        f"powertrain one point: step_scalar {scalar * 1e6:.2f} us, step() on scalars "
        f"{single_array * 1e6:.1f} us"
    )
    print(
        f"powertrain grid of {size:,} points: {grid:.3f} s = {size / grid / 1e6:.1f} M points/s "
        f"({single_array * size / grid:.0f}x the per-call rate of step() on one point)"
    )
