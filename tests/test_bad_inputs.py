"""Bad and odd inputs, as a new user would give them: every one is refused clearly.

At the command line: exit code 2, one line ``error: <what is wrong> (<where>)`` on stderr
that names the key, the row and column or the option, and no traceback. At the API: the
exception's type and a message naming the argument. Every DP case fails before solving;
where something must run, the cycle is a few seconds long.
"""

from __future__ import annotations

import gzip
import json
import shlex
import traceback
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from agents.cli import app
from dp_benchmark.grid import GridError, load_grid
from exms_gym.config import DEFAULT_VEHICLE, ConfigError, load_vehicle_config, parse_vehicle_config
from exms_gym.missions import MissionError, load_mission
from exms_gym.profiles import load_vehicle

VEHICLE = DEFAULT_VEHICLE.read_text()


def _vehicle(old: str, new: str) -> str:
    assert old in VEHICLE, old
    return VEHICLE.replace(old, new, 1)


def _csv(rows: list[str], header: str = "time_s,speed_mps,grade") -> str:
    return "\n".join([header, *rows]) + "\n"


def _tiny(n: int = 12) -> str:
    return _csv([f"{t},{min(0.5 * t, 4.0):g},0.01" for t in range(n + 1)])


TEXT_FILES = {
    # cycles
    "tiny.csv": _tiny(),
    "nan.csv": _csv(["0,0,0", "1,1,0", "2,nan,0", "3,1,0"]),
    "big.csv": "time_s,speed_mps,grade\n0,0,0\n100000000,0,0\n",  # a hole of 10^8 s
    "text.csv.gz": _tiny(),
    "empty.csv": "",
    "header.csv": "time_s,speed_mps,grade\n",
    "column.csv": _csv(["0,0,0", "1,1,0"], "time_s,speed_mps,slope"),
    "notime.csv": _csv(["0,0", "1,0"], "speed_mps,grade"),
    "semicolons.csv": "time_s;speed_mps\n0;0\n1;1\n",
    "commented.csv": "# a test cycle\ntime_s,speed_mps\n0,0\n1,1\n",
    "capitals.csv": "Time_S,speed_mps\n0,0\n1,1\n",
    "negative.csv": _csv(["0,0,0", "1,-1,0"]),
    "decreasing.csv": _csv(["0,0,0", "2,1,0", "1,1,0"]),
    "steep.csv": _csv(["0,0,0", "1,1,0.9"]),
    "jump.csv": _csv(["0,0,0", "1,30,0"]),
    "word.csv": _csv(["0,0,0", "1,fast,0"]),
    "inf.csv": _csv(["0,0,0", "1,inf,0"]),
    "ragged.csv": _csv(["0,0,0", "1,1,0,7"]),
    "twospeeds.csv": _csv(["0,0,0", "1,1,1"], "time_s,speed_mps,speed_kmh"),
    "tooshort.csv": _csv(["0,0,0", "0.5,0,0"]),
    "fast.csv": _csv([f"{t},35,0" for t in range(6)]),  # beyond the motors' top speed
    "hill.csv": _csv([f"{t},15,0.15" for t in range(21)]),  # drivable; beyond the genset
    # 300 s: up to 40 km/h, held, braked to a stop
    "ramp.csv": _csv(
        [f"{t},{min(t, 40, 290 - t) / 3.6 if t < 290 else 0:.4f},0" for t in range(300)]
    ),  # fmt: skip
    # vehicle files
    "drag_inf.yaml": _vehicle("drag_coeff: {value: 0.7,", "drag_coeff: {value: .inf,"),
    "mass_inf.yaml": _vehicle("mass_kg: {value: 13430.0,", "mass_kg: {value: .inf,"),
    "tmax_nan.yaml": _vehicle("t_max_c: {value: 130.0,", "t_max_c: {value: .nan,"),
    "fmep_nan.yaml": _vehicle("fmep_c1_kpa: {value: 11.84,", "fmep_c1_kpa: {value: .nan,"),
    "count_true.yaml": _vehicle("count: {value: 4,", "count: {value: true,"),
    "mass_text.yaml": _vehicle("mass_kg: {value: 13430.0,", 'mass_kg: {value: "13430",'),
    "vehicle_list.yaml": "- 1\n- 2\n",
    "vehicle_empty.yaml": "",
    "vehicle_bad.yaml": "vehicle: [unclosed\n",
    # overlays over a vehicle profile
    "overlay_key.yaml": "base: m_atv\ngenerator.friction: {value: text, source: s}\n",
    "overlay_source.yaml": "base: m_atv\ngenerator:\n  friction_law: {value: text}\n",
    "overlay_base.yaml": "base: m_atvv\n",
    "overlay_loop_a.yaml": "base: overlay_loop_b.yaml\n",
    "overlay_loop_b.yaml": "base: overlay_loop_a.yaml\n",
    "overlay_reading.yaml": "base: m_atv\ngenerator.friction_law: {value: linear, source: s}\n",
    "overlay_section.yaml": "base: m_atv-paper\nengine: {value: 1, source: s}\n",
    "overlay_first_law.yaml": "base: m_atv-seiliger\nengine.cycle_model: {value: first_law, source: s}\n",
    "overlay_light_load.yaml": (
        "base: m_atv\nengine.light_load_fuel: {value: vecto_12_7l, source: s}\n"
        "engine.light_load_fade: {value: 0.06, source: s}\n"
    ),
    # grid files
    "dsoc_zero.yaml": "d_soc: 0\nd_temp_c: 2.0\nd_p_batt_w: 1000.0\n",
    "dsoc_nan.yaml": "d_soc: .nan\nd_temp_c: 2.0\nd_p_batt_w: 1000.0\n",
    "dsoc_neg.yaml": "d_soc: -0.001\nd_temp_c: 2.0\nd_p_batt_w: 1000.0\n",
    "dsoc_half.yaml": "d_soc: 0.5\nd_temp_c: 2.0\nd_p_batt_w: 1000.0\n",
    "dsoc_coarse.yaml": "d_soc: 0.05\nd_temp_c: 2.0\nd_p_batt_w: 1000.0\n",
    "dpbatt_big.yaml": "d_soc: 0.001\nd_temp_c: 2.0\nd_p_batt_w: 100000.0\n",
    "dsoc_word.yaml": "d_soc: fine\nd_temp_c: 2.0\nd_p_batt_w: 1000.0\n",
    "dtemp_bool.yaml": "d_soc: 0.001\nd_temp_c: true\nd_p_batt_w: 1000.0\n",
    "grid_key.yaml": "d_soc: 0.001\nd_temp_c: 2.0\nd_p_batt_w: 1000.0\nd_speed: 1\n",
    "grid_soc.yaml": "d_soc: 0.001\nd_temp_c: 2.0\nd_p_batt_w: 1000.0\nsoc_min: 0.1\n",
    "grid_list.yaml": "- 0.001\n",
    "grid_bad.yaml": "d_soc: [0.001\n",
    # problem files
    "problem.csv": "a,b\n1,2\n",
    "empty.npz": "",
    "text.npz": "not a zip file\n",
}


