"""Swing-foot 4-1-4 trajectories (Section IV, eqs. 39–42): conditions, continuity, Fig. 6."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reactive_stepping.errors import ConfigError, InvalidInputError
from reactive_stepping.params import config_from_mapping
from reactive_stepping.planning.swing import (
    AxisState,
    Profile414,
    SwingConfig,
    SwingTrajectory,
    cruise_velocity,
    horizontal_window,
    reachable_interval,
    solve_profile_414,
)

SWING_DURATION = 0.7  # [s] single support of config/planner.yaml
TOL = 1e-12


def _poly(coeffs: tuple[float, ...], s: float) -> tuple[float, float, float]:
    """Position, velocity, acceleration of sum c_i s^i (independent of Profile414.evaluate)."""
    x = sum(c * s**i for i, c in enumerate(coeffs))
    v = sum(i * c * s ** (i - 1) for i, c in enumerate(coeffs) if i >= 1)
    a = sum(i * (i - 1) * c * s ** (i - 2) for i, c in enumerate(coeffs) if i >= 2)
    return x, v, a


def _one_sided(p: Profile414) -> dict[str, tuple[float, float, float]]:
    """Each period's polynomial evaluated at its own ends (eqs. 39, 40, 41)."""
    return {
        "T1": _poly(p.accel, 0.0),
        "T2-": _poly(p.accel, p.t2 - p.t1),
        "T2+": _poly(p.cruise, 0.0),
        "T3-": _poly(p.cruise, p.t3 - p.t2),
        "T3+": _poly(p.decel, p.t3 - p.t4),
        "T4": _poly(p.decel, 0.0),
    }


def _random_state(rng: np.random.Generator) -> AxisState:
    return AxisState(*rng.uniform([-1.0, -1.0, -5.0], [1.0, 1.0, 5.0]))


