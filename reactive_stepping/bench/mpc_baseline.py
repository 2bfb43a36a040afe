"""Baseline for ``reactive-stepping bench``: a Herdt-style linear walking MPC.

Herdt, Diedam, Wieber, Dimitrov, Mombaur, Diehl, "Online walking motion
generation with automatic footstep placement", Advanced Robotics 24(5–6), 2010:
ZMP velocity-referenced walking. Per horizontal axis the COM follows the
cart-table (LIPM) model with piecewise-constant jerk,

    c_{k+1} = A c_k + B jerk_k,   c = (x, xdot, xddot),   z = x - (h/g) xddot,

predicted over N = 16 samples of T = 0.1 s. The decision variables are the
COM jerks of the horizon and the free positions of the next two footholds,
in both planes (2 (16 + 2) = 36 variables). The cost is

    alpha/2 |jerk|^2 + beta/2 |Xdot - Xdot_ref|^2 + gamma/2 |Z - foot|^2

(reference-velocity tracking, regularisation, ZMP centring) and the
constraints keep the ZMP of every predicted sample inside its support foot
(rectangle, feet not rotated) and each footstep within a reachable window of
the previous one (no leg crossing laterally). Double support is not modelled
(instantaneous support switch), as in the paper. One step lasts 8 samples.

Implementation care (the baseline must be as tuned as our planner for the
speed ratio to mean anything):

* Footholds are parametrised by step vectors relative to the current support
  foot and the COM state is expressed relative to that foot. The problem is
  then translation invariant: H and C depend only on the phase within the
  step and on which foot swings, so they are built **once** for each of the
  2 x 8 (side, phase) cases at construction; every update only writes the
  gradient and bound vectors (two small matrix products).
* One proxsuite dense QP per (side, phase), ``init`` once, then ``update``
  with vectors only and warm-started with its previous result (the same
  phase of the previous stride: in steady walking the relative solution is
  nearly periodic). ``WARM_START_WITH_PREVIOUS_RESULT`` is set only after the
  first solve of each QP (proxsuite crashes otherwise).

:func:`run` times ``n`` full MPC updates (vector update + solve + control
extraction) along a closed-loop walk of the LIPM with varying reference
velocities.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import proxsuite

from reactive_stepping.bench import between_ticks
from reactive_stepping.errors import InvalidInputError, SolverError
from reactive_stepping.params import param
from reactive_stepping.timing import percentiles_us
from reactive_stepping.types import Side

LOG = logging.getLogger(__name__)

N_FOOTSTEPS = 2  # future footholds in the horizon (16 samples, 8 per step)
N_AXES = 2  # x and y
STATE_DIM = 3  # position, velocity, acceleration
STEP_REGULARIZATION = 1e-9  # [1/m^2] keeps H > 0 when d_2 is seen by one sample only
MAX_ITER = 1000  # proxsuite iterations before an update is declared failed (cold: ~20)
FALLEN_DISTANCE = 1.0  # [m] COM this far from the support foot: the walk has fallen


@dataclass(frozen=True)
class HerdtMpcConfig:
    """Parameters of the Herdt-style MPC baseline (Talos-like defaults)."""

    com_height: float = param(0.87, unit="m", description="COM height h", low=0.1, high=3.0)
    gravity: float = param(9.81, unit="m/s^2", description="gravity g", low=1.0, high=20.0)
    sample_period: float = param(0.1, unit="s", description="MPC sample T", low=0.01, high=0.5)
    horizon: int = param(16, description="samples in the horizon N", low=2, high=64)
    samples_per_step: int = param(
        8, description="samples per step (0.8 s: 0.7 s single + 0.1 s double)", low=2, high=32
    )
    foot_half_length: float = param(
        0.1, unit="m", description="half length of the ZMP rectangle of a foot", low=0.01, high=0.3
    )
    foot_half_width: float = param(
        0.05, unit="m", description="half width of the ZMP rectangle of a foot", low=0.01, high=0.2
    )
    step_forward_max: float = param(
        0.3, unit="m", description="largest forward step", low=0.0, high=1.0
    )
    step_backward_max: float = param(
        0.3, unit="m", description="largest backward step", low=0.0, high=1.0
    )
    step_width_min: float = param(
        0.15, unit="m", description="smallest lateral distance between feet", low=0.0, high=1.0
    )
    step_width_max: float = param(
        0.35, unit="m", description="largest lateral distance between feet", low=0.0, high=1.0
    )
    weight_jerk: float = param(1e-4, description="alpha, jerk regularisation", low=0.0)
    weight_velocity: float = param(1.0, description="beta, velocity tracking", low=0.0)
    weight_zmp: float = param(1e-1, description="gamma, ZMP centring in the foot", low=0.0)
    eps_abs: float = param(1e-6, description="proxsuite absolute tolerance", low=1e-12, high=1e-2)


def _jerk_model(T: float) -> tuple[np.ndarray, np.ndarray]:
    """A, B of the triple integrator sampled at T [s] (piecewise-constant jerk)."""
    A = np.array([[1.0, T, T**2 / 2.0], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    B = np.array([T**3 / 6.0, T**2 / 2.0, T])
    return A, B


def prediction_matrices(cfg: HerdtMpcConfig) -> dict[str, np.ndarray]:
    """Condensed predictions over the horizon: Z = Pzs c + Pzu J, Xdot = Pvs c + Pvu J.

    Row i (0-based) predicts sample k + i + 1 from the state at k and the jerks
    J = (jerk_k, ..., jerk_{k+N-1}).
    """
    N, T = cfg.horizon, cfg.sample_period
    h_over_g = cfg.com_height / cfg.gravity
    A, B = _jerk_model(T)
    Ps = np.empty((N, STATE_DIM, STATE_DIM))  # A^(i+1)
    Pu = np.zeros((N, STATE_DIM, N))  # A^(i-j) B
    Ak = np.eye(STATE_DIM)
    for i in range(N):
        Ak = A @ Ak
        Ps[i] = Ak
    powers = [np.linalg.matrix_power(A, p) @ B for p in range(N)]
    for i in range(N):
        for j in range(i + 1):
            Pu[i, :, j] = powers[i - j]
    zmp_row = np.array([1.0, 0.0, -h_over_g])
    return {
        "Pzs": Ps.transpose(0, 2, 1) @ zmp_row,  # (N, 3)
        "Pzu": np.einsum("s,isj->ij", zmp_row, Pu),  # (N, N)
        "Pvs": Ps[:, 1, :],
        "Pvu": Pu[:, 1, :],
        "Pps": Ps[:, 0, :],
        "Ppu": Pu[:, 0, :],
    }


def support_selection(cfg: HerdtMpcConfig, phase: int) -> np.ndarray:
    """(N, 2) matrix U @ L: sample i's support-foot offset from the current foot is (U L d)_i.

    ``phase`` is the number of samples already spent on the current support
    foot; sample i (0-based, time k + i + 1) stands on footstep
    ``(phase + i + 1) // samples_per_step`` (0: the current foot). With d the
    step vectors (d_1 = X_f1 - x_c, d_2 = X_f2 - X_f1), L is lower triangular.
    """
    N, S = cfg.horizon, cfg.samples_per_step
    UL = np.zeros((N, N_FOOTSTEPS))
    for i in range(N):
        support = min((phase + i + 1) // S, N_FOOTSTEPS)
        UL[i, :support] = 1.0
    return UL


@dataclass
class _PhaseQP:
    """The constant part of the QP of one (swing side, phase) case."""

    qp: proxsuite.proxqp.dense.QP
    H: np.ndarray  # (n, n)
    C: np.ndarray  # (n_in, n)
    step_lo: np.ndarray  # (N_AXES * N_FOOTSTEPS,) bounds of the step vectors, x then y
    step_hi: np.ndarray
    solved_once: bool = False


class HerdtMpc:
    """Herdt-style linear MPC, both planes, proxsuite dense with constant matrices.

    Decision vector, per axis (x then y): ``[jerk_0..jerk_{N-1}, d_1, d_2]`` with
    d the step vectors relative to the current support foot.
    """

    def __init__(self, cfg: HerdtMpcConfig | None = None) -> None:
        self.cfg = cfg if cfg is not None else HerdtMpcConfig()
        c = self.cfg
        if c.horizon > N_FOOTSTEPS * c.samples_per_step:
            raise InvalidInputError(
                "horizon", c.horizon, f"at most {N_FOOTSTEPS} steps ahead are modelled"
            )
        N = c.horizon
        self.n_axis = N + N_FOOTSTEPS
        self.n = N_AXES * self.n_axis
        self.n_in = N_AXES * (N + N_FOOTSTEPS)
        P = prediction_matrices(c)
        self._Pzs = P["Pzs"]
        self._Pzu = P["Pzu"]
        self._Pvs = P["Pvs"]
        self._Pvu = P["Pvu"]
        self._A, self._B = _jerk_model(c.sample_period)
        self._ones = np.ones(N)
        self._half = np.array([c.foot_half_length, c.foot_half_width])
        self._qps: dict[tuple[Side, int], _PhaseQP] = {}
        # gradient maps g_axis = G_state @ c_rel + G_ref * v_ref, per phase (see _build)
        self._G_state: dict[int, np.ndarray] = {}
        self._G_ref = np.concatenate(
            [-c.weight_velocity * self._Pvu.T @ self._ones, np.zeros(N_FOOTSTEPS)]
        )
        for phase in range(c.samples_per_step):
            for side in (Side.LEFT, Side.RIGHT):
                self._qps[(side, phase)] = self._build(side, phase)
        self._g = np.zeros(self.n)
        self._l = np.zeros(self.n_in)
        self._u = np.zeros(self.n_in)
        self.last_key: tuple[Side, int] | None = None

    def _build(self, swing: Side, phase: int) -> _PhaseQP:
        """H, C and step bounds of one case (called once per case at construction)."""
        c = self.cfg
        N = c.horizon
        UL = support_selection(c, phase)
        alpha, beta, gamma = c.weight_jerk, c.weight_velocity, c.weight_zmp
        Hjj = alpha * np.eye(N) + beta * self._Pvu.T @ self._Pvu + gamma * self._Pzu.T @ self._Pzu
        Hjd = -gamma * self._Pzu.T @ UL
        Hdd = gamma * UL.T @ UL + STEP_REGULARIZATION * np.eye(N_FOOTSTEPS)
        H_axis = np.block([[Hjj, Hjd], [Hjd.T, Hdd]])
        C_axis = np.block(
            [
                [self._Pzu, -UL],  # ZMP of each sample in its foot
                [np.zeros((N_FOOTSTEPS, N)), np.eye(N_FOOTSTEPS)],  # step vectors
            ]
        )
        H = np.kron(np.eye(N_AXES), H_axis)
        C = np.kron(np.eye(N_AXES), C_axis)
        if phase not in self._G_state:
            self._G_state[phase] = np.vstack(
                [
                    beta * self._Pvu.T @ self._Pvs + gamma * self._Pzu.T @ self._Pzs,
                    -gamma * UL.T @ self._Pzs,
                ]
            )
        # step windows; the first step is made by `swing`, the next by the other foot
        sides = (swing, swing.other)
        lo_x = np.full(N_FOOTSTEPS, -c.step_backward_max)
        hi_x = np.full(N_FOOTSTEPS, c.step_forward_max)
        lo_y = np.array([c.step_width_min if s is Side.LEFT else -c.step_width_max for s in sides])
        hi_y = np.array([c.step_width_max if s is Side.LEFT else -c.step_width_min for s in sides])
        qp = proxsuite.proxqp.dense.QP(self.n, 0, self.n_in)
        qp.settings.eps_abs = c.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.verbose = False
        qp.settings.max_iter = MAX_ITER
        return _PhaseQP(
            qp=qp,
            H=H,
            C=C,
            step_lo=np.concatenate([lo_x, lo_y]),
            step_hi=np.concatenate([hi_x, hi_y]),
        )

    def problem(
        self, com_rel: np.ndarray, velocity_ref: np.ndarray, swing: Side, phase: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(H, g, C, l, u) of the QP ``min 1/2 s'Hs + g's  s.t. l <= C s <= u``.

        Args:
            com_rel: (3, 2) COM position/velocity/acceleration (rows) of x and y
                (columns), positions relative to the current support foot [m, m/s, m/s^2].
            velocity_ref: (2,) reference COM velocity [m/s].
            swing: The foot that makes the next step.
            phase: Samples already spent on the current support foot.

        The returned vectors are internal buffers, valid until the next call.
        """
        case = self._qps[(swing, phase)]
        N, na = self.cfg.horizon, self.n_axis
        g_xy = self._G_state[phase] @ com_rel  # (N + 2, 2)
        zmp_free = self._Pzs @ com_rel  # (N, 2) ZMP with zero jerk, relative to the foot
        g, lo, up = self._g, self._l, self._u
        for axis in range(N_AXES):
            s = slice(axis * na, (axis + 1) * na)
            g[s] = g_xy[:, axis] + self._G_ref * velocity_ref[axis]
            zs = slice(axis * na, axis * na + N)
            lo[zs] = -self._half[axis] - zmp_free[:, axis]
            up[zs] = self._half[axis] - zmp_free[:, axis]
            fs = slice(axis * na + N, (axis + 1) * na)
            lo[fs] = case.step_lo[axis * N_FOOTSTEPS : (axis + 1) * N_FOOTSTEPS]
            up[fs] = case.step_hi[axis * N_FOOTSTEPS : (axis + 1) * N_FOOTSTEPS]
        return case.H, g, case.C, lo, up

    def solve(
        self, com_rel: np.ndarray, velocity_ref: np.ndarray, swing: Side, phase: int
    ) -> np.ndarray:
        """Solve one MPC update; returns the decision vector (view of proxsuite's result).

        Raises:
            SolverError: proxsuite did not converge.
        """
        H, g, C, lo, up = self.problem(com_rel, velocity_ref, swing, phase)
        key = (swing, phase)
        case = self._qps[key]
        qp = case.qp
        if case.solved_once:
            qp.update(g=g, l=lo, u=up)
        else:
            qp.init(H, g, None, None, C, lo, up)
        qp.solve()
        if not case.solved_once:
            qp.settings.initial_guess = (
                proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            )
            case.solved_once = True
        self.last_key = key
        if qp.results.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
            raise SolverError(f"Herdt MPC QP not solved: {qp.results.info.status}")
        return qp.results.x

    def results(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, z) primal and inequality-dual solution of the last solve."""
        if self.last_key is None:
            raise SolverError("no MPC solve yet")
        res = self._qps[self.last_key].qp.results
        return res.x, res.z

    def jerk_and_steps(self, solution: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First jerk (2,) [m/s^3] and step vectors (2 steps, 2 axes) [m] of a solution."""
        na, N = self.n_axis, self.cfg.horizon
        jerk = np.array([solution[0], solution[na]])
        steps = np.array(
            [solution[N : N + N_FOOTSTEPS], solution[na + N : na + N + N_FOOTSTEPS]]
        ).T  # (step, axis)
        return jerk, steps