def make_files(root: Path) -> dict[str, str]:
    """Write every file of the cases into ``root``; their paths by placeholder name
    (``tiny_csv`` for ``tiny.csv``)."""
    paths: dict[str, str] = {}
    for name, text in TEXT_FILES.items():
        path = root / name
        path.write_text(text)  # text.csv.gz too: a plain text file under a gzip name
        paths[name.replace(".", "_")] = str(path)
    trunc = root / "truncated.csv.gz"
    trunc.write_bytes(gzip.compress(_tiny().encode())[:25])
    latin = root / "latin1.csv"
    latin.write_bytes(_csv(["0,0,0", "1,1,0"], "time_s,speed_mps,grade\xe9").encode("latin-1"))
    binary = root / "binary.csv"
    binary.write_bytes(bytes(range(256)) * 4)
    vehicle_latin = root / "vehicle_latin1.yaml"
    vehicle_latin.write_bytes(VEHICLE.encode("latin-1", errors="replace"))  # its '§' as 0xa7
    grid_latin = root / "grid_latin1.yaml"
    grid_latin.write_bytes("# r\xe9solution\nd_soc: 0.001\n".encode("latin-1"))
    partial = root / "partial.npz"
    np.savez(partial, p_req_w=np.zeros(3))
    (root / "folder").mkdir()
    full = root / "full"
    full.mkdir()
    (full / "results.csv").write_text("from another run\n")
    for name, path in (("truncated_csv_gz", trunc), ("latin1_csv", latin),
                       ("binary_csv", binary), ("vehicle_latin1_yaml", vehicle_latin),
                       ("grid_latin1_yaml", grid_latin), ("partial_npz", partial),
                       ("folder", root / "folder"), ("full", full)):  # fmt: skip
        paths[name] = str(path)
    paths["missing"] = str(root / "missing")
    paths["afile"] = paths["problem_csv"]
    paths["root"] = str(root)
    return paths


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, str]:
    return make_files(tmp_path_factory.mktemp("inputs"))


DP = "--out {new} --no-progress"
SOLVE = "dp solve --cycle {tiny_csv} " + DP
EVAL = "evaluate --cycle {tiny_csv} --objectives fuel --policies thermostat --out {new}"
TRAIN = "train --out {new} --timesteps 8 --eval-freq 0 --no-progress"

