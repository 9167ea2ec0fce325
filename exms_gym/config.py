"""Validated, immutable configuration of the vehicle.

A vehicle file (``configs/vehicle/m_atv.yaml``) is a tree of sections whose leaves are
``{value: ..., source: ...}`` pairs: the value carries its unit in the key name, the source
says where it comes from. :func:`load_vehicle_config` strips the sources into a flat
``{key path: source}`` mapping and validates the values with pydantic. Anything a model
cannot use is refused with :class:`ConfigError`, whose message names the file and the key
path: an unknown or missing key, a wrong type (a boolean or a quoted number where a
number belongs), a value that is not finite (``.inf``, ``.nan``), or a physically
impossible value. The file must be UTF-8 text.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    NonNegativeFloat,
    PositiveFloat,
    PositiveInt,
    ValidationError,
    model_validator,
)

from exms_gym.digest import digest as digest_of

Fraction = float


class ConfigError(ValueError):
    """A configuration file that cannot be used; the message names the file and key path."""


def shipped_path(package: str, *parts: str) -> Path:
    """Path of a file or folder shipped inside an installed package of this project.

    The packages are installed as plain files (from a wheel, or editable from a clone), so
    the resource is a real path that ``open``, ``glob`` and ``stat`` take as they are.

    >>> shipped_path("exms_gym", "data", "missions", "munson.csv").is_file()
    True
    """
    root = resources.files(package)
    if not isinstance(root, Path):
        raise ConfigError(f"package {package} is not installed as plain files: {root}")
    return root.joinpath(*parts)


def config_path(*parts: str) -> Path:
    """Path of a shipped configuration file or folder: vehicle, missions, dp grids, agents,
    sweeps.

    The files live in the source tree's ``configs/`` folder and are installed as the
    package ``exms_gym.configs``.

    >>> config_path("dp", "quick.yaml").name
    'quick.yaml'
    >>> sorted(p.name for p in config_path().iterdir() if p.is_dir())
    ['agents', 'dp', 'missions', 'sweeps', 'vehicle']
    """
    return shipped_path("exms_gym.configs", *parts)


DEFAULT_VEHICLE = config_path("vehicle", "m_atv.yaml")


class _Section(BaseModel):
    # strict: no bool for a number, no text for a number; finite numbers only
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


def _strictly_increasing(name: str, xs: tuple[float, ...]) -> None:
    if len(xs) < 2 or any(b <= a for a, b in zip(xs, xs[1:], strict=False)):
        raise ValueError(f"{name} must hold at least two strictly increasing values")


class ReferenceConfig(_Section):
    t0_c: float = Field(ge=-50.0, le=60.0)
    p0_bar: PositiveFloat
    mole_fraction_n2: float = Field(gt=0.0, lt=1.0)
    mole_fraction_o2: float = Field(gt=0.0, lt=1.0)
    mole_fraction_h2o: float = Field(gt=0.0, lt=1.0)
    mole_fraction_co2: float = Field(gt=0.0, lt=1.0)

    @model_validator(mode="after")
    def _fractions(self) -> ReferenceConfig:
        total = self.mole_fraction_n2 + self.mole_fraction_o2
        total += self.mole_fraction_h2o + self.mole_fraction_co2
        if total > 1.0 + 1e-9:
            raise ValueError(f"reference mole fractions add up to {total:.4f} > 1")
        return self

    @property
    def t0_k(self) -> float:
        return self.t0_c + 273.15

    @property
    def p0_pa(self) -> float:
        return self.p0_bar * 1e5


class VehicleBodyConfig(_Section):
    mass_kg: PositiveFloat
    gravity_m_per_s2: PositiveFloat
    air_density_kg_per_m3: PositiveFloat
    wheel_radius_m: PositiveFloat
    rolling_resistance_coeff: NonNegativeFloat
    drag_coeff: NonNegativeFloat
    frontal_area_m2: PositiveFloat
    gearbox_efficiency: float = Field(gt=0.0, le=1.0)
    top_speed_kmh: PositiveFloat


class MotorConfig(_Section):
    count: PositiveInt
    rated_power_w: PositiveFloat
    max_torque_nm: PositiveFloat
    max_speed_rpm: PositiveFloat
    copper_loss_w_per_nm2: NonNegativeFloat
    iron_loss_w_per_rad_s_1p5: NonNegativeFloat
    friction_loss_w_per_rad2_s2: NonNegativeFloat
    thermal_capacity_j_per_k: PositiveFloat
    heat_transfer_coeff_w_per_k: PositiveFloat


class BatteryConfig(_Section):
    n_series: PositiveInt
    n_parallel: PositiveInt
    cell_capacity_ah: PositiveFloat
    cell_thermal_capacity_j_per_k: PositiveFloat
    cell_heat_transfer_coeff_w_per_k: PositiveFloat
    soc_min: float = Field(ge=0.0, le=1.0)
    soc_max: float = Field(ge=0.0, le=1.0)
    soc_initial: float = Field(ge=0.0, le=1.0)
    soc_final_tolerance: float = Field(gt=0.0, lt=0.1)
    max_discharge_c_rate: PositiveFloat
    max_charge_c_rate: PositiveFloat
    electrical_temperature_c: float = Field(ge=-30.0, le=60.0)
    ocv_model: Literal["chen2020"]
    stoich_neg_soc0: float = Field(ge=0.0, le=1.0)
    stoich_neg_soc100: float = Field(ge=0.0, le=1.0)
    stoich_pos_soc0: float = Field(ge=0.0, le=1.0)
    stoich_pos_soc100: float = Field(ge=0.0, le=1.0)
    entropic_coeff_v_per_k: float = Field(ge=-0.01, le=0.01)
    r0_soc: tuple[float, ...]
    r0_cell_ohm: tuple[PositiveFloat, ...]

    @model_validator(mode="after")
    def _window(self) -> BatteryConfig:
        if not self.soc_min < self.soc_initial < self.soc_max:
            raise ValueError(
                f"SOC window must satisfy soc_min < soc_initial < soc_max, got "
                f"{self.soc_min} < {self.soc_initial} < {self.soc_max}"
            )
        _strictly_increasing("r0_soc", self.r0_soc)
        if len(self.r0_soc) != len(self.r0_cell_ohm):
            raise ValueError("r0_soc and r0_cell_ohm must have the same length")
        if self.r0_soc[0] > self.soc_min or self.r0_soc[-1] < self.soc_max:
            raise ValueError("r0_soc must cover the SOC window [soc_min, soc_max]")
        return self

    @property
    def capacity_c(self) -> float:
        """Pack charge capacity Q_batt = N_P * Q_cell, in coulombs."""
        return self.n_parallel * self.cell_capacity_ah * 3600.0

    @property
    def n_cells(self) -> int:
        return self.n_series * self.n_parallel


class GeneratorConfig(_Section):
    rated_power_w: PositiveFloat
    nominal_frequency_hz: PositiveFloat
    nominal_line_voltage_v: PositiveFloat
    poles: PositiveInt
    r1_ohm: PositiveFloat
    r2_ohm: PositiveFloat
    rc_ohm: PositiveFloat
    x1_ohm: PositiveFloat
    x2_ohm: PositiveFloat
    xm_ohm: PositiveFloat
    copper_temp_coeff_per_k: NonNegativeFloat
    friction_coeff_nms: NonNegativeFloat
    thermal_capacity_j_per_k: PositiveFloat
    heat_transfer_coeff_w_per_k: PositiveFloat
    t_max_c: float
    # readings of the paper (docs/modelling.md §11)
    friction_law: Literal["viscous", "text"]
    reactances: Literal["scaled", "constant"]
    destruction_terms: Literal["with_iron", "eq11"]

    @model_validator(mode="after")
    def _poles(self) -> GeneratorConfig:
        if self.poles % 2:
            raise ValueError(f"poles must be even, got {self.poles}")
        return self


class EngineConfig(_Section):
    rated_power_w: PositiveFloat
    n_cylinders: PositiveInt
    bore_m: PositiveFloat
    stroke_m: PositiveFloat
    conrod_m: PositiveFloat
    compression_ratio: float = Field(gt=1.0)
    speed_min_rpm: PositiveFloat
    speed_max_rpm: PositiveFloat
    full_load_speed_rpm: tuple[PositiveFloat, ...]
    full_load_torque_nm: tuple[PositiveFloat, ...]
    willans_speed_rpm: tuple[PositiveFloat, ...]
    willans_efficiency: tuple[float, ...]
    fmep_c1_kpa: float
    fmep_c2_kpa_s: float
    fmep_c3_kpa_s2_per_m2: float
    lhv_j_per_kg: PositiveFloat
    fuel_carbon_atoms: PositiveInt
    fuel_hydrogen_atoms: PositiveInt
    volumetric_efficiency: float = Field(gt=0.0, le=1.2)
    boost_pressure_ratio_max: float = Field(ge=1.0)
    boost_load_exponent: float = Field(gt=0.0, le=5.0)
    intake_temp_full_load_k: PositiveFloat
    constant_volume_fraction: float = Field(ge=0.0, le=1.0)
    polytropic_compression: float = Field(gt=1.0, lt=1.67)
    polytropic_expansion: float = Field(gt=1.0, lt=1.67)
    wall_temp_k: PositiveFloat
    woschni_combustion_coeff_m_per_s_k: NonNegativeFloat
    woschni_scale: PositiveFloat
    # optional readings (docs/modelling.md §6.11): absent, the Seiliger trace of §6.8
    cycle_model: Literal["seiliger", "first_law"] | None = None
    burn_duration_deg: float | None = Field(default=None, gt=0.0, lt=180.0)
    # optional reading (docs/modelling.md §6.12): absent, the Willans line down to no load
    light_load_fuel: Literal["vecto_6_9l", "vecto_12_7l"] | None = None
    light_load_fade: float | None = Field(default=None, gt=0.0, lt=1.0)

    @property
    def first_law(self) -> bool:
        """Whether the in-cylinder model is the first-law cycle (else the Seiliger trace)."""
        return self.cycle_model == "first_law"

    @model_validator(mode="after")
    def _tables(self) -> EngineConfig:
        if self.cycle_model == "seiliger":
            # the trace named is the trace left out: one engine, one digest
            object.__setattr__(self, "cycle_model", None)
        if self.first_law and self.burn_duration_deg is None:
            raise ValueError("cycle_model first_law needs burn_duration_deg")
        if not self.first_law and self.burn_duration_deg is not None:
            raise ValueError(
                "burn_duration_deg is read only by cycle_model first_law; the Seiliger "
                "trace has none (set it to null)"
            )
        if self.speed_max_rpm <= self.speed_min_rpm:
            raise ValueError("speed_max_rpm must exceed speed_min_rpm")
        self._light_load()
        _strictly_increasing("full_load_speed_rpm", self.full_load_speed_rpm)
        _strictly_increasing("willans_speed_rpm", self.willans_speed_rpm)
        if len(self.full_load_speed_rpm) != len(self.full_load_torque_nm):
            raise ValueError("full_load_speed_rpm and full_load_torque_nm differ in length")
        if len(self.willans_speed_rpm) != len(self.willans_efficiency):
            raise ValueError("willans_speed_rpm and willans_efficiency differ in length")
        if any(not 0.0 < e < 1.0 for e in self.willans_efficiency):
            raise ValueError("willans_efficiency values must lie in (0, 1)")
        lo, hi = self.full_load_speed_rpm[0], self.full_load_speed_rpm[-1]
        if lo > self.speed_min_rpm or hi < self.speed_max_rpm:
            raise ValueError("full_load_speed_rpm must cover [speed_min_rpm, speed_max_rpm]")
        return self

    def _light_load(self) -> None:
        from exms_gym.components.published_no_load import BY_KEY

        if (self.light_load_fuel is None) != (self.light_load_fade is None):
            raise ValueError("light_load_fuel and light_load_fade go together: set both or neither")
        if self.light_load_fuel is None:
            return
        rpm = BY_KEY[self.light_load_fuel].speed_rpm
        lo, hi = rpm[0], rpm[-1]
        if lo > self.speed_min_rpm or hi < self.speed_max_rpm:
            raise ValueError(
                f"light_load_fuel {self.light_load_fuel} is published at {lo:g}-{hi:g} rpm, "
                f"which does not cover the engine's {self.speed_min_rpm:g}-"
                f"{self.speed_max_rpm:g} rpm"
            )

    @property
    def displacement_m3(self) -> float:
        import math

        return self.n_cylinders * math.pi / 4.0 * self.bore_m**2 * self.stroke_m


class GensetConfig(_Section):
    n_node_temperatures: int = Field(ge=2, le=200)
    p_gen_step_w: PositiveFloat
    speed_step_rpm: PositiveFloat
    p_gen_min_w: NonNegativeFloat
    poly_degree_fuel: int = Field(ge=1, le=20)
    poly_degree_exergy_destruction: int = Field(ge=1, le=20)
    poly_degree_heat_exergy: int = Field(ge=1, le=20)
    paper_rmse_pct_fuel: NonNegativeFloat
    paper_rmse_pct_exergy_destruction: NonNegativeFloat
    paper_rmse_pct_heat_exergy: NonNegativeFloat
    # a reading of the paper (docs/modelling.md §11)
    positive_x_others: Literal["allowed", "infeasible"]


class VehicleConfig(_Section):
    """The whole vehicle: one section per component, all values validated and frozen."""

    reference: ReferenceConfig
    vehicle: VehicleBodyConfig
    motor: MotorConfig
    battery: BatteryConfig
    generator: GeneratorConfig
    engine: EngineConfig
    genset: GensetConfig

    @model_validator(mode="after")
    def _cross(self) -> VehicleConfig:
        if self.generator.t_max_c <= self.reference.t0_c:
            raise ValueError(
                f"generator.t_max_c ({self.generator.t_max_c}) must exceed "
                f"reference.t0_c ({self.reference.t0_c})"
            )
        return self

    def digest(self) -> str:
        """A stable hash of every value, used to key caches of derived data (an optional
        reading left out, None, is not a value: a config without it keeps its digest)."""
        return digest_of(self.model_dump(mode="json", exclude_none=True))


def check_leaf(node: dict[str, Any], path: str, file: Path | str) -> None:
    """Refuse a leaf (a mapping with a ``value``) that is not exactly ``{value, source}``,
    naming the file, the key path and what is extra or missing."""
    if set(node) != {"value", "source"}:
        extra = sorted(set(node) - {"value", "source"})
        missing = sorted({"value", "source"} - set(node))
        raise ConfigError(
            f"{file}: {path}: a leaf must be {{value, source}}"
            + (f"; unknown keys {extra}" if extra else "")
            + (f"; missing {missing}" if missing else "")
        )


def _split_leaves(node: Any, path: str, sources: dict[str, str], file: Path) -> Any:
    """Replace every ``{value, source}`` leaf by its value, collecting the sources."""
    if isinstance(node, dict) and set(node) == {"value", "source"}:
        sources[path] = str(node["source"])
        value = node["value"]
        return tuple(value) if isinstance(value, list) else value
    if isinstance(node, dict) and "value" in node:
        check_leaf(node, path, file)
    if isinstance(node, dict):
        return {
            str(k): _split_leaves(v, f"{path}.{k}" if path else str(k), sources, file)
            for k, v in node.items()
        }
    raise ConfigError(f"{file}: {path}: expected a section or a {{value, source}} leaf")


_SHOWN_ERRORS = 4


def _format_errors(file: Path, err: ValidationError) -> str:
    """One line: the file, then each error's key path and what is wrong with it."""
    parts = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "(top level)"
        if e["type"] == "extra_forbidden":
            parts.append(f"{loc}: unknown key")
        elif e["type"] == "missing":
            parts.append(f"{loc}: missing key")
        elif e["type"] == "value_error":  # a check across keys: its message names them
            parts.append(f"{loc}: {e['msg'].removeprefix('Value error, ')}")
        else:
            parts.append(f"{loc}: {e['msg']} (got {e.get('input')!r})")
    more = len(parts) - _SHOWN_ERRORS
    shown = "; ".join(parts[:_SHOWN_ERRORS]) + (f"; and {more} more" if more > 0 else "")
    return f"{file}: invalid vehicle configuration: {shown}"


