import copy

import pytest
import yaml
from pydantic import ValidationError

from exms_gym.config import DEFAULT_VEHICLE, ConfigError, load_vehicle_config, parse_vehicle_config


@pytest.fixture()
def raw():
    return yaml.safe_load(DEFAULT_VEHICLE.read_text())


def test_default_loads_frozen_with_a_source_for_every_value(raw):
    from exms_gym.config import load_vehicle_config_with_sources

    cfg, sources = load_vehicle_config_with_sources()
    assert cfg.vehicle.mass_kg == 13430.0
    assert cfg.battery.n_series == 124 and cfg.battery.n_parallel == 5
    n_leaves = sum(len(section) for section in raw.values())
    assert len(sources) == n_leaves and all(sources.values())
    with pytest.raises(ValidationError):
        cfg.vehicle.mass_kg = 1.0  # frozen
    assert cfg.digest() == load_vehicle_config().digest()


def _refused(data, *fragments):
    with pytest.raises(ConfigError) as info:
        parse_vehicle_config(data, "bad.yaml")
    msg = str(info.value)
    assert "bad.yaml" in msg
    for f in fragments:
        assert f in msg, msg
    return msg


def test_unknown_key_is_refused_with_its_path(raw):
    raw["battery"]["soc_maxx"] = {"value": 0.8, "source": "typo"}
    _refused(raw, "battery.soc_maxx", "unknown key")


def test_missing_key_is_refused_with_its_path(raw):
    del raw["generator"]["r1_ohm"]
    _refused(raw, "generator.r1_ohm", "missing")


def test_wrong_type_is_refused(raw):
    raw["engine"]["n_cylinders"]["value"] = "six"
    _refused(raw, "engine.n_cylinders")


@pytest.mark.parametrize(
    ("section", "key", "value", "fragment"),
    [
        ("vehicle", "mass_kg", -13430.0, "vehicle.mass_kg"),
        ("battery", "soc_max", 1.2, "battery.soc_max"),
        ("battery", "soc_min", -0.1, "battery.soc_min"),
        ("battery", "soc_min", 0.7, "SOC window"),
        ("generator", "t_max_c", 20.0, "generator.t_max_c"),
        ("generator", "poles", 5, "poles must be even"),
    ],
)
def test_physically_impossible_values_are_refused(raw, section, key, value, fragment):
    bad = copy.deepcopy(raw)
    bad[section][key]["value"] = value
    _refused(bad, fragment)


def test_leaf_without_source_is_refused(raw):
    raw["vehicle"]["mass_kg"] = {"value": 13430.0}
    _refused(raw, "vehicle.mass_kg", "source")


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ConfigError, match="no such"):
        load_vehicle_config(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("vehicle: [unclosed")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_vehicle_config(bad)