# fmt: off
# (case, command line with {file} placeholders, what the message must name)
CLI_CASES = [
    # exms dp solve
    ("solve-unknown-mission", "dp solve --mission munsonn " + DP, ["munsonn", "--mission"]),
    ("solve-objective", SOLVE + " --objective speed", ["'speed'", "--objective"]),
    ("solve-grid-name", SOLVE + " --grid fast", ["'fast'", "--grid"]),
    ("solve-costs", SOLVE + " --costs spline", ["'spline'", "--costs"]),
    ("solve-aux-negative", SOLVE + " --aux-kw -5", ["-5", "--aux-kw"]),
    ("solve-aux-nan", SOLVE + " --aux-kw nan", ["nan", "--aux-kw"]),
    ("solve-vehicle-profile", SOLVE + " --vehicle paper", ["'paper'", "m_atv-paper", "--vehicle"]),
    ("solve-vehicle-reading", SOLVE + " --vehicle {overlay_reading_yaml}",
     ["overlay_reading.yaml", "generator.friction_law", "--vehicle"]),
    ("solve-vehicle-first-law", SOLVE + " --vehicle {overlay_first_law_yaml}",
     ["overlay_first_law.yaml", "cycle_model first_law needs burn_duration_deg", "--vehicle"]),
    ("solve-vehicle-light-load", SOLVE + " --vehicle {overlay_light_load_yaml}",
     ["overlay_light_load.yaml", "vecto_12_7l is published at 600-1857.3 rpm", "--vehicle"]),
    ("solve-vehicle-problem", "dp solve --problem {afile} --vehicle m_atv-paper " + DP,
     ["--vehicle", "--problem"]),
    ("solve-problem-csv", "dp solve --problem {problem_csv} " + DP, ["'.csv'", "--problem"]),
    ("solve-problem-missing", "dp solve --problem {missing}.npz " + DP, ["--problem"]),
    ("solve-problem-empty", "dp solve --problem {empty_npz} " + DP, ["--problem"]),
    ("solve-problem-text", "dp solve --problem {text_npz} " + DP, ["--problem"]),
    ("solve-problem-partial", "dp solve --problem {partial_npz} " + DP, ["misses", "--problem"]),
    ("solve-grid-dsoc-zero", SOLVE + " --grid {dsoc_zero_yaml}", ["d_soc", "--grid"]),
    ("solve-grid-dsoc-nan", SOLVE + " --grid {dsoc_nan_yaml}", ["d_soc", "--grid"]),
    ("solve-grid-dsoc-negative", SOLVE + " --grid {dsoc_neg_yaml}", ["d_soc", "--grid"]),
    ("solve-grid-dsoc-half", SOLVE + " --grid {dsoc_half_yaml}", ["d_soc", "--grid"]),
    ("solve-grid-dsoc-word", SOLVE + " --grid {dsoc_word_yaml}", ["d_soc", "--grid"]),
    ("solve-grid-bool", SOLVE + " --grid {dtemp_bool_yaml}", ["d_temp_c", "--grid"]),
    ("solve-grid-unknown-key", SOLVE + " --grid {grid_key_yaml}", ["d_speed", "--grid"]),
    ("solve-grid-soc-bounds", SOLVE + " --grid {grid_soc_yaml}", ["SOC", "--grid"]),
    ("solve-grid-list", SOLVE + " --grid {grid_list_yaml}", ["mapping", "--grid"]),
    ("solve-grid-not-yaml", SOLVE + " --grid {grid_bad_yaml}", ["YAML", "--grid"]),
    ("solve-grid-latin1", SOLVE + " --grid {grid_latin1_yaml}", ["UTF-8", "--grid"]),
    ("solve-cycle-nan", "dp solve --cycle {nan_csv} " + DP, ["row 3", "speed_mps", "--cycle"]),
    ("solve-cycle-missing", "dp solve --cycle {missing}.csv " + DP, ["no such", "--cycle"]),
    ("solve-cycle-folder", "dp solve --cycle {folder} " + DP, ["--cycle"]),
    ("solve-both-sources", "dp solve --mission munson --cycle {tiny_csv} " + DP,
     ["--mission", "--cycle"]),
    ("solve-no-source", "dp solve " + DP, ["--mission", "--cycle"]),
    ("solve-grid-one-control", SOLVE + " --grid {dpbatt_big_yaml}",
     ["d_p_batt_w = 100000 W", "fewer than 2 controls", "61.0] kW", "--grid"]),
    # a feasible problem on a grid too coarse for it: said so, not "infeasible"
    ("coarse-grid", "dp solve --cycle {ramp_csv} --grid {dsoc_coarse_yaml} " + DP,
     ["the grid is too coarse", "d_soc = 0.05 is", "largest change of SOC in one stage",
      "refine d_soc"]),
    ("solve-out-file", "dp solve --cycle {tiny_csv} --out {afile} --no-progress",
     ["is a file", "--out"]),
    ("solve-out-under-file", "dp solve --cycle {tiny_csv} --out {afile}/sub --no-progress",
     ["--out"]),
    ("solve-out-full", "dp solve --cycle {tiny_csv} --out {full} --no-progress",
     ["not empty", "--overwrite", "--out"]),
    ("solve-undrivable", "dp solve --cycle {fast_csv} " + DP, ["top speed", "--cycle"]),
    # exms dp export
    ("export-suffix", "dp export --cycle {tiny_csv} --out {new}.txt --no-progress",
     ["'.txt'", "--out"]),
    ("export-objective", "dp export --cycle {tiny_csv} --objective speed --out {new}.npz "
     "--no-progress", ["'speed'", "--objective"]),
    ("export-grid", "dp export --cycle {tiny_csv} --grid fast --out {new}.npz --no-progress",
     ["'fast'", "--grid"]),
    ("export-cycle-nan", "dp export --cycle {nan_csv} --out {new}.npz --no-progress",
     ["row 3", "--cycle"]),
    ("export-out-folder", "dp export --cycle {tiny_csv} --out {folder} --no-progress",
     ["folder", "--out"]),
    # exms dp compare
    ("compare-unknown-mission", "dp compare --mission munsonn " + DP, ["munsonn", "--mission"]),
    ("compare-grid", "dp compare --cycle {tiny_csv} --grid fast " + DP, ["'fast'", "--grid"]),
    ("compare-costs", "dp compare --cycle {tiny_csv} --costs spline " + DP,
     ["'spline'", "--costs"]),
    ("compare-aux-nan", "dp compare --cycle {tiny_csv} --aux-kw nan " + DP, ["--aux-kw"]),
    ("compare-vehicle", "dp compare --cycle {tiny_csv} --vehicle {overlay_base_yaml} " + DP,
     ["'m_atvv'", "--vehicle"]),
    ("export-vehicle", "dp export --cycle {tiny_csv} --vehicle m_atvv --out {new}.npz "
     "--no-progress", ["'m_atvv'", "--vehicle"]),
    ("pareto-vehicle", "pareto --cycle {tiny_csv} --vehicle m_atvv --out {new}",
     ["'m_atvv'", "--vehicle"]),
    ("compare-out-file", "dp compare --cycle {tiny_csv} --out {afile} --no-progress",
     ["is a file", "--out"]),
    ("compare-out-foreign", "dp compare --cycle {tiny_csv} --out {full} --no-progress",
     ["--overwrite", "--out"]),
    ("compare-grid-dsoc-nan", "dp compare --cycle {tiny_csv} --grid {dsoc_nan_yaml} " + DP,
     ["d_soc", "--grid"]),
    # exms missions show: cycle files
    ("cycle-gap", "missions show {big_csv}", ["row 2", "time_s", "a gap of 1e+08 s"]),
    ("cycle-gzip-text", "missions show {text_csv_gz}", ["gzip"]),
    ("cycle-gzip-truncated", "missions show {truncated_csv_gz}", ["gzip"]),
    ("cycle-latin1", "missions show {latin1_csv}", ["UTF-8"]),
    ("cycle-binary", "missions show {binary_csv}", ["binary.csv"]),
    ("cycle-empty", "missions show {empty_csv}", ["empty"]),
    ("cycle-header-only", "missions show {header_csv}", ["two data rows"]),
    ("cycle-unknown-column", "missions show {column_csv}", ["'slope'"]),
    ("cycle-missing-time", "missions show {notime_csv}", ["'time_s'"]),
    ("cycle-semicolons", "missions show {semicolons_csv}",
     ["one column 'time_s;speed_mps'", "separated by commas, not semicolons"]),
    ("cycle-comment", "missions show {commented_csv}",
     ["'# a test cycle'", "the first line must be the header"]),
    ("cycle-capitals", "missions show {capitals_csv}", ["lower case: 'Time_S' for 'time_s'"]),
    ("cycle-negative-speed", "missions show {negative_csv}", ["row 2", "speed_mps"]),
    ("cycle-decreasing-time", "missions show {decreasing_csv}", ["row 3", "time_s"]),
    ("cycle-grade", "missions show {steep_csv}", ["row 2", "grade"]),
    ("cycle-acceleration", "missions show {jump_csv}", ["row 2", "acceleration"]),
    ("cycle-word", "missions show {word_csv}", ["row 2", "'fast'"]),
    ("cycle-inf", "missions show {inf_csv}", ["row 2", "speed_mps"]),
    ("cycle-ragged", "missions show {ragged_csv}", ["ragged.csv", "row 2"]),
    ("cycle-two-speeds", "missions show {twospeeds_csv}", ["speed_kmh"]),
    ("cycle-too-short", "missions show {tooshort_csv}", ["1 s"]),
    ("cycle-folder", "missions show {folder}", ["folder"]),
    # exms missions show: names, options, vehicle files
    ("show-unknown-mission", "missions show munsonn", ["munsonn"]),
    ("show-aux-negative", "missions show munson --aux-kw -5", ["--aux-kw"]),
    ("show-aux-nan", "missions show munson --aux-kw nan", ["--aux-kw"]),
    ("show-plot-folder", "missions show munson --plot {folder}", ["--plot"]),
    ("show-plot-under-file", "missions show munson --plot {afile}/x.png", ["--plot"]),
    ("vehicle-drag-inf", "missions show munson --vehicle {drag_inf_yaml}",
     ["vehicle.drag_coeff", "finite", "--vehicle"]),
    ("vehicle-mass-inf", "missions show munson --vehicle {mass_inf_yaml}",
     ["vehicle.mass_kg", "--vehicle"]),
    ("vehicle-tmax-nan", "missions show munson --vehicle {tmax_nan_yaml}",
     ["generator.t_max_c", "--vehicle"]),
    ("vehicle-fmep-nan", "missions show munson --vehicle {fmep_nan_yaml}",
     ["engine.fmep_c1_kpa", "--vehicle"]),
    ("vehicle-count-bool", "missions show munson --vehicle {count_true_yaml}",
     ["motor.count", "--vehicle"]),
    ("vehicle-mass-text", "missions show munson --vehicle {mass_text_yaml}",
     ["vehicle.mass_kg", "--vehicle"]),
    ("vehicle-latin1", "missions show munson --vehicle {vehicle_latin1_yaml}",
     ["UTF-8", "--vehicle"]),
    ("vehicle-list", "missions show munson --vehicle {vehicle_list_yaml}",
     ["mapping", "--vehicle"]),
    ("vehicle-empty", "missions show munson --vehicle {vehicle_empty_yaml}",
     ["mapping", "--vehicle"]),
    ("vehicle-not-yaml", "missions show munson --vehicle {vehicle_bad_yaml}",
     ["YAML", "--vehicle"]),
    ("vehicle-missing", "missions show munson --vehicle {missing}.yaml",
     ["no such", "--vehicle"]),
    ("overlay-unknown-key", "missions show munson --vehicle {overlay_key_yaml}",
     ["overlay_key.yaml", "generator.friction", "unknown key path", "--vehicle"]),
    ("overlay-no-source", "missions show munson --vehicle {overlay_source_yaml}",
     ["overlay_source.yaml", "generator.friction_law", "source", "--vehicle"]),
    ("overlay-unknown-base", "missions show munson --vehicle {overlay_base_yaml}",
     ["overlay_base.yaml", "base", "'m_atvv'", "m_atv, m_atv-paper", "--vehicle"]),
    ("overlay-cycle", "missions show munson --vehicle {overlay_loop_a_yaml}",
     ["overlay_loop_b.yaml: base", "cycle of bases", "--vehicle"]),
    ("overlay-section", "missions show munson --vehicle {overlay_section_yaml}",
     ["overlay_section.yaml", "engine", "section", "--vehicle"]),
    ("vehicle-unknown-profile", "missions show munson --vehicle m_atvv",
     ["'m_atvv'", "m_atv, m_atv-paper", "--vehicle"]),
    # exms maps
    ("maps-vehicle", "maps --out {new} --vehicle {drag_inf_yaml}",
     ["vehicle.drag_coeff", "--vehicle"]),
    ("maps-vehicle-profile", "maps --out {new} --vehicle paper", ["'paper'", "--vehicle"]),
    ("maps-out-file", "maps --out {afile}", ["is a file", "--out"]),
    ("maps-out-full", "maps --out {full}", ["--overwrite", "--out"]),
    # exms evaluate
    ("evaluate-policy-and-unknown", EVAL + " --policies dp,foo", ["'foo'", "--policies"]),
    ("evaluate-unknown-policy", EVAL + " --policies foo", ["'foo'", "--policies"]),
    ("evaluate-no-policy", EVAL + " --policies ,", ["--policies"]),
    ("evaluate-model-missing", EVAL + " --policies {missing}.zip", ["missing", "--policies"]),
    ("evaluate-grid-name", EVAL + " --policies dp --grid fast", ["'fast'", "--grid"]),
    ("evaluate-grid-file", EVAL + " --policies dp --grid {dsoc_zero_yaml}",
     ["d_soc", "--grid"]),
    ("evaluate-objective", EVAL + " --objectives speed", ["'speed'", "--objectives"]),
    ("evaluate-vehicle", EVAL + " --vehicle {overlay_key_yaml}",
     ["generator.friction", "--vehicle"]),
    ("evaluate-unknown-mission", "evaluate --missions munsonn --out {new}",
     ["munsonn", "--missions"]),
    ("evaluate-cycle-nan", "evaluate --cycle {nan_csv} --out {new}", ["row 3", "--cycle"]),
    ("evaluate-undrivable", "evaluate --cycle {fast_csv} --out {new}",
     ["top speed", "--cycle"]),
    ("evaluate-out-file", "evaluate --cycle {tiny_csv} --out {afile}", ["is a file", "--out"]),
    ("evaluate-out-full", "evaluate --cycle {tiny_csv} --out {full}",
     ["--overwrite", "--out"]),
    ("evaluate-dp-infeasible", "evaluate --cycle {hill_csv} --objectives fuel "
     "--policies dp,thermostat --out {new}", ["infeasible", "hill/fuel", "--cycle"]),
    # exms train
    ("train-algo", TRAIN + " --algo foo", ["'foo'", "--algo"]),
    ("train-vehicle", TRAIN + " --vehicle m_atvv", ["'m_atvv'", "--vehicle"]),
    ("train-objective", TRAIN + " --objective speed", ["'speed'", "--objective"]),
    ("train-timesteps", TRAIN.replace("--timesteps 8", "--timesteps 0"), ["--timesteps"]),
    ("train-config-missing", TRAIN + " --config {missing}.yaml", ["--config"]),
    ("train-unknown-mission", TRAIN + " --missions munsonn", ["munsonn", "--missions"]),
    ("train-resume-nothing", TRAIN + " --resume", ["model.zip", "--resume"]),
    ("train-grid", TRAIN.replace("--eval-freq 0", "--eval-freq 100") + " --grid fast",
     ["'fast'", "--grid"]),
    ("train-eval-freq", TRAIN.replace("--eval-freq 0", "--eval-freq -3"), ["--eval-freq"]),
    ("train-config-not-yaml", TRAIN + " --config {grid_bad_yaml}", ["YAML", "--config"]),
    ("train-config-list", TRAIN + " --config {grid_list_yaml}", ["ExergyHEV-v0", "--config"]),
    ("train-out-file", TRAIN.replace("{new}", "{afile}"), ["is a file", "--out"]),
    ("train-out-full", TRAIN.replace("{new}", "{full}"), ["--overwrite", "--out"]),
    # exms tune-aecms: checked before any tuning run
    ("tune-objective", "tune-aecms --objectives fuel;speed --out {new}.yaml",
     ["'speed'", "--objectives"]),
    # exms reproduce
    ("reproduce-grid", "reproduce --out {new} --grid fast", ["'fast'", "--grid"]),
    ("reproduce-horizon-zero", "reproduce --out {new} --horizon-s 0", ["--horizon-s"]),
    ("reproduce-horizon-negative", "reproduce --out {new} --horizon-s -5", ["--horizon-s"]),
    ("reproduce-out-file", "reproduce --out {afile}", ["is a file", "--out"]),
    ("reproduce-out-foreign", "reproduce --out {full}", ["--overwrite", "--out"]),
]
# fmt: on


