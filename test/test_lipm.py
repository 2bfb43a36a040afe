"""Closed-form LIPM sections (eqs. 2–24) against numerical integration of x'' = w^2 (x - p)."""

from __future__ import annotations

import decimal
import itertools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from reactive_stepping.errors import InvalidInputError, ReactiveSteppingError, SolverError
from reactive_stepping.planning.lipm import (
    GRAVITY,
    P4Method,
    SectionTrajectory,
    compose,
    compose_durations,
    hyperbolic_tails,
    omega_from_height,
    plan_axis,
    prepend_section,
    reduced_section,
    section_height,
    section_matrices,
    solve_p4,
)

OMEGA = math.sqrt(GRAVITY / 0.87)  # [1/s] Talos-like COG height
RTOL = 1e-9  # [-] closed form vs integration


def integrate(traj: SectionTrajectory, t_eval: np.ndarray) -> np.ndarray:
    """Integrate x'' = w^2 (x - p(t)) over the section from its initial COG state."""
    w2 = traj.omega**2
    sol = solve_ivp(
        lambda t, y: [y[1], w2 * (y[0] - traj.zmp_position(t))],
        (0.0, traj.duration),
        list(traj.com_start),
        method="DOP853",
        rtol=1e-13,
        atol=1e-14,
        t_eval=t_eval,
    )
    assert sol.success
    return sol.y


def random_section(rng: np.random.Generator, duration: float) -> SectionTrajectory:
    omega = math.sqrt(GRAVITY / rng.uniform(0.3, 1.2))  # [1/s]
    com = (rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5))  # [m, m/s]
    zmp0 = (rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5))
    zmp1 = (zmp0[0] + rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5))
    p4 = rng.uniform(-1.0, 1.0) / max(duration, 0.1) ** 4  # [m/s^4] fluctuation of ~<1 m
    return SectionTrajectory.from_boundary(duration, omega, com, zmp0, zmp1, p4)


def test_section_closed_form_matches_integration() -> None:
    rng = np.random.default_rng(1)
    durations = np.concatenate([[0.01, 1.5], rng.uniform(0.01, 1.5, size=38)])  # [s]
    for d in durations:
        traj = random_section(rng, float(d))
        t = np.linspace(0.0, d, 25)
        ref = integrate(traj, t)
        pos = np.array([traj.com_position(ti) for ti in t])
        vel = np.array([traj.com_velocity(ti) for ti in t])
        acc = np.array([traj.com_acceleration(ti) for ti in t])
        acc_ref = traj.omega**2 * (ref[0] - np.array([traj.zmp_position(ti) for ti in t]))
        assert np.max(np.abs(pos - ref[0])) <= RTOL * np.max(np.abs(ref[0])), d
        assert np.max(np.abs(vel - ref[1])) <= RTOL * np.max(np.abs(ref[1])), d
        assert np.max(np.abs(acc - acc_ref)) <= RTOL * max(np.max(np.abs(acc_ref)), 1.0), d


def test_eq4_form_and_eqs_7_8() -> None:
    """The evaluated COG equals the printed eq. (4) with V, W of eqs. (7)-(8)."""
    rng = np.random.default_rng(2)
    for d in (0.1, 0.7, 1.3):
        tr = random_section(rng, d)
        P = tr.P
        w = tr.omega
        for tau in np.linspace(0.0, d, 7):
            eq4 = (
                tr.V * math.cosh(w * tau)
                + tr.W * math.sinh(w * tau)
                + (P[0] + 2 / w**2 * P[2] + 24 / w**4 * P[4])
                + (P[1] + 6 / w**2 * P[3]) * tau
                + (P[2] + 12 / w**2 * P[4]) * tau**2
                + P[3] * tau**3
                + P[4] * tau**4
            )
            assert tr.com_position(tau) == pytest.approx(eq4, rel=1e-10, abs=1e-12)
        # ZMP boundary values (eqs. 5, 6 and the end pass point of eq. 14)
        assert tr.zmp_position(0.0) == P[0]
        assert tr.zmp_velocity(0.0) == P[1]


def test_transition_matrices_eq13_and_eq16() -> None:
    rng = np.random.default_rng(3)
    for d in rng.uniform(0.01, 1.5, size=10):
        tr = random_section(rng, float(d))
        sm = section_matrices(d, tr.omega)
        x0 = np.array(tr.com_start)
        p0 = np.array([tr.P[0], tr.P[1]])
        ref = integrate(tr, np.array([d]))[:, -1]
        scale = np.max(np.abs(ref)) + 1.0
        # eq. (13): upper and lower rows
        upper = sm.A11 @ x0 + sm.A12 @ p0 + sm.B11 @ np.array(tr.P[2:4]) + sm.B12 * tr.P[4]
        lower = sm.A22 @ p0 + sm.B21 @ np.array(tr.P[2:4]) + sm.B22 * tr.P[4]
        assert np.allclose(upper, ref, rtol=0, atol=RTOL * scale)
        assert np.allclose(lower, tr.zmp_state(d), rtol=1e-12, atol=1e-12)
        # eq. (15)/(16): P2, P3 eliminated
        p1 = np.array(tr.zmp_state(d))
        reduced = sm.Abar @ x0 + sm.B1bar @ p0 + sm.B2bar @ p1 + sm.Cbar * tr.P[4]
        assert np.allclose(reduced, ref, rtol=0, atol=RTOL * scale)


