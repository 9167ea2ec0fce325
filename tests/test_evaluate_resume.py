"""An evaluation keeps each run as it ends, resumes after an interruption, refuses a folder
of other inputs, and gives the same results on Ray as in one process."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import agents.evaluate as ev
from agents.evaluate import evaluate
from agents.inputs import InputError

POLICIES = ["dp", "power_follower", "thermostat"]
TIMES = ("wall_time_s", "ms_per_step")


def _run(short_case, out, policies=POLICIES, **kw):
    return evaluate(policies, [str(short_case / "short.csv")], ["fuel", "heat_exergy"], out,
                    grid=str(short_case / "grid.yaml"), progress=False, figures=False, **kw)  # fmt: skip


@pytest.fixture(scope="module")
def whole(short_case):
    """An evaluation run through without a stop."""
    return _run(short_case, short_case / "whole")


def _same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a.drop(columns=list(TIMES)), b.drop(columns=list(TIMES)))


def _counting(monkeypatch, stop_at: int | None = None) -> list[str]:
    """Count the runs made (their policy names); raise an interrupt at run ``stop_at``."""
    calls: list[str] = []
    real = ev.execute_run

    def counted(run, *args, **kwargs):
        calls.append(f"{run.objective}/{run.policy}")
        if stop_at is not None and len(calls) == stop_at:
            raise KeyboardInterrupt
        return real(run, *args, **kwargs)

    monkeypatch.setattr(ev, "execute_run", counted)
    return calls


def test_an_interrupted_evaluation_resumes_without_running_again(short_case, whole, monkeypatch):
    out = short_case / "cut"
    calls = _counting(monkeypatch, stop_at=4)
    with pytest.raises(KeyboardInterrupt):
        _run(short_case, out)
    assert len(list((out / "runs").glob("*.npz"))) == 3 and not (out / "results.csv").exists()
    calls.clear()
    df = _run(short_case, out)
    # the three runs that ended are read back; the other three are made
    assert calls == ["heat_exergy/dp", "heat_exergy/power_follower", "heat_exergy/thermostat"]
    _same(df, whole)
    assert list(pd.read_csv(out / "results.csv").policy) == list(whole.policy)
    calls.clear()
    _same(_run(short_case, out), whole)  # done: nothing is run again
    assert calls == []


def test_a_damaged_run_file_is_run_again(short_case, whole, monkeypatch, caplog):
    out = short_case / "damaged"
    _run(short_case, out)
    files = sorted((out / "runs").glob("*.npz"))
    assert len(files) == 6
    files[0].write_bytes(files[0].read_bytes()[:100])  # cut short
    calls = _counting(monkeypatch)
    _same(_run(short_case, out), whole)
    assert len(calls) == 1 and "damaged evaluation run" in caplog.text


def test_a_folder_of_other_inputs_is_refused_and_overwrite_starts_over(short_case, tmp_path):
    out = tmp_path / "E"
    _run(short_case, out, policies=["thermostat"])
    with pytest.raises(InputError, match="holds no evaluation of these inputs") as err:
        _run(short_case, out, policies=["power_follower"])
    assert err.value.argument == "out"
    assert "but one of other policies:" in str(err.value)  # what differs, by name
    # an edited mission is another evaluation too, of the same inputs by name
    edited = tmp_path / "short.csv"
    df = pd.read_csv(short_case / "short.csv")
    df.loc[60, "speed_mps"] += 0.5
    df.to_csv(edited, index=False)
    with pytest.raises(InputError, match="holds no evaluation") as err:
        evaluate(["thermostat"], [str(edited)], ["fuel", "heat_exergy"], out,
                 grid=str(short_case / "grid.yaml"), progress=False, figures=False)  # fmt: skip
    assert "other missions" in str(err.value)  # another path
    mine = tmp_path / "mine" / "short.csv"  # an evaluation of a file, then the file edited
    mine.parent.mkdir()
    mine.write_bytes((short_case / "short.csv").read_bytes())
    kept = tmp_path / "kept"
    evaluate(["thermostat"], [str(mine)], ["fuel"], kept, grid=str(short_case / "grid.yaml"),
             progress=False, figures=False)  # fmt: skip
    mine.write_bytes(edited.read_bytes())
    with pytest.raises(InputError, match="holds no evaluation") as err:
        evaluate(["thermostat"], [str(mine)], ["fuel"], kept, grid=str(short_case / "grid.yaml"),
                 progress=False, figures=False)  # fmt: skip
    assert "the same inputs by name whose files" in str(err.value)
    again = _run(short_case, out, policies=["power_follower"], overwrite=True, resume=False)
    assert set(again.policy) == {"power_follower"}
    assert len(list((out / "runs").glob("*.npz"))) == 2
    record = json.loads((out / "evaluation.json").read_text())
    assert record["policies"] == ["power_follower"]


def test_two_missions_of_one_name_are_refused(short_case, tmp_path):
    other = tmp_path / "short.csv"
    other.write_text((short_case / "short.csv").read_text())
    with pytest.raises(InputError, match="both named 'short'") as err:
        evaluate(["thermostat"], [str(short_case / "short.csv"), str(other)], ["fuel"],
                 tmp_path / "out", grid=str(short_case / "grid.yaml"), progress=False)  # fmt: skip
    assert err.value.argument == "missions"


@pytest.mark.parametrize("workers", [0, 1.5, True])
def test_a_bad_number_of_workers_is_refused(short_case, tmp_path, workers):
    with pytest.raises(InputError, match="whole number >= 1") as err:
        _run(short_case, tmp_path / "w", workers=workers)
    assert err.value.argument == "workers" and not (tmp_path / "w").exists()


def test_runs_on_ray_give_the_results_of_one_process(short_case, whole):
    import os

    out = short_case / "ray"
    df = _run(short_case, out, workers=2)
    _same(df, whole)
    pids = set()
    for f in (out / "runs").glob("*.npz"):
        with np.load(f) as z:
            pids.add(json.loads(str(z["record"]))["ran_on"]["pid"])
    assert os.getpid() not in pids and len(pids) >= 1


def test_the_command_resumes_into_its_own_folder(short_case, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from agents.cli import app

    out = tmp_path / "cli"
    args = ["evaluate", "--cycle", str(short_case / "short.csv"), "--objectives", "fuel",
            "--policies", "thermostat,power_follower", "--grid", str(short_case / "grid.yaml"),
            "--out", str(out)]  # fmt: skip
    calls = _counting(monkeypatch, stop_at=2)
    cut = CliRunner().invoke(app, args)
    assert cut.exit_code == 130 and "run the same command again to resume" in cut.stderr
    calls.clear()
    done = CliRunner().invoke(app, args)
    assert done.exit_code == 0, done.output
    assert calls == ["fuel/power_follower"]
    assert list(pd.read_csv(out / "results.csv").policy) == ["thermostat", "power_follower"]


def test_runs_spread_over_both_nodes_of_a_cluster(short_case, whole):
    import ray
    from ray.cluster_utils import Cluster

    ray.shutdown()
    cluster = Cluster(initialize_head=True,
                      head_node_args={"num_cpus": 1, "include_dashboard": False})  # fmt: skip
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        out = short_case / "cluster"
        _same(_run(short_case, out, address=cluster.address), whole)
        nodes = set()
        for f in (out / "runs").glob("*.npz"):
            with np.load(f) as z:
                nodes.add(json.loads(str(z["record"]))["ran_on"]["node_id"])
        assert len(nodes) == 2 and "" not in nodes
    finally:
        ray.shutdown()
        cluster.shutdown()


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # closed on leaving: nothing listens there


@pytest.mark.parametrize(
    ("address", "match"),
    [("127.0.0.1:{port}", "no Ray cluster answers at '127.0.0.1:"),
     ("ray://127.0.0.1:{port}", "no Ray cluster answers at 'ray://127.0.0.1:"),
     ("nonsense", "is not auto, HOST:PORT or ray://HOST:PORT")],
)  # fmt: skip
def test_an_address_where_no_cluster_answers_is_refused_at_once(
    short_case, tmp_path, address, match
):
    # refused before Ray is asked, which would retry for minutes
    with pytest.raises(InputError, match=match) as err:
        _run(short_case, tmp_path / "a", address=address.format(port=_free_port()))
    assert err.value.argument == "address" and not (tmp_path / "a").exists()