def invoke(argv: str, files: dict[str, str], case: str):
    """Run one command line in-process; returns (exit code, stdout, stderr, traceback)."""
    new = str(Path(files["root"]) / "new" / case)
    args = shlex.split(argv.format(new=new, **files))
    res = CliRunner().invoke(app, args)
    exc = res.exception
    tb = None
    if exc is not None and not isinstance(exc, SystemExit):
        tb = "".join(traceback.format_exception(exc))
    return res.exit_code, res.stdout, res.stderr, tb


@pytest.mark.parametrize(("argv", "names"), [c[1:] for c in CLI_CASES],
                         ids=[c[0] for c in CLI_CASES])  # fmt: skip
def test_the_command_line_refuses(files, request, argv, names):
    case = request.node.callspec.id
    code, out, err, tb = invoke(argv, files, case)
    assert tb is None, tb
    assert "Traceback" not in out + err
    assert code == 2, f"exit code {code}\n{out}\n{err}"
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for name in names:
        assert name in lines[0], lines[0]


def test_dp_refuses_before_solving(files, monkeypatch):
    """A bad output folder or grid is refused before the DP runs."""
    import dp_benchmark.solver as solver

    def no_solve(*args, **kwargs):
        raise AssertionError("the DP ran")

    monkeypatch.setattr(solver, "solve", no_solve)
    for case, argv, _ in CLI_CASES:
        if case.startswith(("solve-", "export-", "compare-")) and "undrivable" not in case:
            code, _, err, tb = invoke(argv, files, case + "-nosolve")
            assert tb is None and code == 2, (case, err, tb)


