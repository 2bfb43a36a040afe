"""ReactiveStepper: pushes, dead zone, reach/no-crossing, on-demand stepping, terminal condition."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from reactive_stepping.cli.envelope import lipm_config, recovered, scenario, zmp_supported
from reactive_stepping.footstep.qp import FootstepQPConfig
from reactive_stepping.planning.compensation import CompensationConfig
from reactive_stepping.reference import Reference, TrunkError
from reactive_stepping.stepping.config import StepperConfig, WalkCommand
from reactive_stepping.stepping.stepper import ReactiveStepper
from reactive_stepping.types import Side, Support

DT = 5e-3  # [s] control tick
HALF_WIDTH = 0.085  # [m] half the nominal step width


def start(cfg: StepperConfig, walk: WalkCommand | None) -> ReactiveStepper:
    stepper = ReactiveStepper(cfg)
    stepper.reset(
        0.0,
        np.array([0.0, 0.0, cfg.gait.com_height]),
        left_foot=(np.array([0.0, HALF_WIDTH, 0.0]), 0.0),
        right_foot=(np.array([0.0, -HALF_WIDTH, 0.0]), 0.0),
        walk=walk,
    )
    return stepper


def push_error(dv: tuple[float, float], t: float) -> TrunkError:
    """Trunk error of a COG velocity change dv: desired - measured = -dv."""
    return TrunkError(np.zeros(3), -np.array([dv[0], dv[1], 0.0]), t)


def run(
    stepper: ReactiveStepper, t0: float, t1: float, pushes: dict[int, TrunkError] | None = None
) -> list[Reference]:
    refs = []
    k0 = round(t0 / DT)
    for k in range(k0, round(t1 / DT)):
        err = (pushes or {}).get(k)
        refs.append(stepper.update(k * DT, err))
    return refs


def check_reach(stepper: ReactiveStepper, cfg: StepperConfig) -> None:
    qp = cfg.footstep
    width = cfg.gait.step_width
    lat_lo = max(width - qp.reach_inward, qp.min_foot_separation)
    lat_hi = width + qp.reach_outward
    last = {f.side: f for f in stepper.executed_footsteps if f.index == 0}
    for f in stepper.executed_footsteps:
        if f.index == 0:
            continue
        prev = last[f.side.other]  # the stance foot it stepped from
        c, s = math.cos(prev.yaw), math.sin(prev.yaw)
        dx, dy = f.position[0] - prev.position[0], f.position[1] - prev.position[1]
        forward = c * dx + s * dy
        lateral = f.side.lateral_sign * (-s * dx + c * dy)
        assert -qp.reach_backward - 1e-6 <= forward <= qp.reach_forward + 1e-6, (f, forward)
        assert lat_lo - 1e-6 <= lateral <= lat_hi + 1e-6, (f, lateral)
        assert lateral >= qp.min_foot_separation - 1e-6  # no leg crossing
        last[f.side] = f


def test_plan_after_push_reaches_rest_over_the_moved_last_foothold() -> None:
    """Integrate the re-planned COG with solve_ivp: at rest over the new final point."""
    cfg = lipm_config(StepperConfig(footstep=FootstepQPConfig(terminal="rest")))
    stepper = start(cfg, WalkCommand(3, step_length=0.0))
    gait = cfg.gait
    t_push = gait.initial_double_support_duration + 0.3 * gait.single_support_duration
    k_push = round(t_push / DT)
    run(stepper, 0.0, k_push * DT)
    before = [f.position for f in stepper.planned_footsteps]
    stepper.update(k_push * DT, push_error((0.0, -0.3), k_push * DT))
    plan = stepper.plan
    assert plan is not None
    after = [f.position for f in stepper.planned_footsteps]
    assert max(abs(a[1] - b[1]) for a, b in zip(after, before, strict=False)) > 0.01  # moved
    assert stepper.stats.qp_solves >= 1
    omega = plan.omega
    for plane, start_state, end in (
        (0, plan.com_start_x, plan.com_end_x),
        (1, plan.com_start_y, plan.com_end_y),
    ):
        state = list(start_state)
        for j in range(plan.m):
            sec = plan.section_x(j) if plane == 0 else plan.section_y(j)
            sol = solve_ivp(
                lambda tau, y, sec=sec: [y[1], omega**2 * (y[0] - sec.zmp_position(tau))],
                (0.0, plan.durations[j]),
                state,
                method="DOP853",
                rtol=1e-12,
                atol=1e-13,
            )
            state = [sol.y[0, -1], sol.y[1, -1]]
        final = stepper.planned_footsteps[-2:]
        target = 0.5 * (final[0].position[plane] + final[1].position[plane])
        assert abs(state[0] - target) < 1e-6, (plane, state, target)  # over the moved final point
        assert abs(state[1]) < 1e-6, (plane, state)  # at rest
        assert abs(end[0] - target) < 1e-9


def test_reactive_keeps_zmp_in_the_foot_where_fixed_cannot() -> None:
    push = np.array([0.0, -0.15])  # [m/s] outward for the swinging right foot
    results = {}
    for fixed in (False, True):
        cfg = lipm_config(fixed=fixed)
        sc = scenario(cfg, 0.5)
        results[fixed] = recovered(sc, push, cfg)
    assert results[False] is True  # reactive: ZMP inside the support at every tick, at rest
    assert results[True] is False  # fixed footsteps: the ZMP leaves the sole


def test_below_dead_zone_nothing_moves() -> None:
    cfg = StepperConfig()  # dead zone 0.02 m, 0.05 m/s
    nominal = start(cfg, WalkCommand(4))
    quiet = start(cfg, WalkCommand(4))
    small = TrunkError(np.array([0.015, -0.015, 0.0]), np.array([-0.045, 0.04, 0.0]), 0.0)
    t_end = 2.5  # [s]
    ref_a = run(nominal, 0.0, t_end)
    ref_b = [quiet.update(k * DT, small) for k in range(round(t_end / DT))]
    for a, b in zip(ref_a, ref_b, strict=True):
        np.testing.assert_array_equal(a.com_position, b.com_position)
        np.testing.assert_array_equal(a.zmp, b.zmp)
        np.testing.assert_array_equal(a.left_foot.position, b.left_foot.position)
        np.testing.assert_array_equal(a.right_foot.position, b.right_foot.position)
    assert quiet.planned_footsteps == nominal.planned_footsteps
    assert quiet.stats.qp_solves == 0 and quiet.stats.compensated_ticks == 0
    # the same error beyond the dead zone moves the plan
    big = start(cfg, WalkCommand(4))
    run(big, 0.0, 1.0)
    before = big.planned_footsteps
    big.update(1.0, TrunkError(np.zeros(3), np.array([0.0, -0.4, 0.0]), 1.0))
    assert big.stats.compensated_ticks == 1
    assert big.planned_footsteps != before


@pytest.mark.parametrize("angle_deg", [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0])
def test_reach_and_no_crossing_hold_for_pushes_from_every_direction(angle_deg: float) -> None:
    cfg = lipm_config()
    a = math.radians(angle_deg)
    dv = 0.3 * np.array([math.cos(a), math.sin(a)])  # [m/s] beyond the envelope for some
    stepper = start(cfg, WalkCommand(5, step_length=0.0))
    k_push = round(1.7 / DT)
    refs = run(stepper, 0.0, 4.5, {k_push: push_error((dv[0], dv[1]), k_push * DT)})
    assert all(np.all(np.isfinite(r.zmp)) and np.all(np.isfinite(r.com_position)) for r in refs)
    assert stepper.stats.footsteps_modified >= 1
    check_reach(stepper, cfg)


def test_on_demand_stepping_stands_on_the_pushed_side_and_returns_to_standing() -> None:
    cfg = dataclasses.replace(
        StepperConfig(),
        compensation=CompensationConfig(position_threshold=0.0, velocity_threshold=0.0),
    )
    stepper = start(cfg, None)
    refs = run(stepper, 0.0, 0.5)
    assert not stepper.walking and all(r.support is Support.DOUBLE for r in refs)
    stepper.update(0.5, push_error((0.0, 0.35), 0.5))  # pushed toward +y (left)
    assert stepper.walking and stepper.stats.on_demand_starts == 1
    refs = run(stepper, 0.5 + DT, 8.0)
    first_single = next(r for r in refs if r.support is not Support.DOUBLE)
    assert first_single.support is Support.LEFT  # stands on the pushed-side foot
    landed = [f for f in stepper.executed_footsteps if f.index > 0]
    assert landed[0].side is Side.RIGHT
    assert stepper.stats.footsteps_modified >= 1  # the QP moved footholds to catch the push
    assert not stepper.walking  # back to standing after the quiet steps
    assert len(landed) <= cfg.gait.n_steps_ahead + 1 + cfg.stepping.quiet_steps
    assert np.linalg.norm(refs[-1].com_velocity[:2]) < 1e-2
    half = (0.5 * cfg.stepping.foot_length, 0.5 * cfg.stepping.foot_width)
    assert all(zmp_supported(r, half) for r in refs)


def test_nan_trunk_error_is_ignored_and_output_stays_finite() -> None:
    cfg = StepperConfig()
    stepper = start(cfg, WalkCommand(3))
    run(stepper, 0.0, 0.5)
    bad = TrunkError(np.array([math.nan, 0.0, 0.0]), np.array([0.0, math.inf, 0.0]), 0.5)
    ref = stepper.update(0.5, bad)
    assert stepper.stats.nonfinite_trunk_errors == 1
    assert np.all(np.isfinite(ref.com_position)) and np.all(np.isfinite(ref.zmp))


def test_swing_retarget_is_continuous_and_set_config_applies() -> None:
    cfg = lipm_config()
    stepper = start(cfg, WalkCommand(4, step_length=0.0))
    k_push = round(1.0 / DT)  # mid single support of step 1 (left foot swings)
    refs = run(stepper, 0.0, 1.5, {k_push: push_error((0.0, 0.25), k_push * DT)})
    swing = [r.left_foot for r in refs if r.support is Support.RIGHT]
    pos = np.array([f.position for f in swing])
    v_max = cfg.swing.v_max
    assert np.max(np.linalg.norm(np.diff(pos[:, :2], axis=0), axis=1)) <= v_max * DT * 1.5
    assert stepper.executed_footsteps[-1].position[1] > HALF_WIDTH + 0.01  # landed outward
    # run-time change: a huge dead zone makes the next push invisible
    stepper.set_config(
        dataclasses.replace(cfg, compensation=CompensationConfig(velocity_threshold=1.0))
    )
    n = stepper.stats.compensated_ticks
    stepper.update(1.5, push_error((0.0, 0.5), 1.5))
    assert stepper.stats.compensated_ticks == n
