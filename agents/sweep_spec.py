"""The sweep specification (``exms sweep SPEC.yaml``) and its expansion into runs.

A spec is a YAML mapping of axes; every combination of their values is one run:

.. code-block:: yaml

    kind: dp                    # dp (a DP solve per run) | evaluate (a policy per run)
    missions: [munson, munson-slope]    # shipped missions
    cycles: [my_cycle.csv]      # cycle CSV files, relative to the spec file
    objectives:                 # a name, or a weight set {objective: weight}
      - fuel
      - {fuel: 1, heat_exergy: 0.5}
    aux_kw: [null, 40]          # constant auxiliary load [kW]; null: the mission's own
    grid: [quick]               # quick | paper | a grid YAML file, relative to the spec
    costs: [poly]               # poly | table
    vehicle:                    # overrides of the vehicle config, by key path
      base: [m_atv, m_atv-paper]  # the vehicles they apply to (default m_atv)
      generator.heat_transfer_coeff_w_per_k: [40, 54.64, 80]
    policies: [thermostat, ecms]        # evaluate only: builtin names or model.zip files
    horizon_s: 60               # keep the first N s of every mission (default: whole)
    trajectories: false         # dp only: keep each run's trajectory (DIR/trajectories/)
    resources:                  # what each run asks of Ray
      num_cpus: 1
      memory_gb: null           # null: estimated from the grid and the mission length
      custom: {}                # custom Ray resources per run, e.g. {big_node: 1}
      spread: false             # spread the runs over the nodes

An axis given as a single value is an axis of one. ``vehicle`` may also be a profile name
or a vehicle file (or a list of them), short for ``{base: ...}``; a file is taken relative
to the spec. Every key is checked when the spec is read, and a refusal names it
(``objectives[2]``, ``vehicle.generator.x``, ``vehicle.base[1]``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PositiveInt,
    ValidationError,
    field_validator,
)

from exms_gym.digest import digest
from exms_gym.objectives import OBJECTIVES, check_objective

__all__ = ["Run", "SweepError", "SweepSpec", "expand", "load_spec", "objective_argument",
           "parse_spec", "run_memory_bytes", "validation_lines"]  # fmt: skip

# what a solve's process holds besides the stored cost-to-go and policy (interpreter,
# libraries, genset maps, one stage's work arrays): 5.2 GB peak on the paper grid of which
# 4.6 GB are stored (README), so about 0.6 GB
BASE_MEMORY_BYTES = 640 * 2**20


class SweepError(ValueError):
    """A sweep that cannot be run; the message names the file and the key."""


def _number(v: Any) -> Any:
    """A finite number, not a bool (YAML's ``yes`` is no weight)."""
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"expected a finite number, got {v!r}")
    return float(v)


Number = Annotated[float, BeforeValidator(_number)]


def _as_list(v: Any) -> Any:
    return v if isinstance(v, list) else [v]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Resources(_Strict):
    """What each run asks of Ray."""

    num_cpus: PositiveInt = 1
    memory_gb: Annotated[float, Field(gt=0)] | None = None
    custom: dict[str, Annotated[float, Field(gt=0)]] = {}
    spread: bool = False


class SweepSpec(_Strict):
    """A validated sweep spec (see the module's docstring); paths are resolved."""

    kind: Literal["dp", "evaluate"]
    missions: list[str] = []
    cycles: list[str] = []
    objectives: list[Any] = ["fuel"]  # names or weight sets, checked by _check
    aux_kw: list[Any] = [None]  # kW or None, checked by _check
    grid: list[str] = ["quick"]
    costs: list[Literal["poly", "table"]] = ["poly"]
    vehicle: dict[str, list[Any]] = {}
    policies: list[str] = []
    horizon_s: PositiveInt | None = None
    trajectories: bool = False
    resources: Resources = Resources()

    @field_validator("missions", "cycles", "objectives", "aux_kw", "grid", "costs", "policies",
                     mode="before")  # fmt: skip
    @classmethod
    def _axis(cls, v: Any) -> Any:
        return _as_list(v)

    @field_validator("vehicle", mode="before")
    @classmethod
    def _overrides(cls, v: Any) -> Any:
        if isinstance(v, str) or isinstance(v, list) and all(isinstance(x, str) for x in v):
            v = {"base": v}  # a vehicle, or a list of them
        return {k: _as_list(x) for k, x in v.items()} if isinstance(v, dict) else v

    @property
    def overrides(self) -> dict[str, list[Any]]:
        """The axes of vehicle overrides, by key path (``vehicle`` without ``base``)."""
        return {k: v for k, v in self.vehicle.items() if k != "base"}

    @property
    def bases(self) -> list[str | None]:
        """The vehicles the overrides apply to (``None``: the default profile)."""
        return list(self.vehicle.get("base", [None]))


