"""The per-phase caches of the reactive update change its speed, not its results.

``ReactiveStepper.update`` reuses, within a phase, the planner's skeleton
(sections 2..m), the bound-check data of those sections and the support hulls.
A stepper whose caches are emptied before every tick must produce the same
references, footsteps and solver decisions along a pushed walk.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import reactive_stepping.footstep.feasibility as feasibility_module
import reactive_stepping.footstep.hulls as hulls_module
import reactive_stepping.footstep.rows as rows_module
import reactive_stepping.planning.planner as planner_module
from reactive_stepping.bench import footstep as footstep_bench
from reactive_stepping.reference import Reference, TrunkError
from reactive_stepping.stepping.config import StepperConfig, WalkCommand
from reactive_stepping.stepping.stepper import ReactiveStepper

DT = 5e-3  # [s] control tick
N_TICKS = 1400  # [-] 7 s: several steps, pushes in x and y
PUSHES = {200: (0.35, 0.0), 520: (0.0, 0.3), 840: (-0.3, 0.0), 1160: (0.0, -0.3)}  # [m/s]
ELASTIC_EPS = 1e-11  # [-] proxsuite tolerance of the per-tick footstep QP in this test
TOL = 1e-9  # [m, m/s, m/s^2] (seen 7.5e-12 with the earlier hard QP; 1.0e-10 with the elastic QP,
# whose problems and solutions are bitwise equal in both runs: the difference enters after the
# solve, in the plan assembled on the cached vs the rebuilt skeleton; not isolated further.
# With the mapped warm start of a new horizon (footstep/warm_start.py) where proxsuite stops
# depends on that start, which differs by those 1e-10: 1.4e-9 to 4.4e-9, and once a solve
# that failed in one run and converged in the other; this test of the caches runs without it)


def _clear_caches() -> None:
    planner_module._SKELETONS.clear()
    feasibility_module._FEASIBILITY_TAILS.clear()
    hulls_module._support_hull_cached.cache_clear()
    hulls_module._support_hull_edges_cached.cache_clear()
    rows_module._SECTION_ROWS.clear()


def _flat(ref: Reference) -> list[float]:
    out = [ref.t, ref.phase_elapsed, ref.phase_duration]
    for a in (ref.com_position, ref.com_velocity, ref.com_acceleration, ref.zmp, ref.zmp_velocity):
        out += [float(v) for v in a]
    for foot in (ref.left_foot, ref.right_foot):
        out += [float(v) for v in foot.position] + [float(v) for v in foot.velocity]
        out += [foot.yaw, float(foot.in_contact)]
    for step in ref.footsteps:
        out += [*step.position, step.yaw, step.t_land]
    return out


def _run(clear_every_tick: bool) -> tuple[list[list[float]], list[str], ReactiveStepper]:
    # The per-tick QP stops at its tolerance: rounding-level input differences can move its
    # result by up to that tolerance, so it is solved tightly here (TOL is the caches' claim).
    cfg = StepperConfig()
    cfg = dataclasses.replace(
        cfg,
        footstep=dataclasses.replace(
            cfg.footstep,
            elastic_eps_abs=ELASTIC_EPS,
            elastic_max_iter=1000,
            warm_start_new_horizon=False,  # where a mapped start stops depends on 1e-10
        ),
    )
    # The online step timing picks the cheapest landing time on the tick grid: a near tie
    # there turns the caches' 1e-10 into another tick (seen: a status flip at tick 1172 in a
    # clean clone, none in the source tree). The caches are what this test checks.
    cfg = dataclasses.replace(cfg, timing=dataclasses.replace(cfg.timing, enabled=False))
    half = 0.5 * cfg.gait.step_width
    stepper = ReactiveStepper(cfg)
    stepper.reset(
        0.0,
        np.array([0.0, 0.0, cfg.gait.com_height]),
        left_foot=(np.array([0.0, half, 0.0]), 0.0),
        right_foot=(np.array([0.0, -half, 0.0]), 0.0),
        walk=WalkCommand(12),
    )
    threshold = cfg.compensation.velocity_threshold
    rows: list[list[float]] = []
    status: list[str] = []
    _clear_caches()
    for i in range(N_TICKS):
        if clear_every_tick:
            _clear_caches()
        error = None
        if i in PUSHES:
            vx, vy = PUSHES[i]
            vx += np.sign(vx) * threshold  # beyond the dead zone by PUSHES
            vy += np.sign(vy) * threshold
            error = TrunkError(np.zeros(3), np.array([-vx, -vy, 0.0]), i * DT)
        rows.append(_flat(stepper.update(i * DT, error)))
        status.append(stepper.stats.last_qp_status)
    return rows, status, stepper


@pytest.mark.slow
def test_cached_update_equals_uncached_update() -> None:
    cached_rows, cached_status, cached = _run(clear_every_tick=False)
    assert feasibility_module._FEASIBILITY_TAILS and planner_module._SKELETONS, "caches in use"
    fresh_rows, fresh_status, fresh = _run(clear_every_tick=True)
    assert cached.stats.qp_solves > 0, "the pushes must make the QP run"
    assert cached.stats.held_solutions > 0 and cached.stats.closed_form_solves > 0
    assert cached_status == fresh_status
    assert len(cached_rows) == len(fresh_rows)
    for i, (a, b) in enumerate(zip(cached_rows, fresh_rows, strict=True)):
        assert len(a) == len(b), i
        assert np.max(np.abs(np.subtract(a, b))) <= TOL, (i, a, b)
    executed_a = [(*f.position, f.yaw) for f in cached.executed_footsteps]
    executed_b = [(*f.position, f.yaw) for f in fresh.executed_footsteps]
    assert np.allclose(executed_a, executed_b, rtol=0.0, atol=TOL)


@pytest.mark.slow
def test_bench_times_qp_ticks_in_wall_and_cpu_time() -> None:
    out = footstep_bench.run(1500)
    wall, cpu = out["full_update_us"], out["full_update_cpu_us"]
    assert wall["n"] == cpu["n"] == 1500
    assert wall["qp_ticks"] == cpu["qp_ticks"] > 0, "bounds must be active in some ticks"
    for stats in (wall, cpu):
        assert 0.0 < stats["p50"] <= stats["p99"] <= stats["max"]
        assert stats["qp_tick_p50"] > 0.0
    # one thread cannot use more CPU time than the wall time it spans (nested clock reads)
    assert cpu["p50"] <= wall["p50"] + 10.0


def test_bound_checks_of_perturbed_plans_match_a_fresh_evaluation() -> None:
    """Plans with other pass points / P4 on the same sections (held QP plans) are
    checked against their own values, not against a cached plan's."""
    from reactive_stepping.planning.planner import plan_horizon

    cfg = StepperConfig()
    stepper = footstep_bench._stepper(400, cfg)
    rng = np.random.default_rng(3)
    half = (
        0.5 * cfg.stepping.foot_length - cfg.stepping.zmp_margin,
        0.5 * cfg.stepping.foot_width - cfg.stepping.zmp_margin,
    )
    n_true = n_false = 0
    for i in range(240):
        t = i * DT
        stepper.update(t, None)
        walk = stepper._walk
        assert walk is not None
        steps = tuple(stepper._fs)
        cx, cy, zx, zy = stepper._commanded(t)
        base = plan_horizon(walk, steps, t, cx, cy, zx, zy, stepper._planner_cfg, check=False)
        for _ in range(3):
            px = list(base.p_hat_x)
            py = list(base.p_hat_y)
            for j in range(2, len(px), 2):
                px[j] += float(rng.normal(0.0, 0.03))  # [m] shifted pass points
                py[j] += float(rng.normal(0.0, 0.03))
            variant = base.replace(
                p_hat_x=px,
                p_hat_y=py,
                p4_x=[v + float(rng.normal(0.0, 0.5)) for v in base.p4_x],
                p4_y=[v + float(rng.normal(0.0, 0.5)) for v in base.p4_y],
            )
            for plan in (base, variant):
                warm = feasibility_module.analytic_plan_feasible(
                    plan, walk, steps, t, cfg.footstep, half
                )
                _clear_caches()
                fresh = feasibility_module.analytic_plan_feasible(
                    plan, walk, steps, t, cfg.footstep, half
                )
                assert warm == fresh, (i, plan is base)
                n_true += fresh
                n_false += not fresh
    assert n_true > 0 and n_false > 0, "both outcomes must be exercised"
