"""The sensitivity study's file (``configs/sweeps/sensitivity.yaml``) and its variants.

A *study* (docs/modelling.md §12) names the missions, objectives, grid and costs, and the
uncertain parameters, each with its values and its source. A parameter either sets one key
path of the vehicle configuration (``set``) or scales several together (``scale``, its
values factors on the base's values); ``with`` sets other keys alongside every value:

.. code-block:: yaml

    missions: [munson, munson-slope]
    objectives: [fuel, heat_exergy]
    grid: quick
    parameters:
      wall_temp:
        label: engine wall temperature
        unit: K
        set: engine.wall_temp_k
        values: [430.0, 650.0]
        source: "Heywood (1988), ch. 12"

Every key is checked when the study is read, against the base vehicle, and a refusal names
it (``parameters.wall_temp.values[1]``). The study is one-at-a-time: the base, then one
*variant* per value of each parameter, that value alone changed (:func:`expand_study`);
each variant is one DP sweep (:func:`variant_spec`) of every mission and objective.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, PositiveInt, ValidationError

from agents.sweep_spec import SweepError, SweepSpec, parse_spec, validation_lines
from exms_gym.config import VehicleConfig, config_path, with_overrides
from exms_gym.objectives import OBJECTIVES
from exms_gym.profiles import PROFILES, Vehicle, load_vehicle

__all__ = ["BASE", "DEFAULT_STUDY", "Parameter", "Study", "StudyError", "Variant",
           "expand_study", "load_study", "parse_study", "value_at", "variant_maps",
           "variant_spec"]  # fmt: skip

#: the shipped study
DEFAULT_STUDY = config_path("sweeps", "sensitivity.yaml")
#: the name of the variant that changes nothing
BASE = "base"


class StudyError(ValueError):
    """A study that cannot be run; the message names the file and the key."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


NonBlank = Annotated[str, Field(min_length=1, pattern=r"\S")]


class Parameter(_Strict):
    """One uncertain parameter: what it changes, its values and the source of its range;
    ``with`` (``with_`` here) sets other key paths to fixed values alongside every value,
    a reading that only makes sense together with the parameter's."""

    label: NonBlank
    unit: str = ""
    set: str | None = None
    scale: list[str] | None = None
    with_: dict[str, Any] = Field(default={}, alias="with")
    values: Annotated[list[Any], Field(min_length=1)]
    source: NonBlank

    @property
    def keys(self) -> tuple[str, ...]:
        """The key paths the parameter's values set."""
        return (self.set,) if self.set is not None else tuple(self.scale or ())

    @property
    def changes(self) -> tuple[str, ...]:
        """Every key path a variant of the parameter may change."""
        return (*self.keys, *self.with_)


class Study(_Strict):
    """A validated study (see the module's docstring)."""

    missions: Annotated[list[str], Field(min_length=1)]
    objectives: Annotated[list[str], Field(min_length=1)] = list(OBJECTIVES)
    grid: str = "quick"
    costs: Literal["poly", "table"] = "poly"
    horizon_s: PositiveInt | None = None
    parameters: Annotated[dict[str, Parameter], Field(min_length=1)]


@dataclass(frozen=True)
class Variant:
    """The base (``parameter`` empty) or one parameter at one of its values.

    Attributes:
        parameter: the parameter's name in the study, ``""`` for the base.
        value: the parameter's value (a factor for a ``scale`` parameter); ``None`` for
            the base.
        overrides: what the variant sets in the vehicle configuration, by key path.
        cfg: the vehicle configuration of the variant.
        base: the vehicle the variant changes (a profile or a vehicle file).
    """

    parameter: str
    value: Any
    overrides: dict[str, Any] = field(compare=False)
    cfg: VehicleConfig = field(compare=False, repr=False)
    base: Vehicle = field(compare=False, repr=False)

    @property
    def name(self) -> str:
        return BASE if not self.parameter else f"{self.parameter}={self.value}"


def _fail(file: str, key: str, msg: str) -> StudyError:
    return StudyError(f"invalid sensitivity study:\n  {file}: {key}: {msg}")


def _format(file: str, err: ValidationError) -> StudyError:
    return StudyError(validation_lines(file, err, "sensitivity study"))


_NO_KEY = object()


def _leaf(cfg: VehicleConfig, path: str) -> Any:
    """The value at a dotted key path, ``_NO_KEY`` if it names none or a section (an
    optional reading left out is a key, holding ``None``)."""
    node: Any = cfg.model_dump()
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return _NO_KEY
        node = node[part]
    return _NO_KEY if isinstance(node, dict) else node


def value_at(cfg: VehicleConfig, path: str) -> Any:
    """The configured value at a dotted key path (``None`` if it names none or a section,
    or an optional reading the configuration leaves out)."""
    node = _leaf(cfg, path)
    return None if node is _NO_KEY else node


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _overrides(p: Parameter, value: Any, base: VehicleConfig) -> dict[str, Any]:
    if p.set is not None:
        return {**p.with_, p.set: value}
    return {**p.with_, **{k: float(value) * float(value_at(base, k)) for k in p.keys}}


def _changes_nothing(over: dict[str, Any], base: VehicleConfig) -> bool:
    return all(value_at(base, k) == v for k, v in over.items())