def test_an_infeasible_dp_reference_keeps_the_other_results(files):
    argv = dict((c[0], c[1]) for c in CLI_CASES)["evaluate-dp-infeasible"]
    code, _, err, _ = invoke(argv, files, "infeasible")
    out = Path(files["root"]) / "new" / "infeasible"
    assert code == 2 and "hill/fuel" in err
    df = pd.read_csv(out / "results.csv")
    assert list(df["policy"]) == ["thermostat"] and df["gap_to_dp_pct"].isna().all()
    assert "hill/fuel" in json.loads((out / "notes.json").read_text())["dp_failed"]


# --- the library and the environments -------------------------------------------------
class Ctx:
    """What the API cases act on: the files, one environment, one vector environment."""

    def __init__(self, files):
        import gymnasium as gym

        import exms_gym  # noqa: F401  (registers ExergyHEV-v0)

        self.f = files
        self.env = gym.make("ExergyHEV-v0", missions=files["tiny_csv"])
        self.env.reset(seed=0)
        self.venv = gym.make_vec("ExergyHEV-v0", num_envs=2, missions=files["tiny_csv"],
                                 vectorization_mode="vector_entry_point")  # fmt: skip
        self.venv.reset(seed=0)

    def make(self, **kwargs):
        import gymnasium as gym

        kwargs.setdefault("missions", self.f["tiny_csv"])
        return gym.make("ExergyHEV-v0", **kwargs)

    def make_vec(self, **kwargs):
        from exms_gym.vector_env import ExergyHEVVectorEnv

        kwargs.setdefault("missions", self.f["tiny_csv"])
        return ExergyHEVVectorEnv(**kwargs)

    def vstep(self, actions):
        return self.venv.step(np.asarray(actions))


