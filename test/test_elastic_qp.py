"""The per-tick footstep QP (footstep/elastic.py): fixed structure, one solve, slack, KKT.

Every problem here is the production one: the stepper runs a pushed walk and the
tests read the problem its solver built and solved (``FootstepSolver.last_problem``).
"""

from __future__ import annotations

import dataclasses
import itertools
import logging

import numpy as np
import pytest

from reactive_stepping.footstep import elastic
from reactive_stepping.footstep.elastic import (
    FootstepSolver,
    FootstepStatus,
    KKTResidual,
    build_elastic,
    fluctuation_mask,
)
from reactive_stepping.footstep.reference_solver import FootstepSolverState, solve_footstep_qp
from reactive_stepping.footstep.warm_start import map_solution
from reactive_stepping.reference import TrunkError
from reactive_stepping.stepping.config import StepperConfig, WalkCommand
from reactive_stepping.stepping.stepper import ReactiveStepper

DT = 5e-3  # [s] control tick
N_TICKS = 1300  # [-] 6.5 s
# (tick, position error [m], velocity error [m/s]) beyond the dead zone, several directions
ERRORS = {
    200: ((0.0, 0.0), (-0.45, 0.0)),
    420: ((0.0, 0.0), (0.0, 0.35)),
    650: ((0.0, 0.0), (0.3, -0.2)),
    900: ((0.3, 0.0), (0.0, 0.0)),  # a single large trunk error
}
TIGHT = 1e-11  # proxsuite tolerance of these tests
TIGHT_MAX_ITER = 1000  # [-] outer iterations: the production cap is sized for its own tolerance


def _config() -> StepperConfig:
    cfg = StepperConfig()
    return dataclasses.replace(
        cfg,
        footstep=dataclasses.replace(
            cfg.footstep, elastic_eps_abs=TIGHT, eps_abs=TIGHT, elastic_max_iter=TIGHT_MAX_ITER
        ),
    )


def _stepper(cfg: StepperConfig) -> ReactiveStepper:
    """A stepper standing in the initial stance, about to walk 30 steps in place."""
    stepper = ReactiveStepper(cfg)
    half = 0.5 * cfg.gait.step_width
    stepper.reset(
        0.0,
        np.array([0.0, 0.0, cfg.gait.com_height]),
        left_foot=(np.array([0.0, half, 0.0]), 0.0),
        right_foot=(np.array([0.0, -half, 0.0]), 0.0),
        walk=WalkCommand(30),
    )
    return stepper


def _walk(cfg: StepperConfig, on_qp_tick) -> ReactiveStepper:  # type: ignore[no-untyped-def]
    stepper = _stepper(cfg)
    for i in range(N_TICKS):
        error = None
        if i in ERRORS:
            p, v = ERRORS[i]
            error = TrunkError(np.array([*p, 0.0]), np.array([*v, 0.0]), i * DT)
        before = stepper.stats.qp_solves
        stepper.update(i * DT, error)
        if stepper.stats.qp_solves != before:
            on_qp_tick(i, stepper)
    return stepper


@pytest.fixture(scope="module")
def qp_ticks() -> list[tuple[int, FootstepStatus, float, object, object]]:
    """(tick, status, slack, problem, solver state copy) of every tick that solved the QP."""
    out: list[tuple[int, FootstepStatus, float, object, object]] = []

    def record(i: int, stepper: ReactiveStepper) -> None:
        solver = stepper._solver
        if solver.mapped_starts != len(_MAPPED):
            _MAPPED.append(i)
        _ITERATIONS.append((i, solver.last_iterations))
        _CARRIED.append((i, solver.last_rows_carried, solver.last_problem.layout.n_in,
                         solver.screen_rounds, solver.full_solves))
        status = solver.last_status
        if solver.held_after_failure != len(_HELD_AFTER_FAILURE):
            _HELD_AFTER_FAILURE.append(i)
            status = FootstepStatus.FAILED  # the solve failed; the tick kept its plan
        out.append((i, status, solver.last_slack, solver.last_problem, solver.kkt_residual()))

    stepper = _walk(_config(), record)
    _STRUCTURES.append(stepper.stats.qp_structures)
    return out


