"""Typed configuration: dataclasses with physical defaults, ranges and units.

Every configuration of the package is a (frozen) dataclass whose fields are
declared with :func:`param`. The same metadata serves three purposes:

* validation (:func:`validate_config`): types, finiteness, ranges, choices,
  raising :class:`~reactive_stepping.errors.ConfigError` that names the key;
* loading from the ROS 2 parameter YAML layout
  (``node_name: ros__parameters: {...}``) by :func:`load_node_params` and
  :func:`config_from_mapping`;
* declaring ROS parameters with descriptors (``reactive_stepping.ros.parameters``).

Nested dataclasses are flattened with dots: ``footstep.q1``.

Example::

    @dataclass(frozen=True)
    class SwingConfig:
        height: float = param(0.05, unit="m", description="apex height", low=0.0, high=0.3)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any, TypeVar, get_args, get_origin, get_type_hints

import yaml

from reactive_stepping.errors import ConfigError

T = TypeVar("T")


@dataclass(frozen=True)
class ParamSpec:
    """What is known of one configuration field."""

    name: str  # dotted name
    default: Any
    kind: type  # float, int, bool, str, or tuple (of floats)
    unit: str
    description: str
    low: float | None
    high: float | None
    choices: tuple[str, ...] | None
    dynamic: bool  # may change while a node runs


def param(
    default: Any,
    *,
    unit: str = "",
    description: str,
    low: float | None = None,
    high: float | None = None,
    choices: tuple[str, ...] | None = None,
    dynamic: bool = True,
) -> Any:
    """Declare a configuration field with its unit, range and description.

    Args:
        default: Physical default value (tuples for vectors).
        unit: SI unit, e.g. ``"m"``, ``"s"``, ``"rad/s"``; ``""`` if dimensionless.
        description: One line that says what the value does.
        low: Inclusive lower bound, or None.
        high: Inclusive upper bound, or None.
        choices: Allowed strings, for enumerations.
        dynamic: Whether a running node accepts changes to it.
    """
    meta = {
        "unit": unit,
        "description": description,
        "low": low,
        "high": high,
        "choices": choices,
        "dynamic": dynamic,
    }
    if isinstance(default, (list, dict)):
        raise TypeError("use tuples for vector defaults so configs stay immutable")
    return field(default=default, metadata=meta)


def _field_kind(hint: Any) -> type:
    origin = get_origin(hint)
    if origin is tuple:
        return tuple
    if hint in (float, int, bool, str):
        return hint  # type: ignore[no-any-return]
    if isinstance(hint, type) and is_dataclass(hint):
        return hint
    args = [a for a in get_args(hint) if a is not type(None)]
    if len(args) == 1:
        return _field_kind(args[0])
    raise TypeError(f"unsupported config field type {hint!r}")


def param_specs(cls_or_obj: Any, prefix: str = "") -> list[ParamSpec]:
    """Flattened specs of all leaf fields of a config dataclass (type or instance)."""
    cls = cls_or_obj if isinstance(cls_or_obj, type) else type(cls_or_obj)
    hints = get_type_hints(cls)
    out: list[ParamSpec] = []
    for f in fields(cls):
        kind = _field_kind(hints[f.name])
        name = f"{prefix}{f.name}"
        if is_dataclass(kind):
            # Recurse into the instance's value (or the field's default) so a nested
            # config keeps its own values, not its class defaults.
            if not isinstance(cls_or_obj, type):
                nested: Any = getattr(cls_or_obj, f.name)
            elif f.default_factory is not dataclasses.MISSING:
                nested = f.default_factory()
            elif f.default is not dataclasses.MISSING:
                nested = f.default
            else:
                nested = kind
            out.extend(param_specs(nested, prefix=f"{name}."))
            continue
        default = f.default
        if default is dataclasses.MISSING and f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        if not isinstance(cls_or_obj, type):
            default = getattr(cls_or_obj, f.name)
        meta = f.metadata
        out.append(
            ParamSpec(
                name=name,
                default=default,
                kind=kind,
                unit=meta.get("unit", ""),
                description=meta.get("description", ""),
                low=meta.get("low"),
                high=meta.get("high"),
                choices=meta.get("choices"),
                dynamic=meta.get("dynamic", True),
            )
        )
    return out


def _coerce(spec: ParamSpec, value: Any) -> Any:
    """Convert a loaded value to the field's type, or raise ConfigError."""
    key = spec.name
    kind = spec.kind
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(key, value, "expected true or false")
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(key, value, "expected a string")
        if spec.choices is not None and value not in spec.choices:
            raise ConfigError(key, value, f"must be one of {list(spec.choices)}", spec.choices)
        return value
    if kind in (float, int):
        if kind is float and isinstance(value, str):
            # YAML 1.1 reads "1e-06" (no dot) as a string; ROS reads it as a double.
            try:
                value = float(value)
            except ValueError:
                raise ConfigError(key, value, f"expected a number{_unit(spec)}") from None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(key, value, f"expected a number{_unit(spec)}")
        if kind is int and not float(value).is_integer():
            raise ConfigError(key, value, "expected an integer")
        v = float(value) if kind is float else int(value)
        _check_range(spec, v)
        return v
    if kind is tuple:
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            raise ConfigError(key, value, "expected a list of numbers")
        items = list(value)
        for item in items:
            if isinstance(item, bool) or not isinstance(item, (int, float)):
                raise ConfigError(key, value, "expected a list of numbers")
        if isinstance(spec.default, tuple) and len(items) != len(spec.default):
            raise ConfigError(key, value, f"expected {len(spec.default)} numbers")
        vals = tuple(float(i) for i in items)
        for v in vals:
            _check_range(spec, v)
        return vals
    raise ConfigError(key, value, f"unsupported type {kind!r}")