def _config(name):
    return lambda c: load_vehicle_config(c.f[name])


def _mission(name):
    return lambda c: load_mission(c.f[name])


def _grid(name):
    return lambda c: load_grid(c.f[name])


def _tree(section: str, key: str, value):
    """The default vehicle tree with one value replaced, parsed from Python values."""

    def run(c):
        tree = yaml.safe_load(VEHICLE)
        tree[section][key]["value"] = value
        parse_vehicle_config(tree, "tree.yaml")

    return run


# fmt: off
# (case, call, the exception, what its message must name)
API_CASES = [
    # vehicle configuration
    ("config-drag-inf", _config("drag_inf_yaml"), ConfigError, ["vehicle.drag_coeff"]),
    ("config-mass-inf", _config("mass_inf_yaml"), ConfigError, ["vehicle.mass_kg"]),
    ("config-tmax-nan", _config("tmax_nan_yaml"), ConfigError, ["generator.t_max_c"]),
    ("config-fmep-nan", _config("fmep_nan_yaml"), ConfigError, ["engine.fmep_c1_kpa"]),
    ("config-count-bool", _config("count_true_yaml"), ConfigError, ["motor.count"]),
    ("config-latin1", _config("vehicle_latin1_yaml"), ConfigError, ["UTF-8"]),
    ("config-empty", _config("vehicle_empty_yaml"), ConfigError, ["mapping"]),
    ("config-tree-bool", _tree("battery", "n_series", True), ConfigError, ["battery.n_series"]),
    ("overlay-unknown-key", lambda c: load_vehicle(c.f["overlay_key_yaml"]), ConfigError,
     ["overlay_key.yaml", "generator.friction", "unknown key path"]),
    ("overlay-cycle", lambda c: load_vehicle(c.f["overlay_loop_a_yaml"]), ConfigError,
     ["cycle of bases"]),
    ("overlay-override", lambda c: load_vehicle("m_atv-paper", {"engine.wall_temp": 500.0}),
     ConfigError, ["engine.wall_temp", "unknown key path"]),
    ("config-tree-nan-in-table", _tree("battery", "r0_cell_ohm", [float("nan")] * 11),
     ConfigError, ["battery.r0_cell_ohm.0"]),
    ("config-tree-inf-in-table", _tree("engine", "willans_efficiency", [float("inf")] * 4),
     ConfigError, ["engine.willans_efficiency.0"]),
    # cycles and grids
    ("mission-gap", _mission("big_csv"), MissionError, ["row 2", "longer than 10 s"]),
    ("mission-gzip-text", _mission("text_csv_gz"), MissionError, ["gzip"]),
    ("mission-gzip-truncated", _mission("truncated_csv_gz"), MissionError, ["gzip"]),
    ("mission-binary", _mission("binary_csv"), MissionError, ["binary.csv"]),
    ("grid-dsoc-nan", _grid("dsoc_nan_yaml"), GridError, ["d_soc"]),
    ("grid-bool", _grid("dtemp_bool_yaml"), GridError, ["d_temp_c"]),
    ("grid-latin1", _grid("grid_latin1_yaml"), GridError, ["UTF-8"]),
    # ExergyHEV-v0: actions
    ("action-text", lambda c: c.env.step("0.5"), ValueError, ["action"]),
    ("action-bool", lambda c: c.env.step(True), ValueError, ["action"]),
    ("action-complex", lambda c: c.env.step(0.5 + 1j), ValueError, ["action"]),
    ("action-complex-array", lambda c: c.env.step(np.array([0.5 + 1j])), ValueError, ["action"]),
    ("action-text-array", lambda c: c.env.step(np.array(["0.5"])), ValueError, ["action"]),
    ("action-bool-array", lambda c: c.env.step(np.array([True])), ValueError, ["action"]),
    ("action-none", lambda c: c.env.step(None), ValueError, ["action"]),
    ("action-two", lambda c: c.env.step([0.1, 0.2]), ValueError, ["action"]),
    ("action-nan", lambda c: c.env.step(np.array([np.nan], np.float32)), ValueError, ["finite"]),
    ("action-outside", lambda c: c.env.step(np.array([2.0])), ValueError, ["[-1, 1]"]),
    ("p-batt-text", lambda c: c.env.unwrapped.step_p_batt("x"), ValueError, ["p_batt_w"]),
    ("p-batt-bool", lambda c: c.env.unwrapped.step_p_batt(True), ValueError, ["p_batt_w"]),
    # ExergyHEV-v0: reset options and arguments
    ("reset-options-key", lambda c: c.env.reset(options={"bogus": 1}), ValueError,
     ["'bogus'", "options"]),
    ("reset-options-type", lambda c: c.env.reset(options=42), ValueError, ["options"]),
    ("make-cfg-invalid", lambda c: c.make(cfg=c.f["drag_inf_yaml"]), ConfigError,
     ["vehicle.drag_coeff"]),
    ("make-cfg-missing", lambda c: c.make(cfg=c.f["missing"] + ".yaml"), ConfigError,
     ["no such"]),
    ("make-cfg-type", lambda c: c.make(cfg=42), ValueError, ["cfg"]),
    ("make-vehicle-profile", lambda c: c.make(vehicle="m_atvv"), ConfigError,
     ["'m_atvv'", "m_atv, m_atv-paper"]),
    ("make-vehicle-overlay", lambda c: c.make(vehicle=c.f["overlay_key_yaml"]), ConfigError,
     ["overlay_key.yaml", "generator.friction"]),
    ("make-vehicle-type", lambda c: c.make(vehicle=42), ValueError, ["vehicle"]),
    ("make-vehicle-and-cfg", lambda c: c.make(vehicle="m_atv", cfg="m_atv"), ValueError,
     ["vehicle", "cfg"]),
    ("make-objective", lambda c: c.make(objective="speed"), ValueError, ["'speed'"]),
    ("make-costs", lambda c: c.make(costs="spline"), ValueError, ["'spline'"]),
    ("make-mission", lambda c: c.make(missions="munsonn.csv"), MissionError, ["munsonn"]),
    ("make-soc-bool", lambda c: c.make(soc_initial=True), ValueError, ["soc_initial"]),
    ("make-soc-outside", lambda c: c.make(soc_initial=0.95), ValueError, ["soc_initial"]),
    ("make-aux-bool", lambda c: c.make(aux_power_kw=True), ValueError, ["aux_power_kw"]),
    ("make-aux-nan", lambda c: c.make(aux_power_kw=float("nan")), ValueError, ["aux_power_kw"]),
    ("make-t-gen-text", lambda c: c.make(t_gen_initial_c="hot"), ValueError, ["t_gen_initial_c"]),
    ("make-scale-bool", lambda c: c.make(reward_scale=True), ValueError, ["reward_scale"]),
    ("make-weights-type", lambda c: c.make(reward_weights=42), ValueError, ["reward_weights"]),
    ("make-weight-bool", lambda c: c.make(reward_weights={"soc": True}), ValueError, ["'soc'"]),
    ("make-horizons-type", lambda c: c.make(preview_horizons_s=5), ValueError,
     ["preview_horizons_s"]),
    ("make-horizons-bool", lambda c: c.make(preview_horizons_s=[True]), ValueError,
     ["preview_horizons_s"]),
    ("make-render-mode", lambda c: c.make(render_mode="screen"), ValueError, ["render_mode"]),
    # the vector environment
    ("vec-num-envs", lambda c: c.make_vec(num_envs=0), ValueError, ["num_envs"]),
    ("vec-num-envs-bool", lambda c: c.make_vec(num_envs=True), ValueError, ["num_envs"]),
    ("vec-max-steps", lambda c: c.make_vec(max_episode_steps=0), ValueError,
     ["max_episode_steps"]),
    ("vec-render", lambda c: c.make_vec(render_mode="human"), ValueError, ["render"]),
    ("vec-action-shape", lambda c: c.vstep([[0.0]] * 3), ValueError, ["shape"]),
    ("vec-action-nan", lambda c: c.vstep([[0.0], [np.nan]]), ValueError, ["environment 1"]),
    ("vec-action-text", lambda c: c.vstep([["0.5"], ["0.5"]]), ValueError, ["actions"]),
    ("vec-action-bool", lambda c: c.vstep([[True], [False]]), ValueError, ["actions"]),
    ("vec-action-complex", lambda c: c.vstep([[0.5 + 1j], [0.0]]), ValueError, ["actions"]),
    ("vec-reset-options-type", lambda c: c.venv.reset(options=42), ValueError, ["options"]),
    ("vec-reset-options-key", lambda c: c.venv.reset(options={"bogus": 1}), ValueError,
     ["'bogus'"]),
    ("vec-reset-seeds", lambda c: c.venv.reset(seed=[1]), ValueError, ["seed"]),
    ("vec-reset-seed-text", lambda c: c.venv.reset(seed="x"), ValueError, ["seed"]),
    ("vec-reset-mask", lambda c: c.venv.reset(options={"reset_mask": [True]}), ValueError,
     ["reset_mask"]),
]
# fmt: on