@dataclass
class WalkState:
    """Closed-loop LIPM walk driven by the MPC (world frame).

    Attributes:
        com: (3, 2) COM position [m] / velocity [m/s] / acceleration [m/s^2] rows,
            x and y columns.
        support_foot: (2,) current support foot position [m].
        support_side: The current support foot.
        phase: Samples already spent on the current support foot.
    """

    com: np.ndarray
    support_foot: np.ndarray
    support_side: Side
    phase: int = 0


class Walk:
    """The LIPM walking under the MPC: one :meth:`tick` = one MPC update + one sample."""

    def __init__(self, mpc: HerdtMpc, lateral_offset: float = 0.085) -> None:
        self.mpc = mpc
        c = mpc.cfg
        com = np.zeros((STATE_DIM, N_AXES))
        com[0, 1] = -lateral_offset + 0.5 * c.foot_half_width  # [m] over the support foot
        self.state = WalkState(
            com=com,
            support_foot=np.array([0.0, -lateral_offset]),
            support_side=Side.RIGHT,
        )
        self._h_over_g = c.com_height / c.gravity  # [s^2]
        self._A, self._B = _jerk_model(c.sample_period)
        self._com_rel = np.zeros((STATE_DIM, N_AXES))

    def zmp(self) -> np.ndarray:
        """Current ZMP (2,) [m] of the cart-table model: x - (h/g) xddot."""
        return self.state.com[0] - self._h_over_g * self.state.com[2]

    def solve(self, velocity_ref: np.ndarray) -> np.ndarray:
        """The timed part: one full MPC update from the current state; returns the solution."""
        st = self.state
        rel = self._com_rel
        rel[:] = st.com
        rel[0] -= st.support_foot
        return self.mpc.solve(rel, velocity_ref, st.support_side.other, st.phase)

    def advance(self, solution: np.ndarray, push: np.ndarray | None = None) -> None:
        """Apply the first jerk for one sample (the plant), switch support when due."""
        st = self.state
        jerk, steps = self.mpc.jerk_and_steps(solution)
        st.com = self._A @ st.com + np.outer(self._B, jerk)
        if push is not None:
            st.com[1] += push  # instantaneous COM velocity change [m/s]
        st.phase += 1
        if st.phase == self.mpc.cfg.samples_per_step:
            st.phase = 0
            st.support_foot = st.support_foot + steps[0]
            st.support_side = st.support_side.other


