"""Vehicle profiles: the shipped vehicle configurations, and overlays over a base.

A *profile* is a vehicle configuration shipped in ``configs/vehicle/``: ``m_atv`` (the
default, the physical reading of the paper) and ``m_atv-paper`` (the paper's literal
reading of the points it leaves open, docs/modelling.md §11). A vehicle file is either a
whole configuration (as ``m_atv.yaml``) or an *overlay*: a file that names its ``base``
(a profile name, or a vehicle file relative to the overlay's folder) and overrides some
of its values by key path, each a ``{value, source}`` leaf, nested or dotted:

.. code-block:: yaml

    base: m_atv
    generator.friction_law: {value: text, source: "Paper App. A: P_fric = c_fric*omega"}
    engine:
      wall_temp_k: {value: 522.0, source: "Calibrated: ..."}

An overlay is validated as its base is (the same pydantic model); the source of each
overridden key replaces the base's. An unknown key path, a leaf without its source, a
base that does not exist and a cycle of bases are refused with a
:class:`~exms_gym.config.ConfigError` naming the file and the key path.

:func:`load_vehicle` resolves what a user names — a profile, a file, a :class:`Vehicle`
already loaded, or nothing (the default) — and applies programmatic overrides by key
path (what a sensitivity sweep changes). A string is a profile when it is one of
:data:`PROFILES`, else the path of a vehicle file.

>>> v = load_vehicle("m_atv-paper")
>>> v.name, v.cfg.generator.friction_law, v.digest != load_vehicle().digest
('m_atv-paper', 'text', True)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from exms_gym.config import (
    ConfigError,
    VehicleConfig,
    check_leaf,
    config_path,
    load_vehicle_config_with_sources,
    parse_vehicle_config,
    read_yaml,
    with_overrides,
)

__all__ = [
    "DEFAULT_PROFILE",
    "OVERRIDE_SOURCE",
    "PROFILES",
    "Vehicle",
    "config_of",
    "load_vehicle",
    "profile_path",
]

#: the shipped profiles, in ``configs/vehicle/<name>.yaml``
PROFILES: tuple[str, ...] = ("m_atv", "m_atv-paper", "m_atv-seiliger")
#: the profile of every run that names none
DEFAULT_PROFILE = "m_atv"

_SUFFIXES = (".yaml", ".yml")
#: the source recorded for a key set by :func:`load_vehicle`'s ``overrides``
OVERRIDE_SOURCE = "override (load_vehicle)"


@dataclass(frozen=True)
class Vehicle:
    """A loaded vehicle: its name, file, validated configuration and sources.

    Attributes:
        name: the profile's name, or the file's stem for a user file.
        path: the vehicle file (a whole configuration or an overlay).
        cfg: the validated configuration, overlays and overrides applied.
        sources: ``{key path: source}`` of every value.
        overrides: the programmatic overrides applied after the file, as
            ``(key path, value)`` pairs in the order given.
    """

    name: str
    path: Path
    cfg: VehicleConfig
    sources: dict[str, str]
    overrides: tuple[tuple[str, Any], ...] = ()

    @property
    def digest(self) -> str:
        """The configuration's digest (:meth:`VehicleConfig.digest`), the key of caches."""
        return self.cfg.digest()

    def record(self) -> dict[str, str]:
        """What a result records of its vehicle: ``{"vehicle": name, "vehicle_digest": ...}``."""
        return {"vehicle": self.name, "vehicle_digest": self.digest}


def profile_path(name: str) -> Path:
    """The file of a shipped profile.

    Raises:
        ConfigError: ``name`` is not one of :data:`PROFILES` (the message lists them).
    """
    if name not in PROFILES:
        raise ConfigError(
            f"unknown vehicle profile {name!r}; expected one of {', '.join(PROFILES)} "
            "or a vehicle YAML file"
        )
    return config_path("vehicle", f"{name}.yaml")


def _is_file_spec(text: str) -> bool:
    """Whether a string that is no profile name is meant as a path."""
    return Path(text).suffix in _SUFFIXES or "/" in text or "\\" in text or Path(text).exists()


def _flat_leaves(node: Any, path: str, file: Path, out: dict[str, Any]) -> None:
    """The ``{value, source}`` leaves of an overlay by dotted key path, checked."""
    if isinstance(node, dict) and "value" in node:
        check_leaf(node, path, file)
        if not isinstance(node["source"], str) or not node["source"].strip():
            raise ConfigError(f"{file}: {path}: a leaf's source must be non-empty text")
        if path in out:
            raise ConfigError(f"{file}: {path}: given twice")
        out[path] = node
        return
    if isinstance(node, dict) and node:
        for k, v in node.items():
            _flat_leaves(v, f"{path}.{k}" if path else str(k), file, out)
        return
    raise ConfigError(f"{file}: {path}: expected a section or a {{value, source}} leaf")