_STRUCTURES: list[int] = []
_MAPPED: list[int] = []  # ticks whose solve started from the last solution mapped by keys
_ITERATIONS: list[tuple[int, int]] = []  # (tick, proxsuite iterations)
_HELD_AFTER_FAILURE: list[int] = []  # ticks whose failed solve kept the previous plan
# (tick, rows carried, rows of the problem, screen rounds so far, full solves so far)
_CARRIED: list[tuple[int, int, int, int, int]] = []


def structures_created(_: object) -> int:
    """proxsuite objects the fixture's stepper created."""
    return _STRUCTURES[-1]


def test_structure_is_constant_over_phases_and_pushes(
    qp_ticks: list[tuple[int, FootstepStatus, float, object, object]],
) -> None:
    """For one horizon (the same sections and decision footsteps) every tick's problem has
    the same dimensions, whatever the push. Within a phase the decisions change only when
    a footstep leaves them (its swing retimed into its last min_modification_time); across
    phases and pushes the number of structures stays the number of phase kinds met, each
    created once."""
    ticks = [i for i, *_ in qp_ticks]
    assert len(qp_ticks) >= 8 and any(i >= 900 for i in ticks) and any(i < 420 for i in ticks)
    by_horizon: dict[object, set[tuple[int, int, int]]] = {}
    free_by_phase: dict[tuple[int, ...], list[tuple[int, ...]]] = {}
    for _, _, _, pb, _ in qp_ticks:
        horizon = pb.skeleton  # type: ignore[attr-defined]
        dims = (pb.layout.n, pb.layout.n_eq, pb.layout.n_in)  # type: ignore[attr-defined]
        by_horizon.setdefault(horizon, set()).add(dims)
        seen = free_by_phase.setdefault(horizon.end_phases, [])
        if not seen or seen[-1] != horizon.free:
            seen.append(horizon.free)
    assert any(len(v) == 1 for v in by_horizon.values())
    assert all(len(v) == 1 for v in by_horizon.values()), by_horizon
    for phases, frees in free_by_phase.items():
        for before, after in itertools.pairwise(frees):
            assert before[-len(after):] == after and len(after) < len(before), (phases, frees)
    layouts = {pb.layout for _, _, _, pb, _ in qp_ticks}  # type: ignore[attr-defined]
    assert len(layouts) <= 6  # single / double support x decision footsteps, terminal kind
    assert structures_created(qp_ticks) == len(layouts)


def _is_optimal(pb: object, kkt: KKTResidual) -> bool:
    """The KKT certificate of the production solve: stationarity relative to the cost's
    gradient scale, feasibility and complementarity (multipliers [1/m^2 · m] on bounds in
    m) to the tests' tolerance."""
    scale = 1.0 + float(np.max(np.abs(pb.g)))  # type: ignore[attr-defined]
    return (
        kkt.stationarity <= 1e-6 * scale
        and kkt.equality <= 1e-8
        and kkt.inequality <= 1e-8
        and kkt.complementarity <= 1e-6 * scale
    )


def test_kkt_residuals_on_the_production_layout(
    qp_ticks: list[tuple[int, FootstepStatus, float, object, object]],
) -> None:
    for i, status, _, pb, kkt in qp_ticks:
        if status is FootstepStatus.FAILED:
            continue
        assert _is_optimal(pb, kkt), (i, kkt)


def test_warm_fixed_structure_solution_equals_a_fresh_problem(
    qp_ticks: list[tuple[int, FootstepStatus, float, object, object]],
) -> None:
    """Each production (warm, fixed-structure) solve equals a cold solve of the freshly
    built problem to 1e-8. Where the cold solve does not converge (measured: 5 ticks
    right after the 0.3 m error, stalled 0.23 m from the optimum even at 20 000
    iterations, where the warm solve took 3) the production solution carries the KKT
    certificate of that fresh problem instead; such ticks stay rare."""
    cfg = _config().footstep
    compared, cold_stalled = 0, []
    for i, status, _, pb, kkt in qp_ticks:
        if status is FootstepStatus.FAILED:
            continue
        fresh = FootstepSolver(cfg)
        rows = pb.row_sections  # type: ignore[attr-defined]
        # a freshly built embedding of the same posed problem is the same matrix
        again = build_elastic(pb.qp, rows, cfg)  # type: ignore[attr-defined]
        np.testing.assert_array_equal(again.C, pb.C)  # type: ignore[attr-defined]
        sol = fresh.solve(pb.qp, rows)  # type: ignore[attr-defined]
        if fresh.last_status is FootstepStatus.FAILED:
            assert _is_optimal(pb, kkt), (i, kkt)  # type: ignore[arg-type]
            cold_stalled.append(i)
            continue
        assert fresh.last_status is status, (i, fresh.last_status)
        warm_s = pb.s_of(pb.x)  # type: ignore[attr-defined]
        np.testing.assert_allclose(sol.s, warm_s, atol=1e-8, err_msg=f"tick {i}")
        compared += 1
    assert compared >= 8
    assert len(cold_stalled) <= 0.05 * compared, cold_stalled