def objective_argument(weights: str | dict[str, float]) -> str:
    """What a run hands the powertrain for a weight set: the objective's canonical name
    (:func:`exms_gym.objectives.check_objective`).

    >>> objective_argument({"heat_exergy": 1})
    'heat_exergy'
    >>> objective_argument({"heat_exergy": 0.5, "fuel": 1})
    'fuel=1,heat_exergy=0.5'

    Raises:
        SweepError: a weight set the objectives refuse, with their reason.
    """
    try:
        return check_objective(weights)
    except ValueError as err:
        raise SweepError(f"weight set {weights}: {err}") from None


def validation_lines(file: str, err: ValidationError, what: str) -> str:
    """A pydantic error as ``invalid <what>:`` and one line per key path (``a.b[2].c``)."""
    lines = []
    for e in err.errors():
        loc = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in e["loc"])[1:]
        if e["type"] == "extra_forbidden":
            lines.append(f"{file}: {loc}: unknown key")
        elif e["type"] == "missing":
            lines.append(f"{file}: {loc}: missing key")
        else:
            lines.append(f"{file}: {loc}: {e['msg']} (got {e.get('input')!r})")
    return f"invalid {what}:\n  " + "\n  ".join(dict.fromkeys(lines))


def _refused_at(
    overrides: dict[str, list[Any]], combo: tuple[Any, ...], valid: list[tuple[Any, ...]]
) -> str:
    """Where a refused combination of override values is named: the one value that breaks
    it (a lone key's value, or the value that differs from a valid combination's), else
    the whole combination."""
    keys = list(overrides)

    def value(i: int) -> str:
        return f"vehicle.{keys[i]}[{overrides[keys[i]].index(combo[i])}]"

    if len(keys) == 1:
        return value(0)
    for ok in valid:
        off = [i for i, (a, b) in enumerate(zip(ok, combo, strict=True)) if a != b]
        if len(off) == 1:
            return value(off[0])
    return "vehicle (" + ", ".join(f"{k}: {v!r}" for k, v in zip(keys, combo, strict=True)) + ")"


def _check(spec: SweepSpec, file: str, base: Path) -> SweepSpec:
    """The checks that need the project: names, files, grids, overrides, policies."""
    from agents.evaluate_runs import BUILTIN_POLICIES
    from dp_benchmark.grid import load_grid
    from exms_gym.config import with_overrides
    from exms_gym.missions import list_missions
    from exms_gym.profiles import PROFILES, load_vehicle

    def fail(key: str, msg: str) -> SweepError:
        return SweepError(f"invalid sweep spec:\n  {file}: {key}: {msg}")

    if not spec.missions and not spec.cycles:
        raise fail("missions", "give at least one mission or cycle file")
    for axis in ("objectives", "aux_kw", "grid", "costs"):
        if not getattr(spec, axis):
            raise fail(axis, "give at least one value")
    known = list_missions()
    for i, m in enumerate(spec.missions):
        if m not in known:
            raise fail(f"missions[{i}]", f"unknown mission {m!r}; expected one of {known}")
    cycles = []
    for i, c in enumerate(spec.cycles):
        path = (base / c).resolve()
        if not path.is_file():
            raise fail(f"cycles[{i}]", f"no such file {path}")
        cycles.append(str(path))
    objectives = [_weights(o, f"objectives[{i}]", fail) for i, o in enumerate(spec.objectives)]
    aux = []
    for i, a in enumerate(spec.aux_kw):
        try:
            aux.append(None if a is None else _number(a))
        except ValueError as err:
            raise fail(f"aux_kw[{i}]", f"{err} (kW) or null") from None
        if a is not None and a < 0:
            raise fail(f"aux_kw[{i}]", f"an auxiliary load must be >= 0 kW, got {a}")
    grids = []
    for i, g in enumerate(spec.grid):
        local = base / g
        ref = str(local.resolve()) if local.suffix and local.is_file() else g
        try:
            load_grid(ref)
        except ValueError as err:
            raise fail(f"grid[{i}]", str(err)) from None
        grids.append(ref)
    if "base" in spec.vehicle and not spec.vehicle["base"]:
        raise fail("vehicle.base", "give at least one vehicle")
    bases: list[str | None] = []
    cfgs = []
    for i, b in enumerate(spec.bases):
        vref = b
        if isinstance(b, str) and b not in PROFILES and (Path(b).suffix or "/" in b):
            vref = str((base / b).resolve())  # a vehicle file, relative to the spec
        try:
            cfgs.append(load_vehicle(vref).cfg)
        except ValueError as err:
            raise fail(f"vehicle.base[{i}]", str(err).replace("\n", " ")) from None
        bases.append(vref)
    for key, values in spec.overrides.items():
        if not values:
            raise fail(f"vehicle.{key}", "give at least one value")
    # every combination the sweep runs (keys that go together, such as the light-load
    # reading's, are valid only together)
    keys = list(spec.overrides)
    for cfg in cfgs:
        valid: list[tuple[Any, ...]] = []
        for combo in itertools.product(*(spec.overrides[k] for k in keys)):
            try:
                with_overrides(cfg, dict(zip(keys, combo, strict=True)))
            except ValueError as err:
                where = _refused_at(spec.overrides, combo, valid)
                raise fail(where, str(err).replace("\n", " ")) from None
            valid.append(combo)
    if spec.kind == "dp" and spec.policies:
        raise fail("policies", "a dp sweep takes no policies (kind: evaluate does)")
    if spec.kind == "evaluate" and spec.trajectories:
        raise fail("trajectories", "only a dp sweep keeps its runs' trajectories")
    if spec.kind == "evaluate" and not spec.policies:
        raise fail("policies", "an evaluate sweep needs at least one policy")
    policies = []
    for i, p in enumerate(spec.policies):
        path = base / p
        if p in BUILTIN_POLICIES:
            policies.append(p)
        elif p.endswith(".zip") and path.is_file() or path.is_dir():
            policies.append(str(path.resolve()))
        else:
            raise fail(f"policies[{i}]", f"unknown policy {p!r}; expected one of "
                       f"{', '.join(BUILTIN_POLICIES)} or a model .zip file")  # fmt: skip
    vehicle = {**spec.vehicle, "base": bases} if "base" in spec.vehicle else spec.vehicle
    update = {"cycles": cycles, "grid": grids, "policies": policies, "objectives": objectives,
              "aux_kw": aux, "vehicle": vehicle}  # fmt: skip
    return spec.model_copy(update=update)