def _base_file(base: Any, file: Path) -> Path:
    if not isinstance(base, str) or not base.strip():
        raise ConfigError(f"{file}: base: expected a profile name ({', '.join(PROFILES)}) or "
                          f"a vehicle file, got {base!r}")  # fmt: skip
    if base in PROFILES:
        return profile_path(base).resolve()
    path = (file.parent / base).resolve()
    if not path.is_file():
        raise ConfigError(f"{file}: base: no such vehicle profile or file {base!r} (profiles: "
                          f"{', '.join(PROFILES)}; a file is taken relative to the overlay)")  # fmt: skip
    return path


def _left_out(cfg: VehicleConfig, path: str) -> bool:
    """Whether ``path`` names an optional reading that ``cfg`` leaves out (``None``, e.g.
    ``engine.cycle_model``): an overlay may set it though its base has no leaf there."""
    node: Any = cfg.model_dump()
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return node is None


def _read_file(file: Path, chain: tuple[Path, ...]) -> tuple[VehicleConfig, dict[str, str]]:
    """A vehicle file, a whole configuration or an overlay over its bases."""
    if not file.is_file():
        raise ConfigError(f"{file}: no such vehicle configuration file")
    raw = file.read_bytes()
    data = read_yaml(raw, file, ConfigError)
    if not (isinstance(data, dict) and "base" in data):
        if not chain:  # cached by content
            return load_vehicle_config_with_sources(file)
        return parse_vehicle_config(data, file)
    base = _base_file(data["base"], file)
    if base in (*chain, file):
        cycle = " -> ".join(p.name for p in (*chain, file, base))
        raise ConfigError(f"{file}: base: a cycle of bases ({cycle})")
    cfg, sources = _read_file(base, (*chain, file))
    leaves: dict[str, Any] = {}
    rest = {k: v for k, v in data.items() if k != "base"}
    if rest:
        _flat_leaves(rest, "", file, leaves)
    for path in leaves:  # a section or a key the base does not have (but may leave out)
        if path not in sources and not _left_out(cfg, path):
            inside = [k for k in sources if k.startswith(path + ".")]
            what = "names a section, not a value" if inside else "unknown key path"
            raise ConfigError(f"{file}: {path}: {what}")
    cfg = with_overrides(cfg, {k: leaf["value"] for k, leaf in leaves.items()}, file=file)
    return cfg, {**sources, **{k: leaf["source"] for k, leaf in leaves.items()}}


def config_of(spec: Any, name: str = "vehicle") -> VehicleConfig | None:
    """The configuration ``spec`` names: a :class:`VehicleConfig` as it is, a
    :class:`Vehicle`'s, a profile's or a vehicle file's (:func:`load_vehicle`); ``None``
    for ``None``. ``name``: the argument it came in, for the message.

    Raises:
        ValueError: ``spec`` is none of those (a :class:`ConfigError` names the file and
            the key of a bad one).
    """
    if spec is None or isinstance(spec, VehicleConfig):
        return spec
    if not isinstance(spec, Vehicle | str | Path):
        raise ValueError(f"{name} must be a profile name, a vehicle YAML file, a Vehicle or a "
                         f"VehicleConfig, got {spec!r}")  # fmt: skip
    return load_vehicle(spec).cfg


def load_vehicle(
    spec: str | Path | Vehicle | None = None, overrides: Mapping[str, Any] | None = None
) -> Vehicle:
    """The vehicle ``spec`` names, with ``overrides`` applied.

    Args:
        spec: a profile name (:data:`PROFILES`), the path of a vehicle file (a whole
            configuration or an overlay), a :class:`Vehicle`, or ``None`` for
            :data:`DEFAULT_PROFILE`.
        overrides: ``{key path: value}`` (``"generator.friction_law": "text"``), applied
            after the file and validated as it is; their sources read
            :data:`OVERRIDE_SOURCE`. On a :class:`Vehicle` they come after its own.

    Raises:
        ConfigError: an unknown profile (the message lists the shipped ones), a missing or
            invalid file, or an override with an unknown key path or a refused value
            (the message names the file and the key path).
    """
    if isinstance(spec, Vehicle):
        vehicle = spec
    else:
        if spec is None:
            spec = DEFAULT_PROFILE
        if isinstance(spec, str) and spec in PROFILES:
            name, path = spec, profile_path(spec)
        elif isinstance(spec, str) and not _is_file_spec(spec):
            profile_path(spec)  # raises: an unknown profile
            raise AssertionError("unreachable")  # pragma: no cover
        elif isinstance(spec, str | Path):
            path = Path(spec)
            name = path.stem
        else:
            raise ConfigError(f"a vehicle is a profile name, a vehicle file or a Vehicle, "
                              f"got {spec!r}")  # fmt: skip
        cfg, sources = _read_file(path.resolve(), ())
        vehicle = Vehicle(name=name, path=path, cfg=cfg, sources=dict(sources))
    if not overrides:
        return vehicle
    items = tuple((str(k), v) for k, v in overrides.items())
    cfg = with_overrides(vehicle.cfg, dict(items))
    sources = {**vehicle.sources, **{k: OVERRIDE_SOURCE for k, _ in items}}
    return Vehicle(name=vehicle.name, path=vehicle.path, cfg=cfg, sources=sources,
                   overrides=vehicle.overrides + items)  # fmt: skip
