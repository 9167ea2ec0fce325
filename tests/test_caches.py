"""Every disk cache is written atomically and verified on load: a damaged file (truncated,
empty, or holding something else) is a cache miss with one warning line, then rebuilt."""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from exms_gym.cache import atomic_write, load_or_none

DAMAGE = ("truncated", "empty", "other")


def _damage(file: Path, how: str, other: Path | None = None) -> None:
    if how == "truncated":
        os.truncate(file, min(7000, file.stat().st_size // 2))
    elif how == "empty":
        os.truncate(file, 0)
    else:
        assert other is not None
        file.write_bytes(other.read_bytes())


def _warned(caplog, what: str) -> list[str]:
    lines = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    return [m for m in lines if m.startswith(f"damaged {what}")]


# -- the helper ----------------------------------------------------------------------------
def test_atomic_write_replaces_whole_or_leaves_the_old_file(tmp_path):
    f = tmp_path / "sub" / "a.json"
    atomic_write(f, lambda p: p.write_text('{"v": 1}'))
    assert json.loads(f.read_text()) == {"v": 1}

    def fails(p: Path) -> None:
        p.write_text('{"v": 2')  # half written, then the writer dies
        raise RuntimeError("killed")

    with pytest.raises(RuntimeError):
        atomic_write(f, fails)
    assert json.loads(f.read_text()) == {"v": 1}
    assert [p.name for p in f.parent.iterdir()] == ["a.json"]  # no temporary file left
    umask = os.umask(0o022)
    os.umask(umask)
    assert f.stat().st_mode & 0o777 == 0o666 & ~umask  # as any new file, not owner-only
    atomic_write(tmp_path / "b.npz", lambda p: np.savez(p, x=np.arange(3)))
    with np.load(tmp_path / "b.npz") as z:  # np.savez kept the name (suffix .npz)
        np.testing.assert_array_equal(z["x"], np.arange(3))


def test_load_or_none_warns_one_line_on_damage_and_is_silent_on_a_miss(tmp_path, caplog):
    f = tmp_path / "a.json"
    assert load_or_none(f, lambda p: json.loads(p.read_text()), "test cache") is None
    assert not caplog.records
    f.write_text('{"v": ')
    assert load_or_none(f, lambda p: json.loads(p.read_text()), "test cache") is None
    (line,) = _warned(caplog, "test cache")
    assert str(f) in line and "JSONDecodeError" in line and "\n" not in line

    def interrupted(p: Path) -> None:
        raise KeyboardInterrupt

    f.write_text("{}")
    with pytest.raises(KeyboardInterrupt):
        load_or_none(f, interrupted, "test cache")


# -- genset maps ---------------------------------------------------------------------------
@pytest.mark.parametrize("how", DAMAGE)
def test_a_damaged_maps_cache_is_rebuilt(how, tmp_path, cfg, maps, monkeypatch, caplog):
    from exms_gym import maps as maps_mod

    monkeypatch.setenv("EXMS_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(maps_mod, "_MEMORY", {})
    path = maps_mod.maps_cache_path(cfg)
    maps.save(path)
    other = tmp_path / "other.npz"  # the maps of another configuration
    dataclasses.replace(maps, digest="0123456789abcdef").save(other)
    _damage(path, how, other)
    calls = []
    monkeypatch.setattr(maps_mod, "build_maps", lambda c: calls.append(1) or maps)
    got = maps_mod.load_maps(cfg)
    assert calls == [1] and got is maps
    assert len(_warned(caplog, "genset maps cache")) == 1
    # the rebuilt maps replaced the damaged file
    back = maps_mod.GensetMaps.load(path).check(cfg.digest())
    np.testing.assert_array_equal(back.cost_table("fuel"), maps.cost_table("fuel"))


# -- the first-law cycle's phased map ------------------------------------------------------
@pytest.fixture(scope="module")
def engine(cfg):
    """The default engine (the first-law cycle), phased once for the module."""
    from exms_gym.components.engine import DieselEngine

    return DieselEngine(cfg.engine, cfg.reference)


def test_the_first_law_map_is_read_back_bit_for_bit_and_keyed_by_the_engine(
    engine, cfg, tmp_path, monkeypatch
):
    from exms_gym.components import engine_first_law as flm
    from exms_gym.components.engine import DieselEngine
    from exms_gym.config import with_overrides

    monkeypatch.setenv("EXMS_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(flm, "_MEMORY", {})
    path = flm.cache_path(engine)
    assert path.parent == tmp_path and not path.exists()
    engine.first_law.save(path)
    monkeypatch.setattr(flm, "FirstLawMap", _refuse_phasing(flm.FirstLawMap))
    back = flm.first_law_map(engine)
    for name in flm.FirstLawMap.NODES:
        np.testing.assert_array_equal(getattr(back, name), getattr(engine.first_law, name))
    w, tau = np.array([90.0, 150.0, 210.0]), np.array([0.0, 600.0, 1100.0])
    for name in ("p_fuel_w", "q_cyl_w", "t_cyl_k", "t_exh_k"):  # the engine reads it alike
        want = getattr(engine.evaluate(w, tau), name)
        np.testing.assert_array_equal(getattr(_with_map(engine, back).evaluate(w, tau), name), want)
    assert flm.first_law_map(engine) is back  # then from memory
    # another engine (a hotter wall) is another file
    hotter = with_overrides(cfg, {"engine.wall_temp_k": 600.0})
    other = DieselEngine.__new__(DieselEngine)
    other.cfg, other.reference = hotter.engine, hotter.reference
    assert flm.cache_path(other) != path


def _with_map(engine, fl):
    """A shallow copy of ``engine`` that reads ``fl``."""
    import copy

    twin = copy.copy(engine)
    twin.first_law = fl
    return twin


def _refuse_phasing(cls):
    """``cls`` that loads (nodes given) but refuses to phase."""

    class NoPhasing(cls):
        def __init__(self, engine, nodes=None):
            if nodes is None:
                raise AssertionError("phased although the cache holds the map")
            super().__init__(engine, nodes)

    return NoPhasing


@pytest.mark.parametrize("how", DAMAGE)
def test_a_damaged_first_law_cache_is_phased_again(how, engine, tmp_path, monkeypatch, caplog):
    from exms_gym.components import engine_first_law as flm

    monkeypatch.setenv("EXMS_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(flm, "_MEMORY", {})
    path = flm.cache_path(engine)
    engine.first_law.save(path)
    other = tmp_path / "other.npz"  # a map of another grid
    np.savez(other, **{n: np.zeros(3) for n in flm.FirstLawMap.NODES})
    _damage(path, how, other)
    phased = []

    class Counting(flm.FirstLawMap):
        def __init__(self, engine, nodes=None):
            if nodes is None:
                phased.append(1)
                nodes = {n: getattr(flm_map, n) for n in flm.FirstLawMap.NODES}
            super().__init__(engine, nodes)

    flm_map = engine.first_law
    monkeypatch.setattr(flm, "FirstLawMap", Counting)
    got = flm.first_law_map(engine)
    assert phased == [1] and len(_warned(caplog, "first-law cycle cache")) == 1
    np.testing.assert_array_equal(got.fuel_factor, flm_map.fuel_factor)
    # the map phased again replaced the damaged file
    back = flm.FirstLawMap.from_file(engine, path)
    np.testing.assert_array_equal(back.t_cyl_k, flm_map.t_cyl_k)


def test_maps_of_wrong_shape_fail_their_check(maps):
    from exms_gym.cache import CacheDamaged

    line = dict(maps.lines["fuel"])
    line["fuel_kg_s"] = line["fuel_kg_s"][:, :-1]
    bad = dataclasses.replace(maps, lines={**maps.lines, "fuel": line})
    with pytest.raises(CacheDamaged, match="fuel"):
        bad.check(maps.digest)


# -- the DP reference of the evaluation ----------------------------------------------------
@pytest.mark.parametrize("how", DAMAGE)
def test_a_damaged_dp_reference_is_solved_again(how, short_case, tmp_path, monkeypatch, caplog):
    from agents.evaluate import dp_reference
    from exms_gym.powertrain import Powertrain

    monkeypatch.setattr("agents.evaluate_runs._cache_dir", lambda: tmp_path)
    pt = Powertrain(objective="fuel")
    args = (pt, str(short_case / "short.csv"), str(short_case / "grid.yaml"))
    first = dp_reference(*args)
    (file,) = tmp_path.glob("*.npz")
    other = tmp_path / "other.npz"  # an entry of another key
    np.savez(other, p_batt_w=np.zeros(120), solve_time_s=1.0, key=np.array("another"))
    _damage(file, how, other)
    again = dp_reference(*args)
    assert not again.cached and len(_warned(caplog, "DP reference cache")) == 1
    assert again.soc_corrected == first.soc_corrected
    third = dp_reference(*args)  # the damaged file was replaced
    assert third.cached and third.soc_corrected == first.soc_corrected
    assert len(_warned(caplog, "DP reference cache")) == 1


# -- the DP comparison's solved objectives --------------------------------------------------
def test_a_damaged_comparison_result_is_solved_again(tmp_path, caplog):
    from agents.dp_runs import compare

    t = np.arange(41.0)
    pd.DataFrame({"time_s": t, "speed_mps": np.minimum(0.4 * t, 8.0), "grade": 0.01}).to_csv(
        tmp_path / "c.csv", index=False
    )
    said: list[str] = []
    kw = {"cycle": tmp_path / "c.csv", "progress": False, "log": said.append}
    compare(tmp_path / "cmp", **kw)
    want = json.loads((tmp_path / "cmp" / "fuel" / "summary.json").read_text())
    os.truncate(tmp_path / "cmp" / "fuel" / "summary.json", 100)
    said.clear()
    compare(tmp_path / "cmp", **kw)
    assert said.count("fuel: already solved, skipped") == 0
    assert sum("already solved" in s for s in said) == 2
    assert len(_warned(caplog, "DP result")) == 1
    got = json.loads((tmp_path / "cmp" / "fuel" / "summary.json").read_text())
    assert got["forward_cost"] == want["forward_cost"]


# -- the DP checkpoint -----------------------------------------------------------------------
@pytest.mark.parametrize("how", [*DAMAGE, "solver"])
def test_a_damaged_checkpoint_starts_the_solve_over(how, tmp_path, monkeypatch, caplog):
    from dp_benchmark.checkpoint import BackwardCheckpoint, Checkpointing, SolveInterrupted
    from dp_benchmark.grid import DPGrid
    from dp_benchmark.problem import TableStageModel
    from dp_benchmark.solver import solve
    from dp_benchmark.synthetic import synthetic_arrays

    model = TableStageModel(synthetic_arrays(n_stages=80))
    grid = DPGrid(d_soc=0.002, d_temp_c=5.0, d_p_batt_w=2000.0)
    want = solve(model, grid)
    ck = Checkpointing(tmp_path / "ck", every_s=0.0)
    real = BackwardCheckpoint.save

    def save_then_stop(self, arrays, state, wait=False):  # an interrupt after a mid-pass save
        real(self, arrays, state, wait)
        if state["next_stage"] < 40 and not hasattr(self, "stopped"):
            self.stopped = True
            raise KeyboardInterrupt

    monkeypatch.setattr(BackwardCheckpoint, "save", save_then_stop)
    with pytest.raises(SolveInterrupted) as info:
        solve(model, grid, checkpoint=ck)
    monkeypatch.setattr(BackwardCheckpoint, "save", real)
    folder = info.value.folder
    if how == "other":  # flipped bytes in the cost-to-go of a saved stage
        with open(folder / "cost_to_go.npy", "r+b") as f:
            f.seek(-4096, os.SEEK_END)
            data = bytearray(f.read(64))
            f.seek(-4096, os.SEEK_END)
            f.write(bytes(b ^ 0xFF for b in data))
    elif how == "solver":  # a checkpoint of another version of the solver
        monkeypatch.setattr("dp_benchmark.source.source_digest", lambda: "another solver")
    else:
        _damage(folder / ("state.json" if how == "empty" else "cost_to_go.npy"), how)
    got = solve(model, grid, checkpoint=ck)
    assert len(_warned(caplog, "DP checkpoint")) == 1
    assert got.timings["resumed_stages"] == 0
    np.testing.assert_array_equal(got.cost_to_go, want.cost_to_go)
    np.testing.assert_array_equal(got.p_batt_w, want.p_batt_w)
    assert not folder.exists()


def test_a_checkpoint_that_cannot_be_written_leaves_the_solve_going(tmp_path, monkeypatch, caplog):
    import errno

    from dp_benchmark import checkpoint as ck_mod
    from dp_benchmark.grid import DPGrid
    from dp_benchmark.problem import TableStageModel
    from dp_benchmark.solver import solve
    from dp_benchmark.synthetic import synthetic_arrays

    model = TableStageModel(synthetic_arrays(n_stages=40))
    grid = DPGrid(d_soc=0.002, d_temp_c=5.0, d_p_batt_w=2000.0)
    want = solve(model, grid)

    def full(file, a):
        raise OSError(errno.ENOSPC, "No space left on device", str(file))

    monkeypatch.setattr(ck_mod, "_create", full)
    got = solve(model, grid, checkpoint=ck_mod.Checkpointing(tmp_path / "ck", every_s=0.0))
    lines = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(lines) == 1 and "could not write the DP checkpoint" in lines[0]
    assert "No space left" in lines[0]
    np.testing.assert_array_equal(got.p_batt_w, want.p_batt_w)
    assert not (tmp_path / "ck").exists() or not any((tmp_path / "ck").iterdir())