def test_profile_meets_boundary_and_continuity_conditions() -> None:
    """Initial/terminal states, C0/C1 at T2/T3 and zero acceleration there, to 1e-12."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        init, term = _random_state(rng), _random_state(rng)
        t1 = rng.uniform(-1.0, 1.0)
        duration = rng.uniform(0.2, 1.5)
        fa, fd = rng.uniform(0.1, 0.5, size=2)
        p = solve_profile_414(t1, t1 + duration, init, term, fa, fd)
        ends = _one_sided(p)
        np.testing.assert_allclose(
            ends["T1"], (init.position, init.velocity, init.acceleration), rtol=0, atol=TOL
        )
        np.testing.assert_allclose(
            ends["T4"], (term.position, term.velocity, term.acceleration), rtol=0, atol=TOL
        )
        # relative to the size of the terms that cancel at the knots (|a| ~ |dv| / period)
        acc_scale = max(1.0, max(abs(p.evaluate(t)[2]) for t in np.linspace(p.t1, p.t4, 101)))
        for knot in ("T2", "T3"):
            left, right = ends[f"{knot}-"], ends[f"{knot}+"]
            assert abs(left[0] - right[0]) <= TOL  # position continuity
            assert abs(left[1] - right[1]) <= TOL  # velocity continuity
            assert max(abs(left[2]), abs(right[2])) <= TOL * acc_scale  # zero acc.: C2
        assert p.t2 - p.t1 == pytest.approx(fa * duration, abs=TOL)
        assert p.t4 - p.t3 == pytest.approx(fd * duration, abs=TOL)


def test_closed_form_equals_linear_system_of_the_paper_conditions() -> None:
    """The closed form equals a direct solve of the 6 conditions for 6 unknowns."""
    rng = np.random.default_rng(1)
    for _ in range(50):
        init, term = _random_state(rng), _random_state(rng)
        duration = rng.uniform(0.2, 1.5)
        fa, fd = rng.uniform(0.1, 0.5, size=2)
        p = solve_profile_414(0.0, duration, init, term, fa, fd)
        ta, td = fa * duration, fd * duration
        tc = duration - ta - td
        u = -td
        # unknowns: a13 a14 a20 a21 a33 a34
        x0, v0, a0 = init.position, init.velocity, init.acceleration
        xf, vf, af = term.position, term.velocity, term.acceleration
        M = np.array(
            [
                [ta**3, ta**4, -1.0, 0.0, 0.0, 0.0],  # x1(T2) = x2(T2)
                [3 * ta**2, 4 * ta**3, 0.0, -1.0, 0.0, 0.0],  # x1'(T2) = x2'(T2)
                [6 * ta, 12 * ta**2, 0.0, 0.0, 0.0, 0.0],  # x1''(T2) = 0
                [0.0, 0.0, -1.0, -tc, u**3, u**4],  # x3(T3) = x2(T3)
                [0.0, 0.0, 0.0, -1.0, 3 * u**2, 4 * u**3],  # x3'(T3) = x2'(T3)
                [0.0, 0.0, 0.0, 0.0, 6 * u, 12 * u**2],  # x3''(T3) = 0
            ]
        )
        rhs = np.array(
            [
                -(x0 + v0 * ta + a0 * ta**2 / 2),
                -(v0 + a0 * ta),
                -a0,
                -(xf + vf * u + af * u**2 / 2),
                -(vf + af * u),
                -af,
            ]
        )
        sol = np.linalg.solve(M, rhs)
        mine = [p.accel[3], p.accel[4], p.cruise[0], p.cruise[1], p.decel[3], p.decel[4]]
        np.testing.assert_allclose(mine, sol, rtol=1e-9, atol=1e-9)


def test_eq42_vmax_equals_measured_peak_velocity() -> None:
    """Rest to rest, equal periods: v_max = (x(T4) - x(T1)) / (T4 - T2) (eq. 42)."""
    for fraction in (0.1, 0.25, 0.4):
        x_start, x_end, duration = 0.5, 1.0, 0.63  # [m], [m], [s]
        p = solve_profile_414(
            0.0, duration, AxisState(x_start), AxisState(x_end), fraction, fraction
        )
        t2 = fraction * duration
        v_eq42 = (x_end - x_start) / (duration - t2)
        t = np.linspace(0.0, duration, 20001)
        measured = max(abs(p.evaluate(ti)[1]) for ti in t)
        assert measured == pytest.approx(v_eq42, rel=1e-12)
        assert p.peak_speed() == pytest.approx(v_eq42, rel=1e-12)
        v_c = cruise_velocity(AxisState(x_start), AxisState(x_end), duration, fraction, fraction)
        assert v_c == pytest.approx(v_eq42, rel=1e-12)
    # peak_speed is exact also when the profile overshoots (non-rest start)
    p = solve_profile_414(0.0, 0.4, AxisState(0.0, 1.5, 30.0), AxisState(0.1), 0.3, 0.2)
    t = np.linspace(0.0, 0.4, 200001)
    measured = max(abs(p.evaluate(ti)[1]) for ti in t)
    assert measured > max(1.5, abs(p.cruise_velocity))  # overshoot beyond both ends
    assert p.peak_speed() == pytest.approx(measured, rel=1e-8)


def _plan_fig6(cfg: SwingConfig | None = None) -> SwingTrajectory:
    """Fig. 6: the swing foot goes from ~0.5 m to ~1.0 m (step length 0.25 m, stance at 0.75 m)."""
    return SwingTrajectory.plan(
        start_position=(0.5, 0.1, 0.0),
        start_yaw=0.0,
        target_position=(1.0, 0.1, 0.0),
        target_yaw=0.0,
        t_start=0.0,
        duration=SWING_DURATION,
        config=cfg,
    )


def test_swing_boundaries_apex_and_c2_at_all_knots() -> None:
    cfg = SwingConfig()
    traj = SwingTrajectory.plan((0.1, -0.2, 0.0), 0.1, (0.4, -0.1, 0.03), -0.2, 1.0, 0.7, cfg)
    for t, pos, yaw in ((1.0, (0.1, -0.2, 0.0), 0.1), (1.7, (0.4, -0.1, 0.03), -0.2)):
        s = traj.evaluate(t)
        np.testing.assert_allclose(s.position, pos, atol=TOL)
        np.testing.assert_allclose(s.velocity, 0.0, atol=TOL)
        np.testing.assert_allclose(s.acceleration, 0.0, atol=TOL)
        assert abs(s.yaw - yaw) <= TOL and abs(s.yaw_rate) <= TOL and abs(s.yaw_acc) <= TOL
    apex = traj.evaluate(traj.t_apex)
    assert apex.position[2] == pytest.approx(0.03 + cfg.apex_height, abs=TOL)
    assert abs(apex.velocity[2]) <= TOL and abs(apex.acceleration[2]) <= TOL
    # no motion outside the swing; horizontal motion inside the margins only
    assert np.allclose(traj.evaluate(0.5).position, (0.1, -0.2, 0.0))
    assert np.allclose(traj.evaluate(9.0).position, (0.4, -0.1, 0.03))
    assert traj.evaluate(1.0 + 0.7 * cfg.liftoff_margin - 1e-4).position[0] == pytest.approx(0.1)
    # C2 across every knot of every profile: one-sided limits agree
    eps = 1e-7  # [s]
    profiles = [*traj.horizontal, traj.z_up, traj.z_down]
    knots = sorted({k for p in profiles for k in (p.t1, p.t2, p.t3, p.t4)})
    for k in knots:
        before, after = traj.evaluate(k - eps), traj.evaluate(k + eps)
        assert np.max(np.abs(after.position - before.position)) < 1e-6
        assert np.max(np.abs(after.velocity - before.velocity)) < 1e-4
        assert np.max(np.abs(after.acceleration - before.acceleration)) < 1e-3  # jerk * 2 eps
        assert abs(after.yaw_acc - before.yaw_acc) < 1e-3


def test_yaw_turns_the_short_way() -> None:
    traj = SwingTrajectory.plan((0, 0, 0), 3.0, (0.2, 0, 0), -3.0, 0.0, 0.7)
    assert traj.target_yaw == pytest.approx(-3.0 + 2 * math.pi)
    yaws = [traj.evaluate(t).yaw for t in np.linspace(0, 0.7, 50)]
    assert max(yaws) - min(yaws) == pytest.approx(2 * math.pi - 6.0)


def _check_continuous_across(old: SwingTrajectory, new: SwingTrajectory, t_mod: float) -> None:
    a, b = old.evaluate(t_mod), new.evaluate(t_mod)
    for name in ("position", "velocity", "acceleration"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=TOL)
    assert abs(a.yaw - b.yaw) <= TOL and abs(a.yaw_rate - b.yaw_rate) <= TOL
    assert abs(a.yaw_acc - b.yaw_acc) <= TOL


def _executed(pieces: list[tuple[float, SwingTrajectory]], t: np.ndarray) -> np.ndarray:
    """x position, velocity, acceleration of the trajectory as executed: each piece from its t0."""
    out = np.empty((t.size, 3))
    for i, ti in enumerate(t):
        traj = [tr for t0, tr in pieces if t0 <= ti][-1]
        s = traj.evaluate(float(ti))
        out[i] = s.position[0], s.velocity[0], s.acceleration[0]
    return out


@pytest.mark.parametrize("fractions_of_swing", [(0.34,), (0.48,), (0.34, 0.48)])
def test_fig6_immediate_modification_is_c2_and_lands_exactly(
    fractions_of_swing: tuple[float, ...],
) -> None:
    """Step length 0.25 m -> -0.2 m at 34 % / 48 % of single support (Fig. 6)."""
    stance_x = 0.75  # [m]
    lengths = [-0.2, 0.1]  # [m] new step lengths, in order
    traj = _plan_fig6()
    pieces = [(0.0, traj)]
    for frac, length in zip(fractions_of_swing, lengths, strict=False):
        t_mod = frac * SWING_DURATION
        new = traj.retarget(t_mod, (stance_x + length, 0.1, 0.0))
        assert new is not traj and new.modifications == traj.modifications + 1
        _check_continuous_across(traj, new, t_mod)
        pieces.append((t_mod, new))
        traj = new
    target_x = traj.target_position[0]
    assert target_x == pytest.approx(stance_x + lengths[len(fractions_of_swing) - 1], abs=TOL)
    h4 = traj.horizontal[0].t4
    for t_land in (h4, traj.t_end):
        s = traj.evaluate(t_land)
        assert abs(s.position[0] - target_x) <= TOL
        assert abs(s.velocity[0]) <= TOL and abs(s.acceleration[0]) <= TOL
    landed = traj.evaluate(traj.t_end)
    np.testing.assert_allclose(landed.velocity, 0.0, atol=TOL)
    np.testing.assert_allclose(landed.acceleration, 0.0, atol=TOL)
    # as executed, sampled at 0.1 ms: increments bounded by the derivative (no jump at all)
    dt = 1e-4  # [s]
    t = np.arange(0.0, SWING_DURATION + dt / 2, dt)
    xva = _executed(pieces, t)
    assert np.all(np.isfinite(xva))
    v_peak = np.max(np.abs(xva[:, 1]))
    a_peak = np.max(np.abs(xva[:, 2]))
    assert np.max(np.abs(np.diff(xva[:, 0]))) <= v_peak * dt * 1.001
    assert np.max(np.abs(np.diff(xva[:, 1]))) <= a_peak * dt * 1.001
    jerk = np.abs(np.diff(xva[:, 2])) / dt
    assert np.max(jerk) < 1e4  # [m/s^3] bounded: acceleration never jumps
    # the executed velocity is the derivative of the executed position (trapezoid rule)
    x_int = xva[0, 0] + np.concatenate(([0.0], np.cumsum((xva[1:, 1] + xva[:-1, 1]) * dt / 2)))
    assert np.max(np.abs(x_int - xva[:, 0])) < 1e-6


def test_retarget_every_tick_stays_continuous_and_lands() -> None:
    """The planner re-plans every control tick: a drifting target is followed smoothly."""
    traj = _plan_fig6()
    dt = 5e-3  # [s] 200 Hz control
    prev = traj.evaluate(0.0)
    t = 0.0
    while t < SWING_DURATION:
        target = (1.0 - 0.6 * min(t / 0.4, 1.0), 0.1 + 0.05 * math.sin(8 * t), 0.01 * t)
        new = traj.retarget(t, target, 0.2 * t)
        _check_continuous_across(traj, new, t)
        traj = new
        s = traj.evaluate(t)
        assert np.all(np.isfinite(s.position)) and np.all(np.isfinite(s.acceleration))
        assert np.max(np.abs(s.position - prev.position)) < 0.05  # no jump per tick
        prev = s
        t += dt
    end = traj.evaluate(traj.t_end)
    np.testing.assert_allclose(end.position, traj.target_position, atol=TOL)
    np.testing.assert_allclose(end.velocity, 0.0, atol=TOL)
    assert traj.target_position[0] == pytest.approx(0.4, abs=1e-9)


def test_retarget_same_target_is_a_no_op_and_before_liftoff_keeps_timing() -> None:
    traj = _plan_fig6()
    assert traj.retarget(0.3, traj.target_position) is traj
    early = traj.retarget(-0.1, (0.8, 0.2, 0.02))
    reference = SwingTrajectory.plan((0.5, 0.1, 0.0), 0.0, (0.8, 0.2, 0.02), 0.0, 0.0, 0.7)
    for t in np.linspace(0.0, 0.7, 31):
        np.testing.assert_allclose(early.evaluate(t).position, reference.evaluate(t).position)


def test_z_retarget_is_continuous_in_both_halves() -> None:
    traj = _plan_fig6()
    for t_mod in (0.1, 0.5):
        new = traj.retarget(t_mod, (1.0, 0.1, 0.04))
        _check_continuous_across(traj, new, t_mod)
        end = new.evaluate(new.t_end)
        assert end.position[2] == pytest.approx(0.04, abs=TOL) and abs(end.velocity[2]) <= TOL
        if t_mod < traj.t_apex:
            assert new.evaluate(new.t_apex).position[2] == pytest.approx(0.04 + 0.05, abs=TOL)


@pytest.mark.parametrize("t_mod", [0.0, 0.02, 0.15, 0.3, 0.45, 0.55])
def test_retime_lands_earlier_at_rest_on_target_and_is_c2(t_mod: float) -> None:
    """Early landing (step timing after a push): continuous at t_mod, at rest on target."""
    cfg = SwingConfig(apex_time_fraction=0.8, touchdown_margin=0.0)  # the push scenarios'
    traj = _plan_fig6(cfg)
    t_land = t_mod + 0.1  # [s]
    new = traj.retime(t_mod, t_land)
    assert new is not traj and new.modifications == traj.modifications + 1
    assert new.t_end == pytest.approx(max(t_land, traj.earliest_landing(t_mod)), abs=TOL)
    assert new.t_end < traj.t_end
    _check_continuous_across(traj, new, t_mod)
    end = new.evaluate(new.t_end)
    np.testing.assert_allclose(end.position, traj.target_position, atol=TOL)
    np.testing.assert_allclose(end.velocity, 0.0, atol=TOL)
    np.testing.assert_allclose(end.acceleration, 0.0, atol=TOL)
    assert new.horizontal[0].t4 <= new.t_end + TOL
    # as executed (old trajectory up to t_mod, then the new one), sampled at 0.1 ms: no
    # jump in position or velocity, the foot never goes below the floor
    dt = 1e-4  # [s]
    t = np.arange(0.0, new.t_end + dt / 2, dt)
    xva = _executed([(0.0, traj), (t_mod, new)], t)
    assert np.all(np.isfinite(xva))
    assert np.max(np.abs(np.diff(xva[:, 0]))) <= np.max(np.abs(xva[:, 1])) * dt * 1.001
    assert np.max(np.abs(np.diff(xva[:, 1]))) <= np.max(np.abs(xva[:, 2])) * dt * 1.001
    z = np.array([(traj if ti < t_mod else new).evaluate(float(ti)).position[2] for ti in t])
    assert z.min() >= -TOL
    # a later time, or the swing already over, changes nothing
    assert traj.retime(t_mod, traj.t_end + 0.1) is traj
    assert traj.retime(traj.t_end, traj.t_end - 0.1) is traj


def test_retime_keeps_the_shortest_landing_it_can_execute() -> None:
    """A landing time too soon is raised: every axis keeps min_modification_time of motion."""
    traj = _plan_fig6()
    t_mod = 0.3  # [s]
    new = traj.retime(t_mod, t_mod)
    earliest = traj.earliest_landing(t_mod)
    assert new.t_end == pytest.approx(earliest, abs=TOL)
    _, h4 = horizontal_window(new.t_start, new.duration, new.config)
    assert h4 - t_mod >= new.config.min_modification_time - TOL
    end = new.evaluate(new.t_end)
    np.testing.assert_allclose(end.position, traj.target_position, atol=TOL)
    # a retimed swing can still be retargeted (the QP moves its landing)...
    later = traj.retime(t_mod, t_mod + 0.1)
    moved = later.retarget(t_mod + 0.005, (0.9, 0.15, 0.0))
    _check_continuous_across(later, moved, t_mod + 0.005)
    assert moved.evaluate(moved.t_end).position == pytest.approx((0.9, 0.15, 0.0), abs=TOL)
    # ...except at the earliest landing: no axis has more than min_modification_time left
    assert new.retarget(t_mod + 0.005, (0.9, 0.15, 0.0)).target_position[:2] == pytest.approx(
        traj.target_position[:2], abs=TOL
    )


def test_reachable_interval_is_exact_from_a_moving_state() -> None:
    """Retargeting to the bounds of the interval gives cruise speed exactly v_max."""
    cfg = SwingConfig()
    traj = _plan_fig6(cfg)
    v_max = 1.2  # [m/s]
    for t_now in (0.0, 0.05, 0.2, 0.3, 0.45, 0.55):
        lo, hi = traj.reachable_box(t_now, v_max)
        assert np.all(lo < hi)
        for axis in (0, 1):
            for bound, sign in ((lo, -1.0), (hi, 1.0)):
                target = list(traj.target_position)
                target[axis] = bound[axis]
                new = traj.retarget(t_now, target)
                assert new.horizontal[axis].cruise_velocity == pytest.approx(sign * v_max, rel=1e-9)
                assert traj.required_cruise_speed(t_now, target)[axis] == pytest.approx(v_max)
                target[axis] = bound[axis] + sign * 1e-3
                beyond = traj.retarget(t_now, target)
                assert abs(beyond.horizontal[axis].cruise_velocity) > v_max
    # pure function from a non-rest state, against cruise_velocity
    state = AxisState(0.3, 0.9, -4.0)
    lo_x, hi_x = reachable_interval(state, 0.25, 1.5, 0.25, 0.25)
    for xf, v in ((lo_x, -1.5), (hi_x, 1.5)):
        assert cruise_velocity(state, AxisState(xf), 0.25, 0.25, 0.25) == pytest.approx(v)
    # frozen in the last min_modification_time: the box is the current target
    t_frozen = traj.horizontal[0].t4 - 0.5 * cfg.min_modification_time
    lo, hi = traj.reachable_box(t_frozen)
    np.testing.assert_allclose(lo, traj.target_position[:2])
    np.testing.assert_allclose(hi, traj.target_position[:2])
    assert np.all(traj.required_cruise_speed(t_frozen, traj.target_position) == 0.0)
    assert np.all(np.isinf(traj.required_cruise_speed(t_frozen, (0.6, 0.2, 0.0))))
    # before lift-off: the nominal window from rest
    h1, h4 = horizontal_window(traj.t_start, traj.duration, cfg)
    lo, hi = traj.reachable_box(traj.t_start, v_max)
    t_eff = (h4 - h1) * (1.0 - (cfg.accel_fraction + cfg.decel_fraction) / 2.0)
    np.testing.assert_allclose(hi - lo, 2.0 * v_max * t_eff)
    np.testing.assert_allclose((hi + lo) / 2.0, traj.start_position[:2])
    yaw_lo, yaw_hi = traj.reachable_yaw(0.2)
    assert yaw_lo < 0.0 < yaw_hi


def test_remaining_time_to_zero_gives_no_nan_and_freezes_target() -> None:
    traj = _plan_fig6()
    h4 = traj.horizontal[0].t4
    for t_now in (h4 - 1e-3, h4 - 1e-9, h4, traj.t_end - 1e-12, traj.t_end, traj.t_end + 1.0):
        new = traj.retarget(t_now, (0.55, 0.3, 0.02), 0.5)
        for t in np.linspace(t_now - 0.01, traj.t_end + 0.01, 41):
            s = new.evaluate(t)
            assert all(np.all(np.isfinite(v)) for v in s)
        _check_continuous_across(traj, new, min(t_now, traj.t_end))
        assert new.target_position[0] == pytest.approx(1.0)  # too late to move: lands as planned
        lo, hi = new.reachable_box(t_now)
        assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
    assert reachable_interval(AxisState(0.2, 1.0, 3.0), 0.0, 2.0, 0.25, 0.25) == (0.2, 0.2)
    # just above the freeze limit: still finite
    t_now = h4 - 1.01 * SwingConfig().min_modification_time
    new = traj.retarget(t_now, (0.98, 0.1, 0.0))
    assert all(np.all(np.isfinite(v)) for v in new.evaluate(t_now + 0.01))


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"duration": 0.0}, "duration"),
        ({"duration": -0.2}, "duration"),
        ({"duration": float("nan")}, "duration"),
        ({"t_start": float("inf")}, "t_start"),
        ({"start_position": (0.0, float("nan"), 0.0)}, "start_position"),
        ({"target_position": (0.0, 0.0)}, "target_position"),
        ({"target_yaw": float("nan")}, "target_yaw"),
    ],
)
def test_bad_inputs_raise_naming_the_value(kwargs: dict[str, object], name: str) -> None:
    args: dict[str, object] = {
        "start_position": (0.0, 0.0, 0.0),
        "start_yaw": 0.0,
        "target_position": (0.2, 0.0, 0.0),
        "target_yaw": 0.0,
        "t_start": 0.0,
        "duration": 0.7,
    }
    args.update(kwargs)
    with pytest.raises(InvalidInputError) as err:
        SwingTrajectory.plan(**args)  # type: ignore[arg-type]
    assert err.value.name == name and name in str(err.value)


def test_bad_profile_inputs_and_config() -> None:
    with pytest.raises(InvalidInputError, match="duration"):
        solve_profile_414(1.0, 1.0, AxisState(0.0), AxisState(1.0), 0.25, 0.25)
    with pytest.raises(InvalidInputError, match=r"initial\.velocity"):
        solve_profile_414(0.0, 1.0, AxisState(0.0, float("nan")), AxisState(1.0), 0.25, 0.25)
    with pytest.raises(InvalidInputError, match="t_now"):
        _plan_fig6().retarget(float("nan"), (0.6, 0.1, 0.0))
    with pytest.raises(InvalidInputError, match="target_position"):
        _plan_fig6().retarget(0.2, (0.6, float("inf"), 0.0))
    with pytest.raises(ConfigError, match="apex_height"):
        config_from_mapping(SwingConfig, {"apex_height": -0.01})
    with pytest.raises(ConfigError, match="accel_fraction"):
        config_from_mapping(SwingConfig, {"accel_fraction": 0.7})
    cfg = config_from_mapping(SwingConfig, {"accel_fraction": 0.5, "decel_fraction": 0.5})
    p = solve_profile_414(0.0, 1.0, AxisState(0.0), AxisState(1.0), 0.5, 0.5)  # no cruise period
    assert cfg.accel_fraction == 0.5 and p.t2 == p.t3
    assert p.evaluate(0.5)[0] == pytest.approx(0.5)


@pytest.mark.parametrize("t_mod", [0.01, 0.03, 0.1, 0.17, 0.3])
def test_retime_while_rising_keeps_the_clearance(t_mod: float) -> None:
    """A swing shortened soon after lift-off (a push detected early in the swing, or the
    following support shortened by T10 just after it started) still rises to apex_height
    above the floor before it comes down, continuous at the change; with the old rule
    (stop where the rise could coast to) the foot stayed 1-15 mm high and dragged on the
    floor on Talos. A descent that could not be made within v_max lowers the apex to what
    it can: the down profile's cruise speed is then v_max."""
    cfg = SwingConfig(apex_time_fraction=0.8, touchdown_margin=0.0)  # the push scenarios'
    traj = _plan_fig6(cfg)
    for t_land in (0.25, t_mod + 0.1):
        new = traj.retime(t_mod, max(t_land, t_mod + 0.07))
        assert new is not traj
        _check_continuous_across(traj, new, t_mod)
        t = np.linspace(t_mod, new.t_end, 400)
        z = np.array([new.evaluate(float(ti)).position[2] for ti in t])
        assert z.min() >= -TOL
        down = new.z_down
        v_down = abs(down.cruise_velocity)
        assert v_down <= cfg.v_max + 1e-9
        if v_down < cfg.v_max - 1e-9:  # the descent did not bind: the full clearance
            assert z.max() == pytest.approx(cfg.apex_height, abs=1e-6)
        else:
            assert z.max() < cfg.apex_height
        assert z.max() >= traj.evaluate(t_mod).position[2] - TOL