def velocity_reference(t: float) -> np.ndarray:
    """Reference COM velocity of the benchmark walk at time ``t`` [s] (15 s cycle)."""
    phase = t % 15.0  # [s]
    if phase < 5.0:
        return np.array([0.25, 0.0])  # [m/s] forward
    if phase < 10.0:
        return np.array([0.3, 0.05])  # forward and to the left
    return np.array([0.0, 0.0])  # stepping in place


def run(n: int) -> dict[str, dict[str, float]]:
    """Time ``n`` MPC updates along a closed-loop walk: ``mpc_baseline_us`` (wall) and
    ``mpc_baseline_cpu_us`` (thread CPU time) percentiles.

    The walk follows :func:`velocity_reference` (speed changes every 5 s keep the
    active sets moving). Herdt's MPC has no capturability constraint, so it is
    not recursively feasible near its step limits; this walk stays inside them,
    and should it ever fall or fail, it restarts (logged) and timing goes on.
    """
    mpc = HerdtMpc()
    walk = Walk(mpc)
    T = mpc.cfg.sample_period
    warmup = 2 * 2 * mpc.cfg.samples_per_step  # every (side, phase) QP solved twice
    samples = np.empty(n)
    cpu_samples = np.empty(n)
    for k in range(n + warmup):
        vref = velocity_reference(k * T)
        c0 = time.thread_time()
        t0 = time.perf_counter()
        try:
            sol: np.ndarray | None = walk.solve(vref)
        except SolverError:
            sol = None  # a failed update is timed too
        dt = time.perf_counter() - t0
        cpu = time.thread_time() - c0
        between_ticks()
        if k >= warmup:
            samples[k - warmup] = dt
            cpu_samples[k - warmup] = cpu
        if sol is None:
            LOG.warning("MPC baseline: QP failed at sample %d; restarting the walk", k)
            walk = Walk(mpc)
            continue
        walk.advance(sol)
        if np.max(np.abs(walk.state.com[0] - walk.state.support_foot)) > FALLEN_DISTANCE:
            LOG.warning("MPC baseline: the walk fell at sample %d; restarting", k)
            walk = Walk(mpc)
    return {
        "mpc_baseline_us": percentiles_us(samples),
        "mpc_baseline_cpu_us": percentiles_us(cpu_samples),  # thread CPU time
    }
