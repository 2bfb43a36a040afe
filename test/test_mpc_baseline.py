"""The Herdt-style MPC baseline of ``reactive-stepping bench``: model, QP, closed-loop walk."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import qpsolvers

from reactive_stepping.bench import mpc_baseline
from reactive_stepping.bench.mpc_baseline import (
    N_FOOTSTEPS,
    HerdtMpc,
    HerdtMpcConfig,
    Walk,
    prediction_matrices,
    support_selection,
    velocity_reference,
)
from reactive_stepping.types import Side

WALK_SAMPLES = 300  # 30 s of walking at T = 0.1 s


@pytest.fixture(scope="module")
def mpc() -> HerdtMpc:
    return HerdtMpc()


def _rollout(cfg: HerdtMpcConfig, com: np.ndarray, jerks: np.ndarray) -> tuple[np.ndarray, ...]:
    """ZMP and velocity of samples 1..N by stepping the jerk-controlled cart-table model."""
    T = cfg.sample_period
    A = np.array([[1.0, T, T**2 / 2], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    B = np.array([T**3 / 6, T**2 / 2, T])
    zmp, vel = [], []
    c = com.copy()
    for j in jerks:
        c = A @ c + B * j
        zmp.append(c[0] - cfg.com_height / cfg.gravity * c[2])
        vel.append(c[1])
    return np.array(zmp), np.array(vel)


def test_condensed_predictions_equal_rollout_of_the_model() -> None:
    cfg = HerdtMpcConfig()
    P = prediction_matrices(cfg)
    rng = np.random.default_rng(0)
    for _ in range(10):
        com, jerks = rng.normal(size=3), rng.normal(size=cfg.horizon)
        zmp, vel = _rollout(cfg, com, jerks)
        np.testing.assert_allclose(P["Pzs"] @ com + P["Pzu"] @ jerks, zmp, atol=1e-12)
        np.testing.assert_allclose(P["Pvs"] @ com + P["Pvu"] @ jerks, vel, atol=1e-12)


def test_qp_cost_and_constraints_are_herdts_problem(mpc: HerdtMpc) -> None:
    """1/2 s'Hs + g's equals the Herdt cost up to a constant; C s gives ZMP-in-foot and steps."""
    cfg = mpc.cfg
    N, na = cfg.horizon, mpc.n_axis
    rng = np.random.default_rng(1)
    com_rel = rng.normal(scale=0.1, size=(3, 2))
    vref = np.array([0.25, -0.05])
    for swing, phase in ((Side.LEFT, 0), (Side.RIGHT, 3), (Side.LEFT, 7)):
        H, g, C, lo, up = mpc.problem(com_rel, vref, swing, phase)
        UL = support_selection(cfg, phase)

        def herdt_cost(s: np.ndarray, UL: np.ndarray = UL) -> float:
            total = 0.0
            for axis in range(2):
                jerk = s[axis * na : axis * na + N]
                steps = s[axis * na + N : (axis + 1) * na]
                zmp, vel = _rollout(cfg, com_rel[:, axis], jerk)
                total += 0.5 * cfg.weight_jerk * jerk @ jerk
                total += 0.5 * cfg.weight_velocity * np.sum((vel - vref[axis]) ** 2)
                total += 0.5 * cfg.weight_zmp * np.sum((zmp - UL @ steps) ** 2)
                total += 0.5 * mpc_baseline.STEP_REGULARIZATION * steps @ steps
            return total

        s0, s1 = rng.normal(size=(2, mpc.n))
        qp_diff = 0.5 * s1 @ H @ s1 + g @ s1 - (0.5 * s0 @ H @ s0 + g @ s0)
        assert qp_diff == pytest.approx(herdt_cost(s1) - herdt_cost(s0), rel=1e-9)
        # constraint rows: ZMP minus its support foot, then the step vectors
        s = s1
        Cs = C @ s
        for axis in range(2):
            jerk = s[axis * na : axis * na + N]
            steps = s[axis * na + N : (axis + 1) * na]
            zmp, _ = _rollout(cfg, com_rel[:, axis], jerk)
            half = (cfg.foot_half_length, cfg.foot_half_width)[axis]
            rows = slice(axis * na, axis * na + N)
            np.testing.assert_allclose(Cs[rows] - up[rows], zmp - UL @ steps - half, atol=1e-12)
            np.testing.assert_allclose(Cs[rows] - lo[rows], zmp - UL @ steps + half, atol=1e-12)
            np.testing.assert_allclose(Cs[axis * na + N : (axis + 1) * na], steps)
        # lateral windows: the swing foot lands on its own side of the support foot
        first_y = lo[na + N], up[na + N]
        if swing is Side.LEFT:
            assert first_y == (cfg.step_width_min, cfg.step_width_max)
        else:
            assert first_y == (-cfg.step_width_max, -cfg.step_width_min)


def test_proxsuite_agrees_with_daqp_and_kkt_holds() -> None:
    """Along a walk (bounds active), proxsuite's warm-started solution equals daqp's."""
    assert "daqp" in qpsolvers.available_solvers, "pip install daqp (requirements-dev.txt)"
    mpc = HerdtMpc()
    walk = Walk(mpc)
    checked = 0
    active_seen = 0
    for k in range(60):
        st = walk.state
        com_rel = st.com.copy()
        com_rel[0] -= st.support_foot
        vref = velocity_reference(k * mpc.cfg.sample_period)
        H, g, C, lo, up = (
            a.copy() for a in mpc.problem(com_rel, vref, st.support_side.other, st.phase)
        )
        sol = walk.solve(vref).copy()
        if k % 5 == 0 or k >= 40:
            x, z = (a.copy() for a in mpc.results())
            ref = qpsolvers.solve_qp(
                H, g, G=np.vstack([C, -C]), h=np.concatenate([up, -lo]), solver="daqp"
            )
            assert ref is not None
            # proxsuite stops at a dual residual of eps_abs = 1e-6 while the jerk directions
            # have a curvature of only weight_jerk = 1e-4, so jerks agree to ~1e-2 m/s^3
            # (1e-6 m over one sample); footholds and the objective agree tightly.
            delta = sol - ref
            N, na = mpc.cfg.horizon, mpc.n_axis
            steps = np.r_[N : N + N_FOOTSTEPS, na + N : na + N + N_FOOTSTEPS]
            assert np.max(np.abs(delta[steps])) <= 1e-4  # [m]
            assert np.max(np.abs(delta)) <= 2e-2  # [m/s^3]
            assert float(np.sqrt(delta @ H @ delta)) <= 1e-3
            obj = 0.5 * sol @ H @ sol + g @ sol
            obj_ref = 0.5 * ref @ H @ ref + g @ ref
            assert abs(obj - obj_ref) <= 1e-5
            Cx = C @ x
            scale = max(1.0, float(np.max(np.abs(g))))
            assert np.max(np.abs(H @ x + g + C.T @ z)) <= 1e-5 * scale  # stationarity
            assert np.max(Cx - up) <= 1e-5 and np.max(lo - Cx) <= 1e-5  # primal feasibility
            # complementarity: z > 0 only on active upper bounds, z < 0 on active lower bounds
            assert np.max(np.abs(np.maximum(z, 0.0) * (up - Cx))) <= 1e-5
            assert np.max(np.abs(np.minimum(z, 0.0) * (Cx - lo))) <= 1e-5
            active_seen += int(np.sum(np.abs(z) > 1e-6))
            checked += 1
        walk.advance(sol)
    assert checked >= 20 and active_seen > 0


def test_closed_loop_walk_keeps_zmp_in_the_feet_and_tracks_velocity() -> None:
    mpc = HerdtMpc()
    cfg = mpc.cfg
    walk = Walk(mpc)
    T = cfg.sample_period
    half = np.array([cfg.foot_half_length, cfg.foot_half_width])
    velocities, feet = [], [(walk.state.support_side, walk.state.support_foot.copy())]
    for k in range(WALK_SAMPLES):
        sol = walk.solve(velocity_reference(k * T))
        walk.advance(sol)
        st = walk.state
        assert np.all(np.isfinite(st.com))
        # Herdt constrains the ZMP at every sample inside the support foot
        assert np.all(np.abs(walk.zmp() - st.support_foot) <= half + 1e-5), k
        velocities.append(st.com[1].copy())
        if st.phase == 0:
            feet.append((st.support_side, st.support_foot.copy()))
    v = np.array(velocities)
    # reference 0.25 m/s forward for 5 s, then 0.3 m/s: averaged over whole steps
    assert v[16:48, 0].mean() == pytest.approx(0.25, rel=0.05)
    assert v[64:96, 0].mean() == pytest.approx(0.30, rel=0.05)
    # leftward reference: the COM drifts left (Herdt's cost keeps the stance at its minimum
    # width, which bounds the drift), while it does not drift when the reference is 0
    assert v[66:98, 1].mean() > 0.004 and abs(v[16:48, 1].mean()) < 0.002
    assert abs(v[112:144, 0].mean()) < 0.03  # stepping in place
    # footsteps alternate sides and stay within the reach windows (no leg crossing)
    for (side_a, foot_a), (side_b, foot_b) in itertools.pairwise(feet):
        assert side_b is side_a.other
        step = foot_b - foot_a
        lateral = step[1] if side_b is Side.LEFT else -step[1]
        assert cfg.step_width_min - 1e-5 <= lateral <= cfg.step_width_max + 1e-5
        assert -cfg.step_backward_max - 1e-5 <= step[0] <= cfg.step_forward_max + 1e-5
    assert len(feet) > WALK_SAMPLES // cfg.samples_per_step


def test_bench_run_reports_percentiles() -> None:
    out = mpc_baseline.run(40)
    stats = out["mpc_baseline_us"]
    assert set(out) == {"mpc_baseline_us", "mpc_baseline_cpu_us"}
    assert stats["n"] == 40 and 0.0 < stats["p50"] <= stats["p99"] <= stats["max"]


def test_support_selection_counts_footsteps() -> None:
    cfg = HerdtMpcConfig()
    for phase in range(cfg.samples_per_step):
        UL = support_selection(cfg, phase)
        # sample i stands on the current foot for the rest of the step, then on each new foot
        on_current = cfg.samples_per_step - phase - 1
        assert np.all(UL[:on_current] == 0.0)
        assert np.all(UL[on_current] == [1.0, 0.0])
        assert UL[-1].sum() == min((phase + cfg.horizon) // cfg.samples_per_step, N_FOOTSTEPS)