def test_screened_solve_is_the_solve_on_every_row(
    qp_ticks: list[tuple[int, FootstepStatus, float, object, object]],
) -> None:
    """A solve carrying the rows nearest to their bounds (footstep/screening.py) finds the
    optimum of the whole problem: the same status and solution as a solve of every row,
    and most solves carry fewer rows than the problem has."""
    cfg = _config().footstep
    every_row = dataclasses.replace(cfg, screened_rows=0)
    compared, cold_stalled = 0, []
    for i, status, _, pb, _ in qp_ticks:
        if status is FootstepStatus.FAILED:
            continue
        rows = pb.row_sections  # type: ignore[attr-defined]
        screened, full = FootstepSolver(cfg), FootstepSolver(every_row)
        a = screened.solve(pb.qp, rows)  # type: ignore[attr-defined]
        b = full.solve(pb.qp, rows)  # type: ignore[attr-defined]
        assert full.last_rows_carried == pb.layout.n_in  # type: ignore[attr-defined]
        if FootstepStatus.FAILED in (screened.last_status, full.last_status):
            # a cold solve from scratch stalled (as in the test above): the one that
            # converged, if any, found the production optimum
            for solver, sol in ((screened, a), (full, b)):
                if solver.last_status is not FootstepStatus.FAILED:
                    warm_s = pb.s_of(pb.x)  # type: ignore[attr-defined]
                    np.testing.assert_allclose(sol.s, warm_s, atol=1e-8, err_msg=f"tick {i}")
            cold_stalled.append(i)
            continue
        assert screened.last_status is full.last_status is status, (i, screened.last_status)
        np.testing.assert_allclose(a.s, b.s, atol=1e-8, err_msg=f"tick {i}")
        compared += 1
    assert compared >= 8
    assert len(cold_stalled) <= 0.05 * compared, cold_stalled
    fewer = [i for i, carried, n_in, *_ in _CARRIED if carried < n_in]
    assert len(fewer) >= 0.5 * len(_CARRIED), (len(fewer), len(_CARRIED))


def test_rows_found_violated_are_brought_in(
    qp_ticks: list[tuple[int, FootstepStatus, float, object, object]],
) -> None:
    """The pushed walk has solves whose first solution violated a row not carried; they
    continued with it (or on every row), and their final solution meets every row of the
    problem (KKT residuals on the whole problem, with multiplier 0 on the rows not
    carried)."""
    rounds = [(i, r) for i, _, _, r, _ in _CARRIED]
    rounds_at = [i for (_, before), (i, after) in itertools.pairwise([(-1, 0), *rounds])
                 if after > before]
    assert rounds_at, "no solve brought in a violated row: the test does not exercise it"
    kkt = {i: k for i, status, _, _, k in qp_ticks if status is not FootstepStatus.FAILED}
    checked = [i for i in rounds_at if i in kkt]
    assert checked
    for i in checked:
        assert kkt[i].inequality <= 1e-8, (i, kkt[i])  # type: ignore[attr-defined]


