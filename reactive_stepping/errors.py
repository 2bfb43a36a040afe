"""The package's exception hierarchy.

Every error carries its context (the offending key, value and bound) so a
message names what was wrong, e.g. ``ConfigError: planner.step_length = -0.2
[m]: must be >= 0.0``.
"""

from __future__ import annotations

from typing import Any


class ReactiveSteppingError(Exception):
    """Base class of all errors raised by reactive_stepping."""

    def __init__(self, message: str, **context: Any) -> None:
        super().__init__(message)
        self.context: dict[str, Any] = context


class ConfigError(ReactiveSteppingError, ValueError):
    """A configuration value or file is invalid.

    Args:
        key: Dotted parameter name, e.g. ``"footstep.q1"``.
        value: The refused value.
        reason: Why it was refused.
        bound: The violated bound, when there is one.
    """

    def __init__(self, key: str, value: Any, reason: str, bound: Any = None) -> None:
        super().__init__(f"{key} = {value!r}: {reason}", key=key, value=value, bound=bound)
        self.key = key
        self.value = value
        self.bound = bound
        self.reason = reason


class InvalidInputError(ReactiveSteppingError, ValueError):
    """A runtime input (state, duration, message) is invalid.

    Args:
        name: What the input is, e.g. ``"duration"`` or ``"com_state"``.
        value: The refused value.
        reason: Why it was refused.
    """

    def __init__(self, name: str, value: Any, reason: str) -> None:
        super().__init__(f"{name} = {value!r}: {reason}", name=name, value=value)
        self.name = name
        self.value = value
        self.reason = reason


class SolverError(ReactiveSteppingError, RuntimeError):
    """A numerical solver failed (QP infeasible, singular system, ...)."""


class ModelError(ReactiveSteppingError, RuntimeError):
    """A robot or simulation model could not be built or is inconsistent."""