def parse_vehicle_config(
    data: dict[str, Any], file: Path | str = "<dict>"
) -> tuple[VehicleConfig, dict[str, str]]:
    """Validate a vehicle tree of ``{value, source}`` leaves; return config and sources."""
    file = Path(file)
    if not isinstance(data, dict):
        raise ConfigError(f"{file}: the top level must be a mapping of sections")
    sources: dict[str, str] = {}
    values = _split_leaves(data, "", sources, file)
    try:
        cfg = VehicleConfig.model_validate(values)
    except ValidationError as err:
        raise ConfigError(_format_errors(file, err)) from None
    return cfg, sources


# keyed by the file's content, so that an edited file is read again
_CACHE: dict[bytes, tuple[VehicleConfig, dict[str, str]]] = {}


def load_vehicle_config_with_sources(
    path: Path | str | None = None,
) -> tuple[VehicleConfig, dict[str, str]]:
    """Load a vehicle file (default: the M-ATV) with its ``{key path: source}`` mapping."""
    file = Path(path) if path is not None else DEFAULT_VEHICLE
    file = file.resolve()
    if not file.is_file():
        raise ConfigError(f"{file}: no such vehicle configuration file")
    raw = file.read_bytes()
    key = bytes(file) + b"\x00" + raw
    if key not in _CACHE:
        _CACHE[key] = parse_vehicle_config(read_yaml(raw, file, ConfigError), file)
    return _CACHE[key]