def _unit(spec: ParamSpec) -> str:
    return f" [{spec.unit}]" if spec.unit else ""


def _check_range(spec: ParamSpec, v: float) -> None:
    if not math.isfinite(v):
        raise ConfigError(spec.name, v, "must be finite")
    if spec.low is not None and v < spec.low:
        raise ConfigError(spec.name, v, f"must be >= {spec.low}{_unit(spec)}", spec.low)
    if spec.high is not None and v > spec.high:
        raise ConfigError(spec.name, v, f"must be <= {spec.high}{_unit(spec)}", spec.high)


def flatten_mapping(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flatten nested dicts into dotted keys (``{"a": {"b": 1}} -> {"a.b": 1}``)."""
    out: dict[str, Any] = {}
    for k, v in mapping.items():
        if not isinstance(k, str):
            raise ConfigError(f"{prefix}{k}", v, "parameter names must be strings")
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten_mapping(v, prefix=f"{name}."))
        else:
            out[name] = v
    return out


def flatten_config(cfg: Any) -> dict[str, Any]:
    """Dotted name -> value of every leaf field of a config instance."""
    return {s.name: s.default for s in param_specs(cfg)}


def _build(cls: type[T], values: Mapping[str, Any], prefix: str = "") -> T:
    hints = get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for f in fields(cls):  # type: ignore[arg-type]
        kind = _field_kind(hints[f.name])
        name = f"{prefix}{f.name}"
        if is_dataclass(kind):
            kwargs[f.name] = _build(kind, values, prefix=f"{name}.")  # type: ignore[arg-type]
        elif name in values:
            kwargs[f.name] = values[name]
    return cls(**kwargs)


def config_from_mapping(cls: type[T], mapping: Mapping[str, Any], *, base: T | None = None) -> T:
    """Build and validate a config from a (nested or dotted) mapping.

    Keys absent from ``mapping`` keep the value of ``base`` (or the default).
    Unknown keys and bad values raise :class:`ConfigError` naming the key.
    """
    flat = flatten_mapping(mapping)
    specs = {s.name: s for s in param_specs(base if base is not None else cls)}
    values = {name: s.default for name, s in specs.items()}
    for key, raw in flat.items():
        if key not in specs:
            known = ", ".join(sorted(specs))
            raise ConfigError(key, raw, f"unknown parameter (known: {known})")
        values[key] = _coerce(specs[key], raw)
    cfg = _build(cls, values)
    validate_config(cfg)
    return cfg


def replace_config(cfg: T, updates: Mapping[str, Any]) -> T:
    """A copy of ``cfg`` with dotted-key ``updates`` applied and validated."""
    return config_from_mapping(type(cfg), updates, base=cfg)


def validate_config(cfg: Any) -> None:
    """Check every leaf against its spec, then the dataclasses' own ``check()``."""
    for spec in param_specs(cfg):
        _coerce(spec, spec.default)
    _run_checks(cfg)


def _run_checks(cfg: Any) -> None:
    for f in fields(cfg):
        v = getattr(cfg, f.name)
        if is_dataclass(v):
            _run_checks(v)
    check = getattr(cfg, "check", None)
    if callable(check):
        check()


def read_yaml(path: str | Path) -> Any:
    """The parsed YAML document of a file.

    Malformed YAML raises :class:`ConfigError` naming the file and the line; an
    unreadable file, naming the file.
    """
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "unknown position"
        raise ConfigError(str(path), where, f"malformed YAML: {exc}") from exc
    except OSError as exc:
        raise ConfigError(str(path), None, f"cannot read: {exc}") from exc


def load_node_params(path: str | Path, node_name: str) -> dict[str, Any]:
    """Read ``node_name: ros__parameters:`` from a ROS 2 parameter YAML file.

    Also accepts the wildcard section ``/**``. Returns dotted keys. A file that
    is not valid YAML, or lacks the section, raises :class:`ConfigError` that
    names the file and the key.
    """
    path = Path(path)
    doc = read_yaml(path)
    if not isinstance(doc, Mapping):
        raise ConfigError(str(path), type(doc).__name__, "expected a mapping of node names")
    merged: dict[str, Any] = {}
    found = False
    for section in ("/**", node_name, f"/{node_name}"):
        node = doc.get(section)
        if node is None:
            continue
        if not isinstance(node, Mapping) or "ros__parameters" not in node:
            raise ConfigError(f"{section}.ros__parameters", node, "missing ros__parameters")
        params = node["ros__parameters"]
        if params is None:
            params = {}
        if not isinstance(params, Mapping):
            raise ConfigError(f"{section}.ros__parameters", params, "expected a mapping")
        merged.update(flatten_mapping(params))
        found = True
    if not found:
        raise ConfigError(node_name, None, f"no '{node_name}: ros__parameters:' section in {path}")
    return merged


def load_config(
    cls: type[T], path: str | Path, node_name: str, *, ignore: tuple[str, ...] = ()
) -> T:
    """Load a config dataclass from a node's section of a parameter YAML file.

    ``ignore`` lists keys that belong to the node but not to this dataclass
    (e.g. ``use_sim_time``).
    """
    raw = load_node_params(path, node_name)
    for key in ("use_sim_time", *ignore):
        raw.pop(key, None)
    return config_from_mapping(cls, raw)
