"""Sequential COG/ZMP planning (Fig. 3) over a gait schedule: physics and continuity."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from reactive_stepping.errors import ConfigError, InvalidInputError
from reactive_stepping.params import config_from_mapping
from reactive_stepping.planning.gait import GaitConfig, PhaseKind, nominal_walk, schedule
from reactive_stepping.planning.lipm import SectionTrajectory
from reactive_stepping.planning.planner import (
    HOLD,
    HorizonPlan,
    PlannerConfig,
    Push,
    SequentialPlanner,
    load_planner_config,
    plan_horizon,
    planner_config_from_params,
    simulate_walk,
)
from reactive_stepping.resources import config_path
from reactive_stepping.types import Side, Support

CFG = PlannerConfig()
TICK = CFG.control_period  # [s]
N_STEPS = 6  # [-] landings of the test walk


def integrate_plan(plan: HorizonPlan, plane: int) -> np.ndarray:
    """Integrate x'' = w^2 (x - p(t)) section by section from X(T_1); returns X(T_{m+1})."""
    sections = plan.x if plane == 0 else plan.y
    state = np.array(sections[0].com_start)
    w2 = plan.omega**2
    for tr in sections:
        sol = solve_ivp(
            lambda t, y, tr=tr: [y[1], w2 * (y[0] - tr.zmp_position(t))],
            (0.0, tr.duration), state, method="DOP853", rtol=1e-12, atol=1e-13,
        )
        state = sol.y[:, -1]
    return state


def run_walk(cfg: PlannerConfig, n_steps: int = N_STEPS) -> tuple[list[HorizonPlan], list[float]]:
    walk = nominal_walk(cfg.gait, n_steps)
    planner = SequentialPlanner(walk, cfg)
    plans: list[HorizonPlan] = []
    times: list[float] = []
    k = 0
    while k * TICK < walk.t_end:
        times.append(k * TICK)
        plans.append(planner.update(k * TICK))
        k += 1
    return plans, times


@pytest.fixture(scope="module")
def nominal_run() -> tuple[list[HorizonPlan], list[float]]:
    return run_walk(CFG)


@pytest.mark.parametrize("method", ["first_last", "all"])
@pytest.mark.parametrize("t", [0.0, 1.0, 1.43, 2.35])
def test_plan_integrated_reaches_terminal(method: str, t: float) -> None:
    """eqs. (23) and (24): the m-section plan, integrated numerically, ends at rest over
    the last ZMP pass point; both planes share timing and omega."""
    cfg = dataclasses.replace(CFG, p4_method=method)
    walk = nominal_walk(cfg.gait, N_STEPS)
    com_x, com_y = (0.01, 0.05), (-0.02, 0.1)  # [m, m/s] an arbitrary initial state
    zx, zy = (0.0, 0.0), (0.0, 0.0)
    plan = plan_horizon(walk, walk.footsteps, t, com_x, com_y, zx, zy, cfg)
    assert [s.duration for s in plan.x] == [s.duration for s in plan.y] == plan.durations
    assert plan.x[0].omega == plan.y[0].omega == pytest.approx(math.sqrt(9.81 / 0.87))
    assert plan.pass_points.position[-1] == pytest.approx(
        [plan.com_end_x[0], plan.com_end_y[0]]
    )
    for plane, end in ((0, plan.com_end_x), (1, plan.com_end_y)):
        assert end[1] == 0.0
        state = integrate_plan(plan, plane)
        assert state == pytest.approx(np.array(end), abs=2e-7)
    # the closed form agrees with itself at the end, tighter
    last = plan.x[-1]
    assert last.com_state(last.duration) == pytest.approx(plan.com_end_x, abs=1e-9)


def test_boundaries_continuous_and_pass_points_met(nominal_run) -> None:
    plans, _ = nominal_run
    for plan in plans[::97]:
        pp = plan.pass_points
        for sections, plane in ((plan.x, 0), (plan.y, 1)):
            for j, tr in enumerate(sections):
                # pass points of eq. (18): ZMP at T_j and T_{j+1}
                assert tr.zmp_state(0.0) == pytest.approx(
                    (pp.position[j, plane], pp.velocity[j, plane]), abs=1e-12
                )
                assert tr.zmp_state(tr.duration) == pytest.approx(
                    (pp.position[j + 1, plane], pp.velocity[j + 1, plane]), abs=1e-9
                )
                if j + 1 < len(sections):
                    nxt = sections[j + 1]
                    assert tr.com_state(tr.duration) == pytest.approx(nxt.com_start, abs=1e-9)
                    assert tr.zmp_state(tr.duration) == pytest.approx(nxt.zmp_state(0.0), abs=1e-9)


def test_horizon_ends_with_single_support(nominal_run) -> None:
    """m = 2N+1 sections from single support, 2N from double support, ending with SS
    (or the end of the walk)."""
    plans, times = nominal_run
    walk = nominal_walk(CFG.gait, N_STEPS)
    n = CFG.gait.n_steps_ahead
    for plan, t in zip(plans[::50], times[::50], strict=True):
        phase = walk.phases[walk.phase_index_at(t)]
        last = plan.end_phases[-1]
        if last == HOLD or walk.phases[last].kind is PhaseKind.SETTLE:
            continue
        assert walk.phases[last].kind is PhaseKind.SINGLE
        if not plan.merged:
            assert plan.m == (2 * n + 1 if phase.kind is PhaseKind.SINGLE else 2 * n)


def test_replans_continuous_and_execution_matches_final_plan(nominal_run) -> None:
    """Consecutive re-plans without disturbance: the commanded COG/ZMP move by at most
    one tick's motion, and from the moment the horizon covers the end of the walk the
    executed trajectory equals the plan made then."""
    plans, times = nominal_run
    walk = nominal_walk(CFG.gait, N_STEPS)
    for prev, plan, t in zip(plans[:-1], plans[1:], times[1:], strict=True):
        cx_prev, cy_prev, zx_prev, zy_prev = prev.com_zmp_xy(t)
        cx, cy, zx, zy = plan.com_zmp_xy(t)
        assert cx == pytest.approx(cx_prev, abs=1e-12) and cy == pytest.approx(cy_prev, abs=1e-12)
        assert zx == pytest.approx(zx_prev, abs=1e-12) and zy == pytest.approx(zy_prev, abs=1e-12)
        # one tick of motion: |dx| <= |v| dt + a_max dt^2 / 2, a_max = w^2 max|x - p|
        before = prev.com_zmp_xy(t - TICK)
        for i, now in ((0, cx), (1, cy)):
            acc_max = prev.omega**2 * 0.2  # [m/s^2] |x - p| < 0.2 m on this walk
            bound = max(abs(before[i][1]), abs(now[1])) * TICK + 0.5 * acc_max * TICK**2
            assert abs(now[0] - before[i][0]) <= bound
    final_index = next(k for k, p in enumerate(plans) if p.t_end == pytest.approx(walk.t_end))
    final = plans[final_index]
    for plan, t in zip(plans[final_index:], times[final_index:], strict=True):
        executed = plan.com_zmp_xy(t)
        planned = final.com_zmp_xy(t)
        assert np.allclose(np.array(executed), np.array(planned), atol=1e-9), t
    assert final.com_zmp_xy(walk.t_end)[0] == pytest.approx(
        (final.pass_points.position[-1, 0], 0.0), abs=1e-9
    )


def test_nominal_zmp_stays_in_the_support_polygon(nominal_run) -> None:
    """The planned ZMP stays within the support feet (a physical sanity check of the gait)."""
    plans, times = nominal_run
    walk = nominal_walk(CFG.gait, N_STEPS)
    half_length, half_width = 0.11, 0.07  # [m] a Talos-sized sole
    for plan, t in zip(plans, times, strict=True):
        _, _, zx, zy = plan.com_zmp_xy(t)
        phase = walk.phases[walk.phase_index_at(t)]
        if phase.support is Support.DOUBLE:
            continue
        stance = walk.footsteps[phase.step - 1]
        assert abs(zx[0] - stance.position[0]) <= half_length
        assert abs(zy[0] - stance.position[1]) <= half_width


@pytest.mark.parametrize("min_section", [1e-6, 5e-4, 5e-3])
def test_remainder_to_zero_no_nan_no_jump(min_section: float) -> None:
    """The remaining time of the current phase -> 0: finite, bounded P4, no jump."""
    cfg = dataclasses.replace(CFG, min_section_duration=min_section)
    walk = nominal_walk(cfg.gait, N_STEPS)
    planner = SequentialPlanner(walk, cfg)
    boundary = walk.phases[2].t_end  # end of the first double support after a landing [s]
    k = 0
    while (k + 1) * TICK < boundary - 0.02:
        planner.update(k * TICK)
        k += 1
    base = planner.plan
    assert base is not None
    nominal_p4 = max(abs(v) for v in (*base.p4_x, *base.p4_y))
    for remainder in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-8, 1e-10, 1e-12, 0.0):
        t = boundary - remainder
        cx, cy, zx, zy = base.com_zmp_xy(t)
        plan = plan_horizon(
            walk, walk.footsteps, t, cx, cy, zx, zy, cfg, current_p4=base.current_p4(t)
        )
        if 0.0 < remainder < 0.5 * min_section:
            assert plan.merged
        elif remainder == 0.0 or remainder > 2.0 * min_section:
            assert not plan.merged
        assert all(d > 0.0 for d in plan.durations)
        values = np.array([*plan.p4_x, *plan.p4_y])
        assert np.all(np.isfinite(values))
        assert np.max(np.abs(values)) <= 10.0 * nominal_p4 + 1.0
        # no jump: the state at t is the commanded one, the future barely moves
        assert plan.com_zmp_xy(t)[0] == pytest.approx(cx, abs=1e-12)
        assert plan.com_zmp_xy(t)[2] == pytest.approx(zx, abs=1e-12)
        if remainder == 0.0:
            continue  # a new phase: the horizon gains a step
        # The future plan changes in proportion to the remainder (exactly not at all
        # unless the remainder was merged into the next section, which stretches it).
        for tf in np.linspace(t, t + 0.5, 51):
            new = np.array(plan.com_zmp_xy(tf))
            old = np.array(base.com_zmp_xy(tf))
            assert np.all(np.isfinite(new))
            assert np.max(np.abs(new[:2, 0] - old[:2, 0])) <= 3.0 * remainder + 1e-12  # COG
            assert np.max(np.abs(new[2:, 0] - old[2:, 0])) <= 10.0 * remainder + 1e-12  # ZMP


def test_push_near_phase_end_has_no_exploding_fluctuation() -> None:
    """A COG velocity offset just before a phase ends moves the ZMP about as much as
    the same offset at the start of the next phase (the short remainder carries none)."""
    walk = nominal_walk(CFG.gait, N_STEPS)
    planner = SequentialPlanner(walk, CFG)
    boundary = walk.phases[2].t_end  # [s]
    k = 0
    while k * TICK < boundary - 0.05:
        planner.update(k * TICK)
        k += 1
    base = planner.plan
    assert base is not None
    push = 0.1  # [m/s]

    def excursion(t: float) -> float:
        cx, cy, zx, zy = base.com_zmp_xy(t)
        plan = plan_horizon(
            walk, walk.footsteps, t, (cx[0], cx[1] + push), cy, zx, zy, CFG,
            current_p4=base.current_p4(t),
        )
        ts = np.linspace(t, t + 0.8, 401)
        return max(abs(plan.com_zmp_xy(a)[2][0] - base.com_zmp_xy(a)[2][0]) for a in ts)

    at_start = excursion(boundary)
    for remainder in (1e-2, 1e-3, 1e-6, 1e-9):
        assert excursion(boundary - remainder) <= 1.5 * at_start


def test_pass_points_follow_eqs_25_26_and_footsteps() -> None:
    gait = dataclasses.replace(GaitConfig(), n_steps_ahead=2)
    cfg = dataclasses.replace(CFG, gait=gait)
    walk = nominal_walk(gait, 5)
    t = walk.phases[1].t_start + 0.3  # single support 1: step 1 swings, stance footsteps[0]
    zero = (0.0, 0.0)
    plan = plan_horizon(walk, walk.footsteps, t, zero, zero, zero, zero, cfg)
    pp = plan.pass_points
    fs = walk.footsteps
    vi = np.array(gait.zmp_offset_initial[:2])
    vf = np.array(gait.zmp_offset_final[:2])
    u = [np.array(f.position[:2]) for f in fs]
    expected = [np.zeros(2), u[0] + vf, u[1] + vi, u[1] + vf, u[2] + vi, u[2] + vf]
    assert plan.end_phases == [1, 2, 3, 4, 5]
    assert np.allclose(pp.position, np.array(expected), atol=1e-12)
    assert pp.free_steps == (1, 2)
    assert pp.footstep_index == (-1, -1, 1, 1, 2, 2)
    free_u = np.array([u[k] for k in pp.free_steps])
    assert np.allclose(pp.K @ free_u + pp.offset, pp.position, atol=1e-12)  # eq. (29)
    assert np.allclose(pp.velocity, 0.0)

    # Rotated soles (eqs. 25-26: v_bar = R v) and a moved footstep.
    yaw = 0.3  # [rad]
    moved = list(fs)
    moved[2] = dataclasses.replace(fs[2], position=(0.45, -0.05, 0.0), yaw=yaw)
    plan2 = plan_horizon(walk, moved, t, zero, zero, zero, zero, cfg)
    rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    assert plan2.pass_points.position[4] == pytest.approx(np.array([0.45, -0.05]) + rot @ vi)
    assert plan2.pass_points.position[5] == pytest.approx(np.array([0.45, -0.05]) + rot @ vf)
    assert plan2.pass_points.offset[4] == pytest.approx(rot @ vi)
    for plane, end in ((0, plan2.com_end_x), (1, plan2.com_end_y)):
        assert integrate_plan(plan2, plane) == pytest.approx(np.array(end), abs=2e-7)


def test_final_point_between_last_feet_and_walk_ends_at_rest() -> None:
    log = simulate_walk(CFG, 3)
    walk = log.walk
    a, b = walk.footsteps[-2].position, walk.footsteps[-1].position
    mid = np.array([(a[0] + b[0]) / 2, (a[1] + b[1]) / 2])
    assert log.t[-1] == pytest.approx(walk.t_end)
    assert log.support[-1] is Support.DOUBLE
    assert log.com[-1, :2] == pytest.approx(mid, abs=1e-9)
    assert log.com_velocity[-1, :2] == pytest.approx([0.0, 0.0], abs=1e-9)
    assert log.zmp[-1] == pytest.approx(mid, abs=1e-9)
    assert np.all(np.isfinite(log.com)) and np.all(np.isfinite(log.zmp))


def test_push_shifts_the_plan_but_keeps_it_continuous() -> None:
    push = Push(velocity=(0.05, -0.05), t=1.8)
    log = simulate_walk(CFG, 4, push=push)
    base = simulate_walk(CFG, 4)
    k = round(push.t / TICK)
    assert np.allclose(log.com[:k], base.com[:k])
    assert log.com_velocity[k, 0] - base.com_velocity[k, 0] == pytest.approx(0.05, abs=1e-9)
    assert np.max(np.abs(np.diff(log.zmp, axis=0))) < 0.05  # [m] per tick: no ZMP step
    assert log.com_velocity[-1, :2] == pytest.approx([0.0, 0.0], abs=1e-9)


def test_schedule_alternates_and_nominal_footsteps() -> None:
    gait = GaitConfig()
    walk = nominal_walk(gait, 4)
    kinds = [p.kind for p in walk.phases]
    assert kinds[0] is PhaseKind.INITIAL and kinds[-2:] == [PhaseKind.FINAL, PhaseKind.SETTLE]
    for p, q in zip(walk.phases[:-1], walk.phases[1:], strict=True):
        assert q.t_start == pytest.approx(p.t_end)
    singles = [p for p in walk.phases if p.kind is PhaseKind.SINGLE]
    assert [p.support for p in singles] == [
        Support.RIGHT, Support.LEFT, Support.RIGHT, Support.LEFT
    ]
    assert [f.side for f in walk.footsteps] == [
        Side.RIGHT, Side.LEFT, Side.RIGHT, Side.LEFT, Side.RIGHT
    ]
    for k in range(1, 5):
        assert walk.footsteps[k].t_land == pytest.approx(walk.phases[2 * k - 1].t_end)
    assert walk.footsteps[4].position[0] == pytest.approx(walk.footsteps[3].position[0])
    assert walk.footsteps[3].position[0] == pytest.approx(3 * gait.step_length)
    assert abs(walk.footsteps[1].position[1] - walk.footsteps[2].position[1]) == pytest.approx(
        gait.step_width
    )


def test_config_file_loads_and_foreign_sections_are_ignored(tmp_path: Path) -> None:
    cfg = load_planner_config(config_path("planner.yaml"))
    assert cfg == PlannerConfig()
    cfg2 = planner_config_from_params(
        {"gait.step_length": 0.25, "planner.p4_method": "all", "swing.height": 0.05}
    )
    assert cfg2.gait.step_length == 0.25 and cfg2.p4_method == "all"
    with pytest.raises(ConfigError, match=r"gait\.step_lenght"):
        planner_config_from_params({"gait.step_lenght": 0.25})
    bad = tmp_path / "bad.yaml"
    bad.write_text("planner_node:\n  ros__parameters:\n    gait: {com_height: -0.87}\n")
    with pytest.raises(ConfigError, match=r"gait\.com_height"):
        load_planner_config(bad)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("gait.n_steps_ahead", 0),
        ("gait.com_height", 0.0),
        ("gait.com_height", -0.87),
        ("gait.single_support_duration", 0.0),
        ("gait.double_support_duration", -0.1),
        ("control_period", 0.0),
    ],
)
def test_bad_config_raises_naming_the_key(key: str, value: float) -> None:
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")) as err:
        config_from_mapping(PlannerConfig, {key: value})
    assert repr(float(value)) in str(err.value) or repr(value) in str(err.value)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("single_support_duration", 0.0),
        ("double_support_duration", -0.1),
        ("settle_duration", math.nan),
        ("n_steps_ahead", 0),
        ("com_height", 0.0),
        ("com_height", -0.87),
    ],
)
def test_unvalidated_gait_is_refused_by_the_schedule(field: str, value: float) -> None:
    """A GaitConfig built around validation (dataclasses.replace) still cannot plan."""
    overrides: dict[str, Any] = {field: value}
    gait = dataclasses.replace(GaitConfig(), **overrides)
    with pytest.raises(InvalidInputError, match=rf"gait\.{field}") as err:
        nominal_walk(gait, 3)
    assert repr(value) in str(err.value)


def test_bad_runtime_inputs_raise_naming_the_value() -> None:
    walk = nominal_walk(CFG.gait, 3)
    ok = (0.0, 0.0)
    with pytest.raises(InvalidInputError, match="com_x") as err:
        plan_horizon(walk, walk.footsteps, 0.1, (math.nan, 0.0), ok, ok, ok, CFG)
    assert "nan" in str(err.value)
    with pytest.raises(InvalidInputError, match="zmp_y"):
        plan_horizon(walk, walk.footsteps, 0.1, ok, ok, ok, (0.0, math.inf), CFG)
    with pytest.raises(InvalidInputError, match=r"^t = nan"):
        plan_horizon(walk, walk.footsteps, math.nan, ok, ok, ok, ok, CFG)
    bad_steps = list(walk.footsteps)
    bad_steps[2] = dataclasses.replace(bad_steps[2], position=(math.nan, 0.0, 0.0))
    with pytest.raises(InvalidInputError, match="footsteps"):
        plan_horizon(walk, bad_steps, 0.1, ok, ok, ok, ok, CFG)
    with pytest.raises(InvalidInputError, match="footsteps"):
        plan_horizon(walk, walk.footsteps[:-1], 0.1, ok, ok, ok, ok, CFG)
    with pytest.raises(InvalidInputError, match="n_steps") as err2:
        schedule(CFG.gait, 0)
    assert "0" in str(err2.value)
    with pytest.raises(InvalidInputError, match="dt"):
        simulate_walk(CFG, 2, dt=0.0)
    with pytest.raises(InvalidInputError, match="dt"):
        simulate_walk(CFG, 2, dt=-1e-3)


def test_section_trajectory_matches_plan_sample() -> None:
    walk = nominal_walk(CFG.gait, 3)
    zero = (0.0, 0.0)
    plan = plan_horizon(walk, walk.footsteps, 0.2, (0.01, 0.1), (0.02, -0.1), zero, zero, CFG)
    # the fast evaluation equals the section objects everywhere in the horizon
    for t in np.linspace(0.2, plan.t_end, 97):
        j, tau = plan.locate(t)
        cx, cy, zx, zy = plan.com_zmp_xy(t)
        assert cx == pytest.approx(plan.x[j].com_state(tau), rel=1e-12, abs=1e-12)
        assert cy == pytest.approx(plan.y[j].com_state(tau), rel=1e-12, abs=1e-12)
        assert zx == pytest.approx(plan.x[j].zmp_state(tau), rel=1e-12, abs=1e-12)
        assert zy == pytest.approx(plan.y[j].zmp_state(tau), rel=1e-12, abs=1e-12)
    j, tau = plan.locate(1.0)
    s = plan.sample(1.0)
    tr: SectionTrajectory = plan.x[j]
    assert s.com_position[0] == pytest.approx(tr.com_position(tau))
    assert s.com_acceleration[0] == pytest.approx(tr.com_acceleration(tau))
    assert s.com_position[2] == CFG.gait.com_height
    assert s.zmp_velocity[1] == pytest.approx(plan.y[j].zmp_velocity(tau))


def test_replace_keeps_sections_and_takes_a_new_solution() -> None:
    """HorizonPlan.replace: same sections, new pass points / P4 (what the footstep QP does);
    the replaced plan still reaches its own terminal condition when it is consistent."""
    walk = nominal_walk(CFG.gait, N_STEPS)
    zero = (0.0, 0.0)
    t = 1.0  # [s]
    base = plan_horizon(walk, walk.footsteps, t, (0.05, 0.1), (0.0, 0.05), zero, zero, CFG)
    moved = list(walk.footsteps)
    moved[2] = dataclasses.replace(moved[2], position=(0.43, -0.09, 0.0))
    other = plan_horizon(walk, moved, t, (0.05, 0.1), (0.0, 0.05), zero, zero, CFG)
    swapped = base.replace(
        p_hat_x=other.p_hat_x, p_hat_y=other.p_hat_y, p4_x=other.p4_x, p4_y=other.p4_y,
        com_end_x=other.com_end_x, com_end_y=other.com_end_y,
    )
    assert swapped.durations == base.durations and swapped.composition is base.composition
    for tf in np.linspace(t, swapped.t_end, 41):
        assert np.allclose(swapped.com_zmp_xy(tf), other.com_zmp_xy(tf), atol=1e-9)
    with pytest.raises(InvalidInputError, match="unknown"):
        base.replace(p5_x=[0.0])
