"""Long DP solves resume: ``exms dp solve`` interrupted (SIGINT) or killed part-way through
its backward pass and run again ends with the result of an uninterrupted solve."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from agents.dp_runs import solve_mission
from exms_gym.maps import cache_dir

N_STAGES = 700


@pytest.fixture(scope="module")
def cycle(tmp_path_factory):
    folder = tmp_path_factory.mktemp("resume")
    t = np.arange(N_STAGES + 1.0)
    v = np.clip(12.0 + 6.0 * np.sin(t / 37.0), 0.0, None) * np.clip(t / 20.0, 0.0, 1.0)
    path = folder / "resume.csv"
    pd.DataFrame({"time_s": t, "speed_mps": v, "grade": 0.03 * np.sin(t / 53.0)}).to_csv(
        path, index=False
    )
    return path


def _cli(*args: str, every_s: float | None = None) -> subprocess.Popen:
    env = dict(os.environ)
    if every_s is not None:
        env["EXMS_CHECKPOINT_EVERY_S"] = str(every_s)
    # the interrupt of a command run in a terminal: a parent that ignores SIGINT (a job put
    # in the background by a non-interactive shell) would pass the child that disposition,
    # and Python then installs no KeyboardInterrupt handler
    code = ("import signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
            "from agents.cli import main; main()")  # fmt: skip
    return subprocess.Popen([sys.executable, "-c", code, *args], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip


def _stop_at(proc: subprocess.Popen, since: float, stages_left: int, sig: int) -> int:
    """Send ``sig`` once the newest checkpoint shows fewer than ``stages_left`` stages to
    go; returns the stage the checkpoint was at."""
    root = cache_dir() / "dp" / "checkpoints"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        states = [f for f in root.glob("*/state.json") if f.stat().st_mtime >= since]
        if states:
            try:
                nxt = json.loads(max(states, key=lambda f: f.stat().st_mtime).read_text())
            except (OSError, ValueError):  # replaced while being read
                continue
            if nxt["state"]["next_stage"] + 1 < stages_left:
                proc.send_signal(sig)
                return nxt["state"]["next_stage"]
        time.sleep(0.02)
    raise AssertionError(f"the solve ended before it could be stopped: {proc.communicate()}")


def test_a_killed_then_interrupted_solve_resumes_to_the_same_result(cycle, tmp_path):
    ref = tmp_path / "ref"
    want = solve_mission(ref, cycle=cycle, progress=False, resume=False)
    args = ("dp", "solve", "--cycle", str(cycle), "--out", str(tmp_path / "run"),
            "--no-progress")  # fmt: skip

    # killed (no chance to save) at about a third, then interrupted at about two thirds
    start = time.time() - 1.0
    proc = _cli(*args, "--no-resume", every_s=0.05)
    _stop_at(proc, start, 2 * N_STAGES // 3, signal.SIGKILL)
    assert proc.wait(timeout=60) == -signal.SIGKILL
    start = time.time() - 1.0
    proc = _cli(*args, every_s=0.05)
    _stop_at(proc, start, N_STAGES // 3, signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (out, err)
    assert "interrupted after" in err and "run the same command again to resume" in err
    assert "Traceback" not in err

    done = _cli(*args)
    out, err = done.communicate(timeout=300)
    assert done.returncode == 0, (out, err)
    got = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert N_STAGES // 2 < got["resumed_stages"] < N_STAGES
    for key in ("cost_to_go_initial", "forward_cost", "objective_value", "evaluations"):
        assert got[key] == want[key], key
    a = pd.read_csv(ref / "trajectory.csv")
    b = pd.read_csv(tmp_path / "run" / "trajectory.csv")
    np.testing.assert_array_equal(a["p_batt_w"], b["p_batt_w"])
    np.testing.assert_array_equal(a["soc"], b["soc"])
    # a complete solve leaves no checkpoint behind
    assert not [p for p in (cache_dir() / "dp" / "checkpoints").glob("*/state.json")
                if p.stat().st_mtime >= start]  # fmt: skip


def test_no_resume_starts_over(cycle, tmp_path):
    start = time.time() - 1.0
    proc = _cli("dp", "solve", "--cycle", str(cycle), "--out", str(tmp_path / "a"),
                "--no-progress", every_s=0.05)  # fmt: skip
    _stop_at(proc, start, N_STAGES // 2, signal.SIGINT)
    assert proc.wait(timeout=120) == 130
    summ = solve_mission(tmp_path / "b", cycle=cycle, progress=False, resume=False)
    assert summ["resumed_stages"] == 0


def test_a_checkpoint_every_bad_interval_is_refused(monkeypatch):
    from agents.dp_runs import checkpointing

    for text in ("0", "-3", "soon", "nan"):
        monkeypatch.setenv("EXMS_CHECKPOINT_EVERY_S", text)
        with pytest.raises(ValueError, match="EXMS_CHECKPOINT_EVERY_S"):
            checkpointing()
    monkeypatch.setenv("EXMS_CHECKPOINT_EVERY_S", "12.5")
    assert checkpointing().every_s == 12.5