@pytest.fixture(scope="module")
def ctx(files):
    return Ctx(files)


@pytest.mark.parametrize(("call", "error", "names"), [c[1:] for c in API_CASES],
                         ids=[c[0] for c in API_CASES])  # fmt: skip
@pytest.mark.filterwarnings("ignore:.*render_mode")  # gymnasium's own warning comes first
def test_the_api_refuses(ctx, call, error, names):
    with pytest.raises(error) as info:
        call(ctx)
    message = str(info.value)
    assert "\n" not in message, message
    for name in names:
        assert name in message, message


def test_a_front_on_a_grid_too_coarse_says_so_point_by_point(files, tmp_path):
    """The refusal of each point is recorded as the grid's, not as an infeasible mission."""
    from agents.pareto import pareto_front

    df = pareto_front(tmp_path / "front", cycle=files["ramp_csv"], pair=("fuel", "heat_exergy"),
                      points=2, grid=files["dsoc_coarse_yaml"], log=lambda _: None)  # fmt: skip
    assert len(df) == 2
    assert all(e.startswith("grid too coarse: ") for e in df["error"]), list(df["error"])
    ok = pareto_front(tmp_path / "quick", cycle=files["ramp_csv"], pair=("fuel", "heat_exergy"),
                      points=2, grid="quick", log=lambda _: None)  # fmt: skip
    assert (ok["error"].fillna("") == "").all() and ok["fuel_kg"].notna().all()
