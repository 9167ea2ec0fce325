"""Export a DP problem as plain arrays (``.npz`` or MATLAB ``.mat``) and load it back.

The file holds exactly :data:`dp_benchmark.problem.PROBLEM_KEYS`: the demand, the grids,
the battery tables (pack OCV and R0 over SOC, charge capacity, pack current limits), the
generator's thermal constants, the genset tables of the objective over
(node temperature × P_gen) with linear interpolation in both, the bounds, and the
solver's own optimal cost on that problem, so that another solver (DPM, DynaProg, a
user's own) can be checked against it. ``.mat`` files are written by
``scipy.io.savemat`` and read as they are by MATLAB and Octave.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from dp_benchmark.grid import GridAxes
from dp_benchmark.problem import PROBLEM_KEYS, PowertrainStageModel, ProblemError


def problem_arrays(model: PowertrainStageModel, axes: GridAxes) -> dict[str, Any]:
    """The arrays of a powertrain-backed problem on the given grid (without optimal_cost)."""
    pt = model.pt
    tables = pt.cost_tables()
    g = pt.cfg.generator
    return {
        "dt_s": model.dt_s,
        "p_req_w": model.p_req_w,
        "soc_grid": axes.soc,
        "temp_grid_c": axes.temp_c,
        "p_batt_grid_w": axes.p_batt_w,
        "soc_initial": model.soc_initial,
        "soc_final_min": model.soc_final_min,
        "soc_final_max": model.soc_final_max,
        "t_gen_initial_c": model.t_gen_initial_c,
        "t0_c": model.t0_c,
        "ocv_soc": pt.soc_table,
        "ocv_v": pt.ocv_table_v,
        "r0_soc": pt.soc_table,
        "r0_ohm": pt.r0_table_ohm,
        "q_batt_c": pt.cfg.battery.capacity_c,
        "i_batt_min_a": pt.i_batt_min_a,
        "i_batt_max_a": pt.i_batt_max_a,
        "c_gen_j_per_k": g.thermal_capacity_j_per_k,
        "h_gen_w_per_k": g.heat_transfer_coeff_w_per_k,
        "t_gen_max_c": model.t_gen_max_c,
        "p_gen_table_w": tables["p_gen_table_w"],
        "node_temp_c": tables["node_temp_c"],
        "gen_loss_w": tables["gen_loss_w"],
        "running_cost": tables["running_cost"],
        "p_gen_min_w": pt.p_gen_min_w,
        "p_gen_max_w": pt.p_gen_max_w,
        "soc_min": model.soc_min,
        "soc_max": model.soc_max,
    }


def write_problem(path: str | Path, arrays: dict[str, Any]) -> Path:
    """Write the problem arrays to ``.npz`` or ``.mat`` (chosen by the suffix)."""
    path = Path(path)
    missing = [k for k in PROBLEM_KEYS if k not in arrays]
    if missing:
        raise ProblemError(f"cannot export: arrays miss {missing}")
    data = {k: np.asarray(arrays[k], dtype=np.float64) for k in PROBLEM_KEYS}
    bad = [k for k, v in data.items() if not np.isfinite(v).all()]
    if bad:
        raise ProblemError(f"cannot export non-finite arrays {bad}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".npz":
        # numpy's stubs let **data reach the keyword allow_pickle (bool); every key here is
        # an array name of PROBLEM_KEYS
        np.savez_compressed(path, **data)  # type: ignore[arg-type]
    elif path.suffix == ".mat":
        from scipy.io import savemat

        savemat(path, data, do_compression=True, oned_as="column")
    else:
        raise ProblemError(f"unknown problem file type {path.suffix!r}; use .npz or .mat")
    return path


def read_problem(path: str | Path) -> dict[str, np.ndarray]:
    """Read a problem file written by :func:`write_problem` (or by another tool, same keys)."""
    path = Path(path)
    if not path.is_file():
        raise ProblemError(f"no problem file {path}")
    if path.suffix not in (".npz", ".mat"):
        raise ProblemError(f"unknown problem file type {path.suffix!r}; use .npz or .mat")
    try:
        data = _load_arrays(path)
    except (OSError, EOFError, ValueError, zipfile.BadZipFile) as err:
        what = " ".join(str(err).split()) or type(err).__name__
        raise ProblemError(f"{path}: not a readable {path.suffix} problem file ({what})") from None
    if not isinstance(data, dict):
        raise ProblemError(f"{path}: not a {path.suffix} file of named arrays")
    missing = [k for k in PROBLEM_KEYS if k not in data and k != "optimal_cost"]
    if missing:
        raise ProblemError(f"{path}: problem file misses {missing}")
    return data


def _load_arrays(path: Path) -> Any:
    if path.suffix == ".npz":
        try:
            f = np.load(path)  # no pickles: a file of Python objects is refused
        except ValueError as err:
            if "pickled" in str(err):
                raise ValueError("not a NumPy .npz archive") from None
            raise
        if not isinstance(f, np.lib.npyio.NpzFile):
            raise ValueError("one array, not an archive of named arrays")
        with f:
            return {k: f[k] for k in f.files}
    from scipy.io import loadmat
    from scipy.io.matlab import MatReadError

    try:
        return {k: v for k, v in loadmat(path).items() if not k.startswith("__")}
    except MatReadError as err:
        raise ValueError(str(err)) from None


def axes_from_arrays(data: dict[str, Any]):
    """The grid stored in a problem file, as solver axes."""
    from dp_benchmark.grid import DPGrid

    soc = np.ravel(data["soc_grid"]).astype(float)
    temp = np.ravel(data["temp_grid_c"]).astype(float)
    u = np.ravel(data["p_batt_grid_w"]).astype(float)
    for name, ax in (("soc_grid", soc), ("temp_grid_c", temp), ("p_batt_grid_w", u)):
        if ax.size < 2 or not np.allclose(np.diff(ax), ax[1] - ax[0], rtol=1e-6, atol=0):
            raise ProblemError(f"{name} must be a uniform increasing axis of >= 2 points")
        if ax[1] <= ax[0]:
            raise ProblemError(f"{name} must increase")
    grid = DPGrid(float(soc[1] - soc[0]), float(temp[1] - temp[0]), float(u[1] - u[0]),
                  name="file")  # fmt: skip
    return GridAxes(soc, temp, u, grid)