def _check_parameter(name: str, p: Parameter, base: VehicleConfig, file: str) -> None:
    at = f"parameters.{name}"
    if (p.set is None) == (p.scale is None):
        raise _fail(file, at, "give either set (one key path) or scale (key paths)")
    if p.scale is not None and not p.scale:
        raise _fail(file, f"{at}.scale", "give at least one key path")
    for key in p.keys:
        where = f"{at}.set" if p.set is not None else f"{at}.scale"
        if _leaf(base, key) is _NO_KEY:
            raise _fail(file, where, f"{key}: unknown key path of the vehicle configuration")
        if p.scale is not None and not _is_number(value_at(base, key)):
            raise _fail(file, where, f"{key}: a scaled key must hold a number")
    for key in p.with_:
        if _leaf(base, key) is _NO_KEY:
            raise _fail(file, f"{at}.with", f"{key}: unknown key path of the vehicle configuration")
        if key in p.keys:
            raise _fail(file, f"{at}.with", f"{key}: the parameter's own key")
    for i, v in enumerate(p.values):
        if p.scale is not None and (not _is_number(v) or v <= 0):
            raise _fail(file, f"{at}.values[{i}]", f"a scale factor must be a number > 0, "
                        f"got {v!r}")  # fmt: skip
        try:
            with_overrides(base, _overrides(p, v, base))
        except ValueError as err:
            msg = " ".join(str(err).split())
            raise _fail(file, f"{at}.values[{i}]", f"{v!r} refused: {msg}") from None
    if len(set(map(repr, p.values))) != len(p.values):
        raise _fail(file, f"{at}.values", "a value is given twice")


def parse_study(
    data: Any, file: str | Path = "<study>", base: Vehicle | str | Path | None = None,
    folder: str | Path = ".",
) -> Study:  # fmt: skip
    """Validate a study mapping against the base vehicle configuration ``base`` (default:
    the default profile); a grid file is taken from ``folder``.

    Raises:
        StudyError: naming ``file`` and the key: an unknown or missing key, a parameter
            without its source, a key path that names no value of the configuration, a
            value the configuration refuses, an unknown mission, objective or grid.
    """
    from dp_benchmark.grid import load_grid
    from exms_gym.missions import list_missions

    file = str(file)
    if not isinstance(data, dict):
        raise StudyError(f"{file}: a sensitivity study must be a mapping")
    try:
        study = Study.model_validate(data)
    except ValidationError as err:
        raise _format(file, err) from None
    cfg = load_vehicle(base).cfg
    known = list_missions()
    for i, m in enumerate(study.missions):
        if m not in known:
            raise _fail(file, f"missions[{i}]", f"unknown mission {m!r}; expected one of {known}")
    for i, o in enumerate(study.objectives):
        if o not in OBJECTIVES:
            raise _fail(file, f"objectives[{i}]", f"unknown objective {o!r}; expected one "
                        f"of {', '.join(OBJECTIVES)}")  # fmt: skip
    local = Path(folder) / study.grid
    if local.suffix and local.is_file():
        study = study.model_copy(update={"grid": str(local.resolve())})
    try:
        load_grid(study.grid)
    except ValueError as err:
        raise _fail(file, "grid", str(err)) from None
    for name, p in study.parameters.items():
        _check_parameter(name, p, cfg, file)
    return study


def load_study(path: str | Path | None = None, base: Vehicle | str | Path | None = None) -> Study:
    """Read and validate a study YAML file (default: :data:`DEFAULT_STUDY`)."""
    path = Path(path) if path is not None else DEFAULT_STUDY
    if not path.is_file():
        raise StudyError(f"{path}: no such sensitivity study")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as err:
        raise StudyError(f"{path}: not valid YAML: {err}") from None
    return parse_study(data, path, base, path.parent)


def expand_study(study: Study, base: Vehicle | str | Path | None = None) -> list[Variant]:
    """The base, then one variant per value of each parameter, in the study's order; a
    value that is the base's own (a reading the base already takes, a factor of 1) is no
    variant, so that one study serves every profile."""
    vehicle = load_vehicle(base)
    out = [Variant("", None, {}, vehicle.cfg, vehicle)]
    for name, p in study.parameters.items():
        for v in p.values:
            over = _overrides(p, v, vehicle.cfg)
            if not _changes_nothing(over, vehicle.cfg):
                out.append(Variant(name, v, over, load_vehicle(vehicle, over).cfg, vehicle))
    return out


def variant_spec(study: Study, variant: Variant) -> SweepSpec:
    """The DP sweep of one variant: every mission and objective, trajectories kept."""
    data = {
        "kind": "dp",
        "missions": study.missions,
        "objectives": study.objectives,
        "grid": study.grid,
        "costs": study.costs,
        "horizon_s": study.horizon_s,
        "trajectories": True,
        "vehicle": {
            "base": [_reference(variant.base)],
            **{k: [v] for k, v in variant.overrides.items()},
        },
    }
    try:
        return parse_spec(data, f"sensitivity variant {variant.name}")
    except SweepError as err:
        raise StudyError(str(err)) from None


def _reference(vehicle: Vehicle) -> str:
    """What a sweep spec names the vehicle by: its profile's name, or its file."""
    if vehicle.name in PROFILES and not vehicle.overrides:
        return vehicle.name
    if vehicle.overrides:
        raise StudyError("a study's base is a profile or a vehicle file, without overrides")
    return str(vehicle.path.resolve())


def variant_maps(variant: Variant) -> Any:
    """The genset maps of a variant (:func:`exms_gym.maps.load_maps`), or ``None`` where
    the genset cannot make its operating lines (no feasible point at some power of the
    grid: every run of the variant is refused with that reason)."""
    from exms_gym.maps import load_maps

    try:
        return load_maps(variant.cfg)
    except RuntimeError:
        return None
