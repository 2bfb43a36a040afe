"""The stabilizer's lift-off gate (reactive_stepping/wholebody/liftoff.py)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from reactive_stepping.wholebody.liftoff import LiftoffGate

DT = 0.005  # [s]
WEIGHT = 900.0  # [N]
HOLD_MAX = 0.05  # [s]
RELEASE = 0.02  # [s]
LEFT, RIGHT = 0, 1


def _pose(x: float, y: float, z: float) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([x, y, z]))


def _swing(k: int) -> pin.SE3:
    """The left foot's reference k ticks after lift-off: up 2 mm and forward 4 mm a tick."""
    return _pose(0.004 * k, 0.085, 0.002 * k)


def _run(right_force: list[float], hold_max: float = HOLD_MAX) -> tuple[list, list]:
    """Double support, then the reference lifts the left foot; the right foot's measured
    force per tick after the lift is ``right_force``. Returns the left targets and the
    contact flags of every tick after the lift."""
    gate = LiftoffGate(hold_max, 0.5, RELEASE)
    ground = _pose(0.0, 0.085, 0.0)
    right = _pose(0.0, -0.085, 0.0)
    for k in range(3):  # double support: both in contact, loaded equally
        feet = [ground.copy(), right.copy()]
        assert gate.apply(k * DT, (True, True), feet, np.array([450.0, 450.0]), WEIGHT) == [
            True,
            True,
        ]
    targets, contacts = [], []
    for k, fz in enumerate(right_force):
        t = (3 + k) * DT
        feet = [_swing(k), right.copy()]
        contacts.append(gate.apply(t, (False, True), feet, np.array([WEIGHT - fz, fz]), WEIGHT))
        targets.append(feet[LEFT].translation.copy())
    return targets, contacts


def test_a_loaded_stance_foot_lets_the_foot_lift_on_time() -> None:
    targets, contacts = _run([800.0] * 10)
    assert all(c == [False, True] for c in contacts)
    for k, p in enumerate(targets):
        np.testing.assert_allclose(p, _swing(k).translation, atol=1e-12)


def test_a_late_landing_holds_the_foot_then_blends_it_onto_its_swing() -> None:
    loaded_at = 4  # ticks after the lift: the right foot carries the weight from then on
    targets, contacts = _run([100.0] * loaded_at + [800.0] * 12)
    ground = np.array([0.0, 0.085, 0.0])
    for k in range(loaded_at):  # held on the ground, a contact for the stabilizer
        assert contacts[k] == [True, True]
        np.testing.assert_allclose(targets[k], ground, atol=1e-12)
    blend_ticks = round(RELEASE / DT)
    for k in range(loaded_at, len(targets)):
        assert contacts[k] == [False, True]
        w = max(0.0, 1.0 - (k - loaded_at) * DT / RELEASE)
        expected = _swing(k).translation + w * (ground - _swing(loaded_at).translation)
        np.testing.assert_allclose(targets[k], expected, atol=1e-12)
    # Continuous: no tick moves the target more than the swing plus the blend's share.
    steps = np.linalg.norm(np.diff(np.array(targets), axis=0), axis=1)
    offset = np.linalg.norm(ground - _swing(loaded_at).translation)
    assert (
        steps.max()
        <= np.linalg.norm(_swing(1).translation - _swing(0).translation)
        + (offset / blend_ticks)
        + 1e-12
    )
    np.testing.assert_allclose(targets[-1], _swing(len(targets) - 1).translation, atol=1e-12)


@pytest.mark.parametrize("hold_max", [HOLD_MAX, 0.0])
def test_the_hold_ends_at_its_limit_and_zero_turns_it_off(hold_max: float) -> None:
    targets, contacts = _run([0.0] * 20, hold_max)  # the right foot never loads
    held = [k for k, c in enumerate(contacts) if c[LEFT]]
    assert held == list(range(round(hold_max / DT)))
    for k in held:
        np.testing.assert_allclose(targets[k], [0.0, 0.085, 0.0], atol=1e-12)
    assert all(not c[LEFT] for c in contacts[len(held) :])
