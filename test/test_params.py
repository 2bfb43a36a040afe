"""Typed configuration: validation, YAML loading, errors that name the key."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pytest

from reactive_stepping.errors import ConfigError
from reactive_stepping.params import (
    config_from_mapping,
    flatten_config,
    load_config,
    param,
    param_specs,
    replace_config,
)


@dataclass(frozen=True)
class _Inner:
    gain: float = param(2.0, unit="1/s", description="a gain", low=0.0, high=10.0)
    offset: tuple[float, float, float] = param((0.0, 0.01, 0.0), unit="m", description="offset")


@dataclass(frozen=True)
class _Outer:
    rate: float = param(200.0, unit="Hz", description="rate", low=1.0, high=2000.0)
    steps: int = param(3, description="steps", low=1, high=10)
    mode: str = param("a", description="mode", choices=("a", "b"))
    enabled: bool = param(True, description="flag")
    inner: _Inner = field(default_factory=_Inner)

    def check(self) -> None:
        if self.steps > 5 and self.rate > 1000.0:
            raise ConfigError("steps", self.steps, "too many steps at this rate")


def test_defaults_and_flatten() -> None:
    cfg = config_from_mapping(_Outer, {})
    flat = flatten_config(cfg)
    assert flat["inner.gain"] == 2.0 and flat["steps"] == 3
    names = [s.name for s in param_specs(_Outer)]
    assert names == ["rate", "steps", "mode", "enabled", "inner.gain", "inner.offset"]


def test_nested_and_dotted_keys_and_int_to_float() -> None:
    a = config_from_mapping(_Outer, {"inner": {"gain": 3}})
    b = config_from_mapping(_Outer, {"inner.gain": 3.0})
    assert a == b and isinstance(a.inner.gain, float)


@pytest.mark.parametrize(
    ("mapping", "key", "fragment"),
    [
        ({"rate": 0.5}, "rate", ">= 1.0"),
        ({"rate": float("nan")}, "rate", "finite"),
        ({"steps": 2.5}, "steps", "integer"),
        ({"mode": "c"}, "mode", "one of"),
        ({"enabled": 1}, "enabled", "true or false"),
        ({"inner": {"gain": 11.0}}, "inner.gain", "<= 10.0"),
        ({"inner": {"offset": [1.0, 2.0]}}, "inner.offset", "3 numbers"),
        ({"inner": {"bogus": 1.0}}, "inner.bogus", "unknown parameter"),
        ({"steps": 6, "rate": 1500.0}, "steps", "too many"),
    ],
)
def test_bad_values_name_the_key(mapping: dict, key: str, fragment: str) -> None:
    with pytest.raises(ConfigError) as info:
        config_from_mapping(_Outer, mapping)
    assert info.value.key == key
    assert fragment in str(info.value)
    assert key in str(info.value)


def test_replace_keeps_other_values() -> None:
    cfg = config_from_mapping(_Outer, {"rate": 100.0})
    new = replace_config(cfg, {"inner.gain": 4.0})
    assert new.rate == 100.0 and new.inner.gain == 4.0
    with pytest.raises(ConfigError):
        replace_config(cfg, {"inner.gain": -1.0})


def test_load_yaml_sections(tmp_path: Path) -> None:
    f = tmp_path / "p.yaml"
    f.write_text("node:\n  ros__parameters:\n    use_sim_time: true\n    inner:\n      gain: 5.0\n")
    cfg = load_config(_Outer, f, "node")
    assert cfg.inner.gain == 5.0


def test_malformed_yaml_names_file_and_line(tmp_path: Path) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text("node:\n  ros__parameters:\n    rate: [1, 2\n")
    with pytest.raises(ConfigError) as info:
        load_config(_Outer, f, "node")
    assert "bad.yaml" in str(info.value) and "line" in str(info.value)


def test_missing_section_names_the_node(tmp_path: Path) -> None:
    f = tmp_path / "p.yaml"
    f.write_text("other:\n  ros__parameters: {}\n")
    with pytest.raises(ConfigError) as info:
        load_config(_Outer, f, "node")
    assert info.value.key == "node"


def test_wrong_type_in_yaml_names_the_key(tmp_path: Path) -> None:
    f = tmp_path / "p.yaml"
    f.write_text("node:\n  ros__parameters:\n    inner:\n      gain: fast\n")
    with pytest.raises(ConfigError) as info:
        load_config(_Outer, f, "node")
    assert info.value.key == "inner.gain"


def test_replace_keeps_nested_non_default_values() -> None:
    cfg = config_from_mapping(_Outer, {"inner": {"gain": 7.0}})
    new = replace_config(cfg, {"rate": 300.0})
    assert new.inner.gain == 7.0 and new.rate == 300.0


def test_exponent_without_dot_is_a_number(tmp_path: Path) -> None:
    f = tmp_path / "p.yaml"
    f.write_text("node:\n  ros__parameters:\n    inner:\n      gain: 1e-06\n")
    assert load_config(_Outer, f, "node").inner.gain == 1e-6