def test_templated_build_equals_a_build_from_scratch(
    qp_ticks: list[tuple[int, FootstepStatus, float, object, object]],
) -> None:
    """The per-structure template (Hessian, constant rows, index arrays) changes nothing:
    every production problem is bitwise the problem built with no template cached."""
    cfg = _config().footstep
    fields = ("H", "g", "A", "b", "C", "l", "u")
    for i, _, _, pb, _ in qp_ticks:
        elastic._TEMPLATES.clear()
        scratch = build_elastic(pb.qp, pb.row_sections, cfg)  # type: ignore[attr-defined]
        assert scratch.layout == pb.layout, i  # type: ignore[attr-defined]
        for name in fields:
            np.testing.assert_array_equal(
                getattr(scratch, name), getattr(pb, name), err_msg=f"tick {i} {name}"
            )
    assert len(qp_ticks) >= 8


def test_without_slack_the_solution_is_the_hard_qp_optimum(
    qp_ticks: list[tuple[int, FootstepStatus, float, object, object]],
) -> None:
    """Exact penalty: when no slack is used, the hard QP (reference solver) has the same
    optimum."""
    cfg = _config().footstep
    compared = 0
    for i, status, _, pb, _ in qp_ticks:
        if status is not FootstepStatus.SOLVED:
            continue
        state = FootstepSolverState(dataclasses.replace(cfg, max_iter=10000))
        ref = solve_footstep_qp(pb.qp, state)  # type: ignore[attr-defined]
        assert ref.status in (FootstepStatus.SOLVED, FootstepStatus.CLOSED_FORM)
        np.testing.assert_allclose(ref.s, pb.s_of(pb.x), atol=1e-6, err_msg=f"tick {i}")  # type: ignore[attr-defined]
        compared += 1
    assert compared >= 3


def test_slack_active_case_reports_its_slack(
    qp_ticks: list[tuple[int, FootstepStatus, float, object, object]],
) -> None:
    """After the 0.3 m error the ZMP bounds cannot all hold: the reported slack is the
    largest violation of the posed problem's ZMP bounds; reach and no crossing hold."""
    slack_ticks = [t for t in qp_ticks if t[1] is FootstepStatus.SOLVED_WITH_SLACK]
    assert slack_ticks, "the large error must need slack"
    for i, _, slack, pb, _ in slack_ticks:
        qp = pb.qp  # type: ignore[attr-defined]
        s = pb.s_of(pb.x)  # type: ignore[attr-defined]
        n_r = 2 * qp.n_u
        cs = qp.C_in @ s
        assert np.all(cs[:n_r] >= qp.l_in[:n_r] - 1e-8), i  # reach, no crossing: hard
        assert np.all(cs[:n_r] <= qp.u_in[:n_r] + 1e-8), i
        fluct = fluctuation_mask(qp)
        assert np.all(s >= np.where(fluct, -np.inf, qp.lb) - 1e-8), i  # swing box: hard
        assert np.all(s <= np.where(fluct, np.inf, qp.ub) + 1e-8), i
        zmp = np.concatenate(
            [
                cs[n_r:] - qp.u_in[n_r:],
                qp.l_in[n_r:] - cs[n_r:],
                (s - qp.ub)[fluct],
                (qp.lb - s)[fluct],
            ]
        )
        assert slack > 1e-6
        assert float(np.max(zmp)) == pytest.approx(slack, abs=1e-7), i


