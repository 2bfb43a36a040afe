"""Online step timing (planning/step_timing.py) on the ideal LIPM: nominal, early landing,
convergence.

The plant here is the model of the decision itself (point-mass LIPM, ZMP held in the
stance sole, instantaneous double support): ξ(t + h) = p + (ξ − p) e^{ω h} (T2). The
swing foot is a real :class:`SwingTrajectory`, retargeted and retimed every tick, so
the swing-speed bounds of the decision are the ones the swing can follow.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import minimize

from reactive_stepping.errors import ConfigError, InvalidInputError
from reactive_stepping.planning.step_timing import (
    ReachBox,
    StepTimingConfig,
    SwingAxes,
    TimingDecision,
    _box_qp_2,
    contraction_factor,
    decide_step_timing,
    next_single_support,
    periodic_dcm_offset,
)
from reactive_stepping.planning.swing import SwingConfig, SwingTrajectory

OMEGA = math.sqrt(9.81 / 0.87)  # [1/s] gait.com_height 0.87 m
T_NOM = 0.7  # [s] nominal single support
WIDTH = 0.17  # [m] gait.step_width
DT = 0.005  # [s] control period
SOLE = (0.105, 0.065)  # [m] half sole (0.21 x 0.13)
SWING = SwingConfig()
CFG = StepTimingConfig(enabled=True)
FIXED = dataclasses.replace(CFG, min_single_support=T_NOM)  # the paper's fixed timing
DIVERGED = 1.0  # [m] a DCM-offset error this large is a fall


def reach(lateral_sign: float) -> ReachBox:
    """footstep defaults: 0.4 m forward, 0.3 m back, separation 0.14 .. 0.37 m."""
    return ReachBox.for_swing(lateral_sign, 0.4, 0.3, 0.14, WIDTH + 0.2)


@dataclasses.dataclass
class Run:
    errors: list[float]  # ‖b − b_nom‖ at each landing [m]
    durations: list[float]  # single supports [s]
    steps: list[np.ndarray]  # landing − stance [m]
    decisions: int


def periodic_dcm(stance: np.ndarray, step: np.ndarray, elapsed: float) -> np.ndarray:
    """ξ of the periodic nominal gait ``elapsed`` [s] after lift-off (T2, T3)."""
    b_nom = periodic_dcm_offset(step, T_NOM, OMEGA)
    xi_land = stance + step + b_nom
    return stance + (xi_land - stance) * math.exp(-OMEGA * (T_NOM - elapsed))


def simulate(
    dv: tuple[float, float],
    push_time: float,
    cfg: StepTimingConfig = CFG,
    n_steps: int = 10,
    step_length: float = 0.0,
    next_supports: bool = False,
) -> Run:
    """Stepping (in place or walking) on the ideal LIPM with a push ``dv`` [m/s]
    ``push_time`` [s] after the first lift-off; the decision runs every tick. With
    ``next_supports`` the next swing lasts the (T10) duration from the last decision's
    DCM offset (else T_nom)."""
    feet = {1.0: np.array([0.0, 0.5 * WIDTH]), -1.0: np.array([0.0, -0.5 * WIDTH])}
    sign = 1.0  # the left foot swings first
    xi = periodic_dcm(feet[-sign], np.array([step_length, sign * WIDTH]), 0.0)
    run = Run([], [], [], 0)
    pushed = False
    planned = T_NOM
    for k in range(n_steps):
        stance = feet[-sign]
        step = np.array([step_length, sign * WIDTH])
        u_nom = stance + step
        b_nom = periodic_dcm_offset(step, T_NOM, OMEGA)
        swing = SwingTrajectory.plan(
            np.r_[feet[sign], 0.0], 0.0, np.r_[u_nom, 0.0], 0.0, 0.0, planned, SWING
        )
        t = 0.0
        while t < swing.t_end - 1e-9:
            if k == 0 and not pushed and t >= push_time - 1e-9:
                xi = xi + np.asarray(dv) / OMEGA  # instantaneous velocity change: ξ += Δv/ω
                pushed = True
            s = swing.evaluate(t)
            d = decide_step_timing(
                dcm_in_world=xi,
                stance_zmp_in_world=stance,
                stance_in_world=stance,
                stance_yaw=0.0,
                elapsed=t,
                nominal_single_support=T_NOM,
                nominal_footstep_in_world=u_nom,
                nominal_dcm_offset=b_nom,
                reach=reach(sign),
                swing_axes=SwingAxes(s.position[:2], s.velocity[:2], s.acceleration[:2]),
                swing=SWING,
                omega=OMEGA,
                config=cfg,
                sole_half_extents=SOLE,
                earliest_remaining=swing.earliest_landing(t) - t,
                latest_single_support=swing.t_end,
            )
            run.decisions += 1
            swing = swing.retarget(t, np.r_[d.footstep_in_world, 0.0], 0.0)
            if d.single_support < swing.t_end - cfg.retime_tolerance:
                swing = swing.retime(t, d.single_support)
            h = min(DT, swing.t_end - t)
            z = d.zmp_in_world
            xi = z + (xi - z) * math.exp(OMEGA * h)  # (T2)
            t += h
        u = np.array(swing.target_position[:2])
        if next_supports:
            planned = next_single_support(
                dcm_offset=xi - u,
                stance_yaw=0.0,
                nominal_step_in_stance=(step_length, -sign * WIDTH),
                reach=reach(-sign),
                omega=OMEGA,
                nominal_single_support=T_NOM,
                config=cfg,
            )
        run.errors.append(float(np.linalg.norm(xi - u - b_nom)))
        run.durations.append(swing.t_end)
        run.steps.append(u - stance)
        if run.errors[-1] > DIVERGED:
            break
        feet[sign] = u
        sign = -sign
    return run


def converged(run: Run, step_length: float = 0.0) -> bool:
    if len(run.errors) < 4 or run.errors[-1] > 1e-5:
        return False
    last = run.steps[-1]
    return (
        all(abs(d - T_NOM) < 1e-9 for d in run.durations[-3:])
        and abs(last[0] - step_length) < 1e-4
        and abs(abs(last[1]) - WIDTH) < 1e-4
    )


# ---------------------------------------------------------------- no push: nominal
@pytest.mark.parametrize("step_length", [0.0, 0.2])
@pytest.mark.parametrize("elapsed", [0.0, 0.1, 0.35, 0.6])
def test_no_push_gives_nominal_timing_and_footstep(step_length: float, elapsed: float) -> None:
    stance = np.array([0.3, -0.5 * WIDTH])
    step = np.array([step_length, WIDTH])
    u_nom = stance + step
    xi = periodic_dcm(stance, step, elapsed)
    swing = SwingTrajectory.plan(
        np.r_[stance + np.array([-step_length, WIDTH]), 0.0],
        0.0,
        np.r_[u_nom, 0.0],
        0.0,
        0.0,
        T_NOM,
        SWING,
    )
    s = swing.evaluate(elapsed)
    d = decide_step_timing(
        dcm_in_world=xi,
        stance_zmp_in_world=stance,
        stance_in_world=stance,
        stance_yaw=0.0,
        elapsed=elapsed,
        nominal_single_support=T_NOM,
        nominal_footstep_in_world=u_nom,
        nominal_dcm_offset=periodic_dcm_offset(step, T_NOM, OMEGA),
        reach=reach(1.0),
        swing_axes=SwingAxes(s.position[:2], s.velocity[:2], s.acceleration[:2]),
        swing=SWING,
        omega=OMEGA,
        config=CFG,
        sole_half_extents=SOLE,
        earliest_remaining=swing.earliest_landing(elapsed) - elapsed,
        latest_single_support=T_NOM,
    )
    assert d.nominal and d.single_support == pytest.approx(T_NOM, abs=1e-12)
    np.testing.assert_allclose(d.footstep_in_world, u_nom, atol=1e-9)
    np.testing.assert_allclose(d.zmp_in_world, stance, atol=1e-9)
    assert d.cost == pytest.approx(0.0, abs=1e-12)


def test_undisturbed_stepping_stays_nominal() -> None:
    run = simulate((0.0, 0.0), 0.3, n_steps=4)
    assert max(run.errors) < 1e-9
    assert run.durations == pytest.approx([T_NOM] * 4, abs=1e-9)


# ------------------------------------------------------ a push that needs an early landing
def _pushed_decision(
    cfg: StepTimingConfig, dv: np.ndarray, elapsed: float, earliest: float = 0.0
) -> TimingDecision:
    stance = np.array([0.0, -0.5 * WIDTH])
    step = np.array([0.0, WIDTH])
    xi = periodic_dcm(stance, step, elapsed) + dv / OMEGA
    return decide_step_timing(
        dcm_in_world=xi,
        stance_zmp_in_world=stance,
        stance_in_world=stance,
        stance_yaw=0.0,
        elapsed=elapsed,
        nominal_single_support=T_NOM,
        nominal_footstep_in_world=stance + step,
        nominal_dcm_offset=periodic_dcm_offset(step, T_NOM, OMEGA),
        reach=reach(1.0),
        swing_axes=SwingAxes.at_rest(stance + step),
        swing=SWING,
        omega=OMEGA,
        config=cfg,
        sole_half_extents=SOLE,
        earliest_remaining=earliest,
        latest_single_support=T_NOM,
    )


# [m/s] pushes at mid-swing between the largest the fixed timing recovers (0.81, 0.42,
# 0.69, 0.26 m/s: front, left = swing side, back, right = stance side) and the largest
# the online timing recovers (0.94, 0.74, 0.90, 0.43 m/s), bisection with simulate().
BEYOND_FIXED = [(0.0, 0.87), (90.0, 0.6), (180.0, 0.8), (270.0, 0.35)]


@pytest.mark.parametrize(("azimuth_deg", "mag"), BEYOND_FIXED[:3])  # stance side: see below
def test_push_that_needs_an_early_landing_gets_one(azimuth_deg: float, mag: float) -> None:
    a = math.radians(azimuth_deg)
    dv = mag * np.array([math.cos(a), math.sin(a)])  # [m/s] at mid-swing
    elapsed = 0.35
    adaptive = _pushed_decision(CFG, dv, elapsed)
    fixed = _pushed_decision(FIXED, dv, elapsed)
    assert adaptive.single_support < T_NOM - 0.05
    assert fixed.single_support == pytest.approx(T_NOM)
    b_nom = periodic_dcm_offset(np.array([0.0, WIDTH]), T_NOM, OMEGA)
    err_adaptive = float(np.linalg.norm(adaptive.dcm_offset - b_nom))
    err_fixed = float(np.linalg.norm(fixed.dcm_offset - b_nom))
    assert err_adaptive < err_fixed
    # Closed-form check (T2): the DCM at the chosen landing, from the chosen ZMP, minus
    # the new foot is the reported offset, and the new foot is inside the reach box.
    stance = np.array([0.0, -0.5 * WIDTH])
    xi = periodic_dcm(stance, np.array([0.0, WIDTH]), elapsed) + dv / OMEGA
    z = adaptive.zmp_in_world
    xi_land = z + (xi - z) * math.exp(OMEGA * (adaptive.single_support - elapsed))
    np.testing.assert_allclose(
        xi_land - adaptive.footstep_in_world, adaptive.dcm_offset, atol=1e-12
    )
    lo, hi = reach(1.0).world_bounds(stance, 0.0)
    assert np.all(adaptive.footstep_in_world >= lo - 1e-12)
    assert np.all(adaptive.footstep_in_world <= hi + 1e-12)
    assert np.all(np.abs(z - stance) <= np.array(SOLE) + 1e-12)


def test_landing_time_respects_bounds() -> None:
    d = _pushed_decision(CFG, np.array([1.5, 0.0]), 0.35)
    assert CFG.min_single_support - 1e-12 <= d.single_support <= T_NOM
    late = _pushed_decision(CFG, np.array([1.5, 0.0]), 0.69, 0.02)  # nothing left to shorten
    assert late.single_support == pytest.approx(T_NOM, abs=1e-9)


# ------------------------------------------------------------------ exactness of (T7)
def test_box_qp_is_exact_against_a_general_solver() -> None:
    rng = np.random.default_rng(3)
    ws, wd, wp = 1.0, 1000.0, 1.0
    for _ in range(60):
        c, k, un, pn = rng.normal(size=4) * (0.3, 5.0, 0.2, 0.1)
        k = abs(k)
        u_lo, p_lo = rng.normal(size=2) * 0.2
        u_hi, p_hi = u_lo + rng.uniform(0.0, 0.5), p_lo + rng.uniform(0.0, 0.2)
        u, p = _box_qp_2(
            np.array([[c]]),
            np.array([[k]]),
            np.array([un]),
            np.array([pn]),
            np.array([[u_lo]]),
            np.array([[u_hi]]),
            np.array([[p_lo]]),
            np.array([[p_hi]]),
            ws,
            wd,
            wp,
        )

        def f(x: np.ndarray, c: float = c, k: float = k, un: float = un, pn: float = pn) -> float:
            return float(
                ws * (x[0] - un) ** 2 + wd * (c - x[0] - k * x[1]) ** 2 + wp * (x[1] - pn) ** 2
            )

        ref = min(
            (
                minimize(
                    f,
                    x0,
                    bounds=[(u_lo, u_hi), (p_lo, p_hi)],
                    method="L-BFGS-B",
                    options={"ftol": 1e-15, "gtol": 1e-12},
                )
                for x0 in ([u_lo, p_lo], [u_hi, p_hi], [0.5 * (u_lo + u_hi), 0.5 * (p_lo + p_hi)])
            ),
            key=lambda r: r.fun,
        )
        ours = f(np.array([u[0, 0], p[0, 0]]))
        assert u_lo - 1e-12 <= u[0, 0] <= u_hi + 1e-12 and p_lo - 1e-12 <= p[0, 0] <= p_hi + 1e-12
        assert ours <= ref.fun + 1e-9 * max(1.0, abs(ref.fun))


def test_box_qp_over_candidates_equals_the_cheapest_of_interior_and_edges() -> None:
    """The decision's shapes (candidates x axes, k a column): the partial minimisation of
    (T7) against the other exact method, the cheapest feasible of the interior point and
    the four edge minimisers, over random weights and boxes, many with an active bound."""
    rng = np.random.default_rng(7)
    n = 90  # [-] candidate landing times
    for _ in range(40):
        ws, wd, wp = 10.0 ** rng.uniform(-2.0, 3.0, size=3)
        c = rng.normal(size=(n, 2)) * 0.3
        k = rng.uniform(0.0, 6.0, size=(n, 1))
        un, pn = rng.normal(size=2) * 0.2, rng.normal(size=2) * 0.1
        u_lo = rng.normal(size=(n, 2)) * 0.2
        u_hi = u_lo + rng.uniform(0.0, 0.4, size=(n, 2))
        p_lo, p_hi = pn - rng.uniform(0.0, 0.1, size=2), pn + rng.uniform(0.0, 0.1, size=2)
        u, p = _box_qp_2(c, k, un, pn, u_lo, u_hi, p_lo, p_hi, ws, wd, wp)
        weights = (ws, wd, wp)
        a12, a22 = wd * k, wd * k * k + wp
        det = (ws + wd) * a22 - a12 * a12
        r1, r2 = ws * un + wd * c, a12 * c + wp * pn
        u0, p0 = (a22 * r1 - a12 * r2) / det, ((ws + wd) * r2 - a12 * r1) / det
        candidates = [(u0, p0)]
        for ub in (u_lo, u_hi):  # u on an edge: p minimises f(ub, .) over its interval
            candidates.append((ub, np.clip((a12 * (c - ub) + wp * pn) / a22, p_lo, p_hi)))
        for pb in (p_lo + 0.0 * c, p_hi + 0.0 * c):  # p on an edge
            candidates.append((np.clip((ws * un + wd * (c - k * pb)) / (ws + wd), u_lo, u_hi), pb))
        costs = np.stack([_box_cost(uu, pp, c, k, un, pn, weights) for uu, pp in candidates])
        inside = (u0 >= u_lo) & (u0 <= u_hi) & (p0 >= p_lo) & (p0 <= p_hi)
        costs[0][~inside] = np.inf
        best = costs.min(axis=0)
        assert np.all((u >= u_lo - 1e-12) & (u <= u_hi + 1e-12))
        assert np.all((p >= p_lo - 1e-12) & (p <= p_hi + 1e-12))
        ours = _box_cost(u, p, c, k, un, pn, weights)
        np.testing.assert_allclose(ours, best, rtol=1e-9, atol=1e-12)


def _box_cost(
    u: np.ndarray,
    p: np.ndarray,
    c: np.ndarray,
    k: np.ndarray,
    u_nom: np.ndarray,
    p_nom: np.ndarray,
    weights: tuple[float, float, float],
) -> np.ndarray:
    """f of (T7) element-wise."""
    ws, wd, wp = weights
    return ws * (u - u_nom) ** 2 + wd * (c - u - k * p) ** 2 + wp * (p - p_nom) ** 2


# --------------------------------------------------------------------------- convergence
def test_weights_satisfy_the_contraction_condition() -> None:
    rho = contraction_factor(CFG, T_NOM, OMEGA)
    assert rho < 1.0  # w_dcm / w_step > tau_nom^2 - 1 (T9)
    weak = dataclasses.replace(CFG, weight_dcm=10.0)
    assert contraction_factor(weak, T_NOM, OMEGA) > 1.0


@pytest.mark.slow
@pytest.mark.parametrize("step_length", [0.0, 0.2])
def test_recovery_converges_for_random_pushes_within_the_viable_set(step_length: float) -> None:
    rng = np.random.default_rng(13)
    for _ in range(12):
        a = rng.uniform(0.0, 2.0 * math.pi)
        mag = rng.uniform(0.05, 0.3)  # [m/s] inside the envelope in every direction
        push_time = rng.uniform(0.05, 0.65)  # [s] from the start to the end of the swing
        run = simulate((mag * math.cos(a), mag * math.sin(a)), push_time, step_length=step_length)
        assert converged(run, step_length), (a, mag, push_time, run.errors, run.durations)
        # No divergent sequence: from the second landing on the error does not grow.
        assert all(b <= a_ + 1e-6 for a_, b in zip(run.errors[1:], run.errors[2:], strict=False))


def test_error_contracts_by_rho_inside_the_viable_set() -> None:
    rho = contraction_factor(CFG, T_NOM, OMEGA)
    run = simulate((0.12, 0.05), 0.3, n_steps=6)
    for e0, e1 in zip(run.errors, run.errors[1:], strict=False):
        assert e1 <= rho * e0 + 1e-6


# Toward the stance side the one-step decision keeps the nominal landing at the push
# tick (its cost sees only the next landing) and lands the following steps early.
@pytest.mark.parametrize(("azimuth_deg", "mag"), BEYOND_FIXED)
def test_online_timing_recovers_pushes_that_fixed_timing_cannot(
    azimuth_deg: float, mag: float
) -> None:
    a = math.radians(azimuth_deg)
    dv = (mag * math.cos(a), mag * math.sin(a))
    assert converged(simulate(dv, 0.35))
    assert not converged(simulate(dv, 0.35, cfg=FIXED))


# ------------------------------------------------- following single supports online (T10)
@pytest.mark.parametrize("step_length", [0.0, 0.2])
def test_next_support_is_nominal_without_a_push(step_length: float) -> None:
    for sign in (1.0, -1.0):  # the next foot swings on side `sign` of the new stance
        step = np.array([step_length, sign * WIDTH])
        b_nom = periodic_dcm_offset(-step * np.array([-1.0, 1.0]), T_NOM, OMEGA)  # landing
        d = next_single_support(
            dcm_offset=b_nom,
            stance_yaw=0.0,
            nominal_step_in_stance=(step_length, sign * WIDTH),
            reach=reach(sign),
            omega=OMEGA,
            nominal_single_support=T_NOM,
            config=CFG,
        )
        assert d == pytest.approx(T_NOM, abs=1e-12)


def test_a_pushed_offset_gets_the_longest_support_the_next_step_can_catch() -> None:
    sign = -1.0  # the right foot swings next, from a left stance
    nominal = (0.0, sign * WIDTH)
    b_nom = periodic_dcm_offset(np.array([0.0, -sign * WIDTH]), T_NOM, OMEGA)
    durations = []
    for dy in (0.0, 0.05, 0.1, 0.2):  # [m] DCM offset beyond the nominal, outward (right)
        b = b_nom + np.array([0.0, sign * dy])
        d = next_single_support(
            dcm_offset=b,
            stance_yaw=0.0,
            nominal_step_in_stance=nominal,
            reach=reach(sign),
            omega=OMEGA,
            nominal_single_support=T_NOM,
            config=CFG,
        )
        durations.append(d)
        assert CFG.min_single_support - 1e-12 <= d <= T_NOM + 1e-12
        tau = math.exp(OMEGA * d)
        target = periodic_dcm_offset(np.array(nominal), T_NOM, OMEGA)  # the nominal gait's
        need = b * tau - target
        if d > CFG.min_single_support + 1e-9:  # caught in one step, inside the fraction
            assert abs(need[1] - nominal[1]) <= CFG.reach_fraction * 0.2 + 1e-9, (dy, d)
            # one tick longer and it would not be
            t2 = d + CFG.time_resolution
            if t2 <= T_NOM:
                tau2 = math.exp(OMEGA * t2)
                need2 = b * tau2 - target
                assert abs(need2[1] - nominal[1]) > CFG.reach_fraction * 0.2 - 1e-9
    assert durations[0] == pytest.approx(T_NOM)
    assert all(b <= a for a, b in zip(durations, durations[1:], strict=False))  # noqa: RUF007
    assert durations[-1] < T_NOM - 0.2


# On the ideal LIPM the one-step decision already catches these pushes (bisection with
# simulate(): 0.94 / 0.74 / 0.91 / 0.44 m/s front / swing side / back / stance side,
# the same with and without T10); T10 must keep that, shorten the supports while the
# error is large and return to the nominal timing (convergence, T9).
@pytest.mark.parametrize(("azimuth_deg", "mag"), [(0.0, 0.8), (90.0, 0.6), (180.0, 0.8)])
def test_following_supports_chosen_online_shorten_then_return_to_nominal(
    azimuth_deg: float, mag: float
) -> None:
    a = math.radians(azimuth_deg)
    dv = (mag * math.cos(a), mag * math.sin(a))
    run = simulate(dv, 0.35, n_steps=10, next_supports=True)
    assert converged(run), (run.errors, run.durations)
    assert min(run.durations[1:]) < T_NOM - 0.1  # a following support chosen shorter
    undisturbed = simulate((0.0, 0.0), 0.35, n_steps=4, next_supports=True)
    assert undisturbed.durations == pytest.approx([T_NOM] * 4, abs=1e-9)


# ------------------------------------------------------------------------------ inputs
def test_invalid_inputs_are_refused() -> None:
    with pytest.raises(InvalidInputError):
        _pushed_decision(CFG, np.array([math.nan, 0.0]), 0.3)
    with pytest.raises(InvalidInputError):
        periodic_dcm_offset(np.zeros(2), 0.0, OMEGA)
    with pytest.raises(ConfigError):
        dataclasses.replace(CFG, min_single_support=0.8, max_single_support=0.7).check()