def test_composition_eq17_matches_chained_integration() -> None:
    rng = np.random.default_rng(4)
    m = 7
    durations = rng.uniform(0.05, 1.0, size=m)
    omegas = np.sqrt(GRAVITY / rng.uniform(0.7, 1.0, size=m))  # eq. (3): height per section
    sections = [section_matrices(d, w) for d, w in zip(durations, omegas, strict=True)]
    comp = compose(sections)
    assert comp.A_hat.shape == (2, 2)
    assert comp.B_hat.shape == (2, 2 * (m + 1))
    assert comp.C_hat.shape == (2, m)
    assert len(comp.phi) == m and np.array_equal(comp.phi[-1], np.eye(2))
    # Phi(j) = Abar_m ... Abar_{j+1}
    for j in range(m):
        prod = np.eye(2)
        for s in sections[j + 1 :]:
            prod = s.Abar @ prod
        assert np.allclose(comp.phi[j], prod, rtol=1e-12, atol=1e-12)
    p_hat = rng.uniform(-0.3, 0.3, size=2 * (m + 1))
    p4 = rng.uniform(-0.5, 0.5, size=m)
    x = np.array([0.05, -0.1])
    state = x.copy()
    for j, d in enumerate(durations):
        tr = SectionTrajectory.from_boundary(
            d, omegas[j], (state[0], state[1]), tuple(p_hat[2 * j : 2 * j + 2]),
            tuple(p_hat[2 * j + 2 : 2 * j + 4]), p4[j],
        )
        state = integrate(tr, np.array([d]))[:, -1]
    predicted = comp.A_hat @ x + comp.B_hat @ p_hat + comp.C_hat @ p4
    assert np.allclose(predicted, state, rtol=0, atol=RTOL * (np.max(np.abs(state)) + 1.0))


@pytest.mark.parametrize("method", [P4Method.FIRST_LAST, P4Method.ALL])
def test_p4_reaches_terminal_condition(method: P4Method) -> None:
    """eq. (24) and eq. (23): integrated section by section, the plan ends at rest over p_{m+1}."""
    rng = np.random.default_rng(5)
    durations = [0.35, 0.1, 0.7, 0.1, 0.7, 0.1, 0.7]  # [s]
    omegas = [OMEGA] * len(durations)
    p_hat = np.zeros(2 * (len(durations) + 1))
    p_hat[0::2] = np.cumsum(rng.uniform(0.0, 0.12, size=len(durations) + 1))
    x_end = (p_hat[-2], 0.0)
    trajs, p4, comp = plan_axis(durations, omegas, (0.02, 0.3), list(p_hat), x_end, method)
    if method is P4Method.FIRST_LAST:
        assert all(v == 0.0 for v in p4[1:-1]) and p4[0] != 0.0 and p4[-1] != 0.0
    else:
        assert np.allclose(p4, np.linalg.pinv(comp.C_hat) @ np.array(
            comp.residual(x_end, (0.02, 0.3), list(p_hat))), rtol=1e-9, atol=1e-12)
    state = np.array([0.02, 0.3])
    for tr in trajs:
        assert np.allclose(state, tr.com_start, atol=1e-9)
        integ = SectionTrajectory(tr.duration, tr.omega, (state[0], state[1]), tr.P)
        state = integrate(integ, np.array([tr.duration]))[:, -1]
    assert state == pytest.approx(np.array(x_end), abs=1e-9)
    # ZMP position and velocity continuous at every boundary, and at the pass points
    for j, (a, b) in enumerate(itertools.pairwise(trajs)):
        assert a.zmp_state(a.duration) == pytest.approx(b.zmp_state(0.0), abs=1e-10)
        assert a.com_state(a.duration) == pytest.approx(b.com_start, abs=1e-12)
        assert b.P[0] == pytest.approx(p_hat[2 * (j + 1)], abs=1e-12)


def test_hyperbolic_tails_branches_agree() -> None:
    for x in (1.0 - 1e-12, 1.0 + 1e-12, -1.0 + 1e-12):
        series = hyperbolic_tails(x * (1.0 - 1e-15))
        direct = hyperbolic_tails(x * (1.0 + 1e-15))
        assert np.allclose(series, direct, rtol=1e-9, atol=0)
    # leading terms for small x
    x = 1e-3
    _, _, _, cm2, cm4, _, sm3 = hyperbolic_tails(x)
    assert cm4 == pytest.approx(x**6 / 720, rel=1e-6)
    assert sm3 == pytest.approx(x**5 / 120, rel=1e-6)
    assert cm2 == pytest.approx(x**4 / 24, rel=1e-6)


