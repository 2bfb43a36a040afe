"""Foot force difference control (reactive_stepping/wholebody/force_difference.py)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from reactive_stepping.wholebody.force_difference import (
    ForceDifferenceControl,
    double_support_share,
)

DT = 0.005  # [s]
GAIN = 1e-4  # [m/(N s)]
T_Z = 0.1  # [s]
WEIGHT = 900.0  # [N]


def _sole(x: float, y: float) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([x, y, 0.0]))


def test_share_is_the_zmp_position_along_the_feet_clamped() -> None:
    left, right = _sole(0.2, 0.085), _sole(0.0, -0.085)
    assert double_support_share(0.2, 0.085, left, right) == pytest.approx(1.0)
    assert double_support_share(0.0, -0.085, left, right) == pytest.approx(0.0)
    assert double_support_share(0.1, 0.0, left, right) == pytest.approx(0.5)
    # off the segment: projected on it, then clamped to [0, 1]
    assert double_support_share(0.15, 0.0, left, right) == pytest.approx(0.5 + 0.05 * 0.2 / 0.0689)
    assert double_support_share(1.0, 1.0, left, right) == 1.0
    assert double_support_share(-1.0, -1.0, left, right) == 0.0
    assert double_support_share(0.3, 0.0, _sole(0.0, 0.0), _sole(0.0, 0.0)) == 0.5


def test_an_overloaded_foot_is_raised_at_the_gain_rate() -> None:
    """Left carries 700 N where the ZMP asks for an even split: Δz grows by dt A_z 500 N."""
    fdc = ForceDifferenceControl(GAIN, T_Z, 0.02)
    dz = fdc.update(DT, 0.5, (700.0, 200.0), True)
    assert dz == pytest.approx(DT * GAIN * 500.0)  # > 0: left raised (by dz / 2)
    dz = fdc.update(DT, 0.5, (200.0, 700.0), True)  # now the right foot is overloaded
    assert dz == pytest.approx(DT * GAIN * 500.0 * (1.0 - DT / T_Z) - DT * GAIN * 500.0)
    fdc.reset()
    # the reference supports on the right foot only (share 0): a loaded left foot rises
    assert fdc.update(DT, 0.0, (300.0, 600.0), True) == pytest.approx(DT * GAIN * 2 * 300.0)


def test_without_both_contacts_the_difference_returns_to_zero() -> None:
    fdc = ForceDifferenceControl(GAIN, T_Z, 0.02)
    for _ in range(20):
        fdc.update(DT, 0.5, (900.0, 0.0), True)
    dz0 = fdc.height_difference
    assert dz0 > 0.0
    n = 40
    for _ in range(n):
        fdc.update(DT, 0.5, (900.0, 0.0), False)  # one foot in the air
    assert fdc.height_difference == pytest.approx(dz0 * (1.0 - DT / T_Z) ** n, rel=1e-12)
    off = ForceDifferenceControl(0.0, T_Z, 0.02)
    assert off.update(DT, 0.5, (900.0, 0.0), True) == 0.0


def test_the_height_difference_is_bounded() -> None:
    fdc = ForceDifferenceControl(1e-2, T_Z, 0.005)
    for _ in range(50):
        fdc.update(DT, 0.0, (900.0, 0.0), True)
    assert fdc.height_difference == 0.005


@pytest.mark.parametrize("stiffness", [2e5, 1e6])  # [N/m] of f_L - f_R per m of Δz
def test_closed_loop_on_a_stiff_contact_reaches_the_predicted_split(stiffness: float) -> None:
    """Two stiff contacts: f_L − f_R = b − k Δz (b the split the kinematics impose, k the
    contact stiffness). The control is a first-order system; its fixed point leaves the
    force error (b − d) / (1 + A_z k T_z), and the error decays with the discrete
    eigenvalue 1 − dt (A_z k + 1/T_z): closed forms against the simulated loop."""
    share = 0.9  # the ZMP asks the left foot to carry 90 % of the weight
    desired = (2.0 * share - 1.0) * WEIGHT
    b = -0.4 * WEIGHT  # the legs' kinematics put 70 % on the right foot
    fdc = ForceDifferenceControl(GAIN, T_Z, 1.0)
    errors = []
    for _ in range(200):
        diff = b - stiffness * fdc.height_difference
        f_l, f_r = 0.5 * (WEIGHT + diff), 0.5 * (WEIGHT - diff)
        errors.append(diff - desired)
        fdc.update(DT, share, (f_l, f_r), True)
    residual = (b - desired) / (1.0 + GAIN * stiffness * T_Z)
    assert errors[-1] == pytest.approx(residual, rel=1e-6)
    rate = 1.0 - DT * (GAIN * stiffness + 1.0 / T_Z)
    for k in (1, 5, 10):
        predicted = residual + (errors[0] - residual) * rate**k
        assert errors[k] == pytest.approx(predicted, rel=1e-9, abs=1e-9)
    assert abs(rate) < 1.0 and abs(errors[-1]) < abs(errors[0])
    assert math.isfinite(fdc.height_difference)