def _weights(o: Any, key: str, fail) -> str | dict[str, float]:
    """An objective's name, or a weight set ``{objective: weight >= 0}`` with floats."""
    expected = f"expected one of {', '.join(OBJECTIVES)} or a mapping of them to weights"
    if isinstance(o, str):
        if o not in OBJECTIVES:
            raise fail(key, f"unknown objective {o!r}; {expected}")
        return o
    if not isinstance(o, dict) or not o:
        raise fail(key, f"got {o!r}; {expected}")
    out = {}
    for name, w in o.items():
        if name not in OBJECTIVES:
            raise fail(f"{key}.{name}", f"unknown objective {name!r}; {expected}")
        try:
            out[name] = _number(w)
        except ValueError as err:
            raise fail(f"{key}.{name}", f"a weight: {err}") from None
        if out[name] < 0:
            raise fail(f"{key}.{name}", f"a weight must be >= 0, got {w}")
    if not any(w > 0 for w in out.values()):
        raise fail(key, "a weight set needs a positive weight")
    try:
        objective_argument(out)
    except SweepError as err:
        raise fail(key, str(err)) from None
    return out


def parse_spec(data: Any, file: str | Path = "<spec>", base: str | Path = ".") -> SweepSpec:
    """Validate a spec mapping; relative files are taken from ``base``.

    Raises:
        SweepError: naming ``file`` and the key of every refused value.
    """
    if not isinstance(data, dict):
        raise SweepError(f"{file}: a sweep spec must be a mapping of axes")
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as err:
        raise SweepError(validation_lines(str(file), err, "sweep spec")) from None
    return _check(spec, str(file), Path(base))


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a sweep spec YAML file."""
    path = Path(path)
    if not path.is_file():
        raise SweepError(f"{path}: no such sweep spec")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise SweepError(f"{path}: not valid YAML: {err}") from None
    return parse_spec(data, path, path.parent)


@dataclass(frozen=True)
class Run:
    """One combination of the axes: its table ``inputs``, its content ``key`` and the
    ``payload`` a worker runs (the mission's arrays, the vehicle config, the grid)."""

    key: str
    inputs: dict[str, Any]
    payload: dict[str, Any]
    memory_bytes: int


def run_memory_bytes(grid: Any, cfg: Any, n_stages: int, store_policy: bool = True) -> int:
    """Memory one DP solve holds: the float32 cost-to-go of every stage, the uint16 policy
    (``store_policy``), the viable-temperature bounds, and :data:`BASE_MEMORY_BYTES`."""
    from dp_benchmark.grid import uniform_axis

    soc_lo = cfg.battery.soc_min if grid.soc_min is None else grid.soc_min
    soc_hi = cfg.battery.soc_max if grid.soc_max is None else grid.soc_max
    t_lo = cfg.reference.t0_c if grid.temp_min_c is None else grid.temp_min_c
    t_hi = grid.temp_max_c
    if t_hi is None:
        cells = math.ceil((cfg.generator.t_max_c - t_lo) / grid.d_temp_c - 1e-9)
        t_hi = t_lo + max(cells, 1) * grid.d_temp_c
    n_soc = uniform_axis(soc_lo, soc_hi, grid.d_soc, "soc").size
    n_t = uniform_axis(t_lo, t_hi, grid.d_temp_c, "temp_c").size
    stored = (n_stages + 1) * (n_soc + 2) * n_t * 4 + (n_stages + 1) * (n_soc + 1) * 8
    if store_policy:
        stored += n_stages * n_soc * n_t * 2
    return int(BASE_MEMORY_BYTES + stored)


def _mission(source: str, aux_kw: float | None, horizon_s: int | None) -> dict[str, Any]:
    from exms_gym.missions import load_mission

    m = load_mission(source, aux_power_kw=aux_kw)
    n = m.n_steps + 1 if horizon_s is None else min(m.n_steps + 1, horizon_s + 1)
    arrays = {k: np.asarray(getattr(m, k)[:n]) for k in ("time_s", "speed_mps", "grade",
                                                          "aux_power_w")}  # fmt: skip
    return {"name": m.name, "description": m.description, "provenance": m.provenance, **arrays}


def expand(spec: SweepSpec) -> list[Run]:
    """Every combination of the spec's axes, in a fixed order, each with its content key:
    the digest of its inputs, the cycle file's content, the grid's values and the vehicle
    config after the overrides (so an edited cycle, grid or vehicle file runs again)."""

    from dp_benchmark.grid import load_grid
    from exms_gym.profiles import load_vehicle

    vehicles = {b: load_vehicle(b) for b in spec.bases}
    sources = [(m, None) for m in spec.missions] + [(None, c) for c in spec.cycles]
    over_keys = list(spec.overrides)
    over_values = list(itertools.product(*(spec.overrides[k] for k in over_keys)))
    policies: list[str | None] = [*spec.policies] or [None]
    grids = {g: load_grid(g) for g in spec.grid}
    cycle_digest = {c: digest(Path(c).read_bytes()) for c in spec.cycles}
    missions: dict[tuple, dict[str, Any]] = {}
    cfgs: dict[tuple, Any] = {}
    runs = []
    for (mission, cycle), objective, aux, g, costs, b, values, policy in itertools.product(
        sources, spec.objectives, spec.aux_kw, spec.grid, spec.costs, spec.bases, over_values,
        policies,
    ):  # fmt: skip
        overrides = dict(zip(over_keys, values, strict=True))
        ckey = (b, *(digest(v) for v in values))
        if ckey not in cfgs:
            cfgs[ckey] = load_vehicle(vehicles[b], overrides)
        vehicle = cfgs[ckey]
        cfg = vehicle.cfg
        src = mission if mission is not None else cycle
        assert src is not None  # one of them by construction
        if (src, aux) not in missions:
            missions[(src, aux)] = _mission(src, aux, spec.horizon_s)
        m = missions[(src, aux)]
        name = label = objective_argument(objective)  # canonical: fuel=1,heat_exergy=0.5
        grid = grids[g]
        inputs = {"kind": spec.kind, "mission": m["name"], "cycle": cycle or "",
                  "objective": label, "aux_kw": aux, "grid": grid.name, "costs": costs,
                  "horizon_s": spec.horizon_s, "policy": policy or "", **vehicle.record(),
                  **{f"vehicle.{k}": v for k, v in overrides.items()}}  # fmt: skip
        key = digest({"kind": spec.kind, "mission": mission, "cycle": cycle_digest.get(cycle),
                      "objective": name, "aux_kw": aux, "grid": {**grid.as_dict(), "name": None},
                      "costs": costs, "horizon_s": spec.horizon_s, "policy": policy,
                      "vehicle": cfg.digest(),
                      **({"trajectories": True} if spec.trajectories else {})})  # fmt: skip
        n_stages = len(m["time_s"]) - 1
        if spec.resources.memory_gb is not None:
            mem = int(spec.resources.memory_gb * 1e9)
        elif spec.kind == "dp" or policy == "dp":
            mem = run_memory_bytes(grid, cfg, n_stages, store_policy=spec.kind == "dp")
        else:
            mem = BASE_MEMORY_BYTES
        payload = {"kind": spec.kind, "mission": m, "objective": name, "aux_kw": aux,
                   "grid": grid, "costs": costs, "cfg": cfg, "policy": policy,
                   "num_cpus": spec.resources.num_cpus,
                   "trajectories": spec.trajectories}  # fmt: skip
        runs.append(Run(key, inputs, payload, mem))
    return runs