class _Loader(yaml.SafeLoader):
    """YAML's safe loader that also reads ``1e6`` and ``43.0e6`` as numbers (YAML 1.2),
    where YAML 1.1 asks for a dot and a signed exponent (``1.0e+6``)."""

    yaml_implicit_resolvers = {
        k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def read_yaml(raw: bytes, file: Path | str, error: type[ValueError] = ConfigError) -> Any:
    """The YAML document in ``raw`` (UTF-8 text); ``error`` names the file and, for a
    syntax error, the line and column. Numbers in scientific notation are numbers
    (``1e6``, ``43.0e6``), whatever the sign of their exponent."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise error(f"{file}: not UTF-8 text (byte 0x{raw[err.start]:02x} at offset "
                    f"{err.start})") from None  # fmt: skip
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 (a safe loader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        what = getattr(err, "problem", None) or type(err).__name__
        raise error(f"{file}: not valid YAML{where}: {what}") from None


def load_vehicle_config(path: Path | str | None = None) -> VehicleConfig:
    """Load and validate a vehicle file (default: ``configs/vehicle/m_atv.yaml``)."""
    return load_vehicle_config_with_sources(path)[0]


def with_overrides(
    cfg: VehicleConfig, overrides: Mapping[str, Any], file: Path | str | None = None
) -> VehicleConfig:
    """A copy of ``cfg`` with the values at dotted key paths replaced, validated anew.

    >>> cfg = with_overrides(load_vehicle_config(), {"generator.heat_transfer_coeff_w_per_k": 40})
    >>> cfg.generator.heat_transfer_coeff_w_per_k
    40.0

    A list stands for a tuple (a table's values, as YAML writes them). ``file`` names where
    the overrides come from (an overlay file) in the messages.

    Raises:
        ConfigError: a key path that names no value of the configuration, or a value the
            configuration refuses (the message names the key path, and ``file``).
    """
    where = "override " if file is None else f"{file}: "
    data = cfg.model_dump()
    for path, value in overrides.items():
        parts = str(path).split(".")
        node: Any = data
        for i, part in enumerate(parts):
            if not isinstance(node, dict) or part not in node:
                at = ".".join(parts[: i + 1])
                raise ConfigError(f"{where}{path}: unknown key path ({at} is not a key)")
            if i < len(parts) - 1:
                node = node[part]
        if isinstance(node[parts[-1]], dict):
            raise ConfigError(f"{where}{path}: names a section, not a value")
        node[parts[-1]] = tuple(value) if isinstance(value, list) else value
    try:
        return VehicleConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_format_errors(Path(file or "overrides"), err)) from None