def test_solver_failure_keeps_a_finite_plan_counted_and_warned(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """An iteration cap of 1 cannot converge: the tick reports FAILED, counts it, warns
    once (rate-limited), and the reference stays finite."""
    cfg = StepperConfig()
    cfg = dataclasses.replace(
        cfg, footstep=dataclasses.replace(cfg.footstep, elastic_max_iter=1)
    )
    statuses: list[FootstepStatus] = []
    with caplog.at_level(logging.WARNING):
        stepper = _walk(cfg, lambda i, st: statuses.append(st.stats.last_qp_status))
    assert FootstepStatus.FAILED in statuses
    held = stepper._solver.held_after_failure
    assert stepper.stats.qp_fallbacks == statuses.count(FootstepStatus.FAILED) + held
    warnings = [r for r in caplog.records if "footstep QP failed" in r.getMessage()]
    assert 1 <= len(warnings) < stepper.stats.qp_fallbacks or stepper.stats.qp_fallbacks == 1
    assert stepper.stats.planner_failures == 0


def test_keys_name_every_variable_and_row_once(
    qp_ticks: list[tuple[int, FootstepStatus, float, object, object]],
) -> None:
    """Every variable and row of every production problem has a key, no two the same, so
    a problem read through its own keys is itself."""
    for i, _, _, pb, _ in qp_ticks:
        keys = pb.keys()  # type: ignore[attr-defined]
        assert keys is not None, i
        L = pb.layout  # type: ignore[attr-defined]
        assert len(keys.variables) == L.n and len(set(keys.variables)) == L.n, i
        assert len(keys.equalities) == L.n_eq, i
        assert len(keys.inequalities) == L.n_in, i
        assert len(set(keys.inequalities)) == L.n_in, (i, L.n_in - len(set(keys.inequalities)))
        x = pb.x  # type: ignore[attr-defined]
        y, z = np.arange(L.n_eq, dtype=float), np.arange(L.n_in, dtype=float)
        mx, my, mz = map_solution(keys, x, y, z, keys, np.full(L.n, np.nan))
        np.testing.assert_array_equal(mx, x)
        np.testing.assert_array_equal(my, y)
        np.testing.assert_array_equal(mz, z)


def test_a_new_horizon_starts_from_the_mapped_solution(
    qp_ticks: list[tuple[int, FootstepStatus, float, object, object]],
) -> None:
    """When a phase starts, the solve starts from the last solution read through the keys
    (primal and dual): the same optimum as a cold solve (the comparison with a fresh
    problem above covers these ticks too), in fewer proxsuite iterations in total. A start
    can also lead proxsuite astray (seen: 1 of 29 at this tolerance, failed where a cold
    solve converges): such a tick fails (the previous plan kept) and the next starts cold;
    it must stay the exception."""
    assert len(_MAPPED) >= 5, _MAPPED
    cfg = _config().footstep
    by_tick = {i: (status, pb) for i, status, _, pb, _ in qp_ticks}
    iterations = {i: it for i, it in _ITERATIONS}
    mapped_total = cold_total = failed = 0
    for i in _MAPPED:
        status, pb = by_tick[i]
        if status is FootstepStatus.FAILED:
            failed += 1
            continue
        fresh = FootstepSolver(cfg)
        sol = fresh.solve(pb.qp, pb.row_sections)  # type: ignore[attr-defined]
        np.testing.assert_allclose(sol.s, pb.s_of(pb.x), atol=1e-8, err_msg=f"tick {i}")  # type: ignore[attr-defined]
        mapped_total += iterations[i]
        cold_total += fresh.last_iterations
    print(f"mapped starts: {len(_MAPPED)} ({failed} failed), iterations {mapped_total}")
    print(f"cold solves of the same problems: {cold_total} iterations")
    assert failed <= 0.1 * len(_MAPPED), (failed, len(_MAPPED))
    assert mapped_total < 0.8 * cold_total, (mapped_total, cold_total)


def test_a_failed_solve_keeps_the_previous_plan() -> None:
    """After a tick solved with slack the next tick solves again; when that solve fails
    (an iteration cap of 1 from then on) the previous plan's continuation is the plan:
    reported HELD, the failure counted, the reference continuous."""
    cfg = _config()
    stepper = _stepper(cfg)
    previous = None
    for i in range(N_TICKS):
        error = None
        if i in ERRORS:
            p, v = ERRORS[i]
            error = TrunkError(np.array([*p, 0.0]), np.array([*v, 0.0]), i * DT)
        ref = stepper.update(i * DT, error)
        if error is None and stepper.stats.last_qp_status is FootstepStatus.SOLVED_WITH_SLACK:
            previous = ref
            break
    assert previous is not None, "the push must need slack"
    solver = stepper._solver
    failures, held = solver.failures, solver.held_after_failure  # earlier ticks' (tight tolerance)
    solver.set_config(dataclasses.replace(cfg.footstep, elastic_max_iter=1))
    ref = stepper.update((i + 1) * DT, None)
    assert solver.failures == failures + 1 and solver.held_after_failure == held + 1
    assert stepper.stats.last_qp_status is FootstepStatus.HELD
    assert np.all(np.isfinite(ref.com_position))
    # continuous: one tick of the previous plan's motion
    step = np.linalg.norm(ref.com_position - previous.com_position)
    assert step <= np.linalg.norm(previous.com_velocity) * DT * 1.5 + 1e-6, step