def _exact_tails(x: float) -> list[float]:
    """The same remainders summed in 60-digit decimal arithmetic."""
    with decimal.localcontext() as ctx:
        ctx.prec = 60
        xd = decimal.Decimal(x)
        terms = [xd**n / math.factorial(n) for n in range(80)]
        even = [sum(terms[n] for n in range(k, 80, 2)) for k in (0, 2, 4, 6)]
        odd = [sum(terms[n] for n in range(k, 80, 2)) for k in (1, 3, 5)]
        return [float(v) for v in (even[0], odd[0], even[1], even[2], even[3], odd[1], odd[2])]


@pytest.mark.parametrize("x", [1e-6, 1e-3, 0.05, 0.3, 0.999, 1.0, 1.7, 4.0])
def test_hyperbolic_tails_accurate(x: float) -> None:
    """cm1, cm2, cm4, sm1, sm3 to (near) double precision on both branches."""
    got = hyperbolic_tails(x)
    want = _exact_tails(x)
    rtol = 1e-15 if x < 1.0 else 1e-12  # the direct branch cancels a little
    for g, w in zip(got, want, strict=True):
        assert g == pytest.approx(w, rel=rtol, abs=0.0)


def test_section_height_is_average_eq3() -> None:
    assert section_height(0.87, 0.83) == pytest.approx(0.85)
    assert omega_from_height(0.87) == pytest.approx(math.sqrt(GRAVITY / 0.87))


@pytest.mark.parametrize("duration", [0.0, -0.1, math.nan, math.inf])
def test_bad_duration_raises(duration: float) -> None:
    with pytest.raises(InvalidInputError, match="duration") as err:
        section_matrices(duration, OMEGA)
    assert repr(duration) in str(err.value)


@pytest.mark.parametrize("height", [0.0, -0.87, math.nan])
def test_bad_com_height_raises(height: float) -> None:
    with pytest.raises(InvalidInputError, match="com_height") as err:
        omega_from_height(height)
    assert repr(height) in str(err.value)


def test_bad_axis_inputs_raise() -> None:
    with pytest.raises(InvalidInputError, match=r"durations\[1\]"):
        plan_axis([0.1, -0.2], [OMEGA] * 2, (0.0, 0.0), [0.0] * 6, (0.0, 0.0))
    with pytest.raises(InvalidInputError, match="com_start"):
        plan_axis([0.1, 0.2], [OMEGA] * 2, (math.nan, 0.0), [0.0] * 6, (0.0, 0.0))
    with pytest.raises(InvalidInputError, match="omega"):
        section_matrices(0.1, 0.0)
    one = compose([section_matrices(0.5, OMEGA)])
    with pytest.raises(SolverError, match="m >= 2"):
        solve_p4(one, (0.1, 0.0), P4Method.FIRST_LAST)
    assert issubclass(SolverError, ReactiveSteppingError)


@pytest.mark.parametrize("method", [P4Method.FIRST_LAST, P4Method.ALL])
def test_p4_with_a_fixed_first_section(method: P4Method) -> None:
    """A short first section keeps its quartic: C_hat P4 = r still holds, P4_1 = q."""
    durations = [0.004, 0.1, 0.7, 0.1, 0.7]  # [s]
    comp = compose([section_matrices(d, OMEGA) for d in durations])
    r = (0.03, -0.02)
    q = 0.7  # [m/s^4]
    p4 = solve_p4(comp, r, method, fixed=[q])
    assert p4[0] == q
    assert comp.C_hat @ np.array(p4) == pytest.approx(np.array(r), rel=1e-9, abs=1e-12)
    if method is P4Method.FIRST_LAST:
        assert p4[2:4] == [0.0, 0.0]  # eq. (24) on sections 2 and m


def test_prepend_section_equals_full_composition() -> None:
    durations = (0.37, 0.1, 0.7, 0.1, 0.7)  # [s]
    full = compose([section_matrices(d, OMEGA) for d in durations])
    tail, _ = compose_durations(durations[1:], OMEGA)
    fast = prepend_section(reduced_section(durations[0], OMEGA), tail)
    assert np.allclose(fast.A_hat, full.A_hat, rtol=1e-14, atol=0)
    assert np.allclose(fast.B_hat, full.B_hat, rtol=1e-13, atol=1e-13)
    assert np.allclose(fast.C_hat, full.C_hat, rtol=1e-13, atol=1e-16)
    for a, b in zip(fast.phi, full.phi, strict=True):
        assert np.allclose(a, b, rtol=1e-14, atol=0)
