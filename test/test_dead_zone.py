"""The dead zone of eq. (38) (docs/equations.md#eq-38), branch by branch, and its sign (eq. 37)."""

from __future__ import annotations

import numpy as np
import pytest

from reactive_stepping.reference import compensation_from_trunk_error

THRESHOLD = 0.03  # [m]


@pytest.mark.parametrize(
    "error, expected",
    [
        (0.0, 0.0),  # inside: nothing moves
        (0.029, 0.0),
        (-0.03, 0.0),  # on the edge: still nothing
        (0.05, -0.02),  # desired ahead of measured by 5 cm: restart 2 cm behind the command
        (-0.05, 0.02),  # measured ahead by 5 cm: restart 2 cm ahead
        (1.0, -0.97),
    ],
)
def test_dead_zone_subtracts_the_threshold_with_the_sign_of_measured_minus_desired(
    error: float, expected: float
) -> None:
    """x_cmp = -(e - thr) for e > thr, -(e + thr) for e < -thr, 0 otherwise (eq. 38)."""
    got = compensation_from_trunk_error(np.array([error]), THRESHOLD)
    assert got[0] == pytest.approx(expected, abs=1e-15)


def test_dead_zone_is_continuous_and_odd_with_unit_slope_outside() -> None:
    """Sampled densely: continuous at +-thr, odd, slope -1 beyond the threshold, 0 inside."""
    e = np.linspace(-0.2, 0.2, 40_001)  # [m], step 1e-5 m
    x = compensation_from_trunk_error(e, THRESHOLD)
    assert np.max(np.abs(np.diff(x))) <= np.max(np.diff(e)) * (1 + 1e-9)  # 1-Lipschitz
    np.testing.assert_allclose(x, -x[::-1], atol=1e-15)  # odd
    outside = np.abs(e) > THRESHOLD + 1e-4
    slope = np.gradient(x, e)
    np.testing.assert_allclose(slope[outside], -1.0, atol=1e-9)
    assert np.all(x[np.abs(e) <= THRESHOLD] == 0.0)


def test_restart_state_lies_between_command_and_measurement() -> None:
    """x(T1) = x_cmd + x_cmp (eq. 37) moves toward the measured state by |e| - thr, never past
    it, componentwise on a 3-vector."""
    x_cmd = np.array([0.10, -0.20, 0.85])  # [m]
    x_meas = np.array([0.16, -0.21, 0.85])  # [m]
    e = x_cmd - x_meas  # desired - measured
    x_restart = x_cmd + compensation_from_trunk_error(e, THRESHOLD)
    np.testing.assert_allclose(x_restart, [0.13, -0.20, 0.85], atol=1e-15)
    assert np.all(np.abs(x_restart - x_meas) <= np.abs(e) + 1e-15)
