"""Swing-foot trajectories: 4-1-4 polynomials with immediate modification (Section IV).

Each horizontal axis (x, y, yaw) of a swing follows one **4-1-4 profile**
(eqs. 39–41): a 4th-order acceleration period ``[T1, T2]``, a constant
velocity period ``[T2, T3]`` and a 4th-order deceleration period
``[T3, T4]`` written in powers of ``(t - T4)``. The vertical axis z is two
such profiles, up to the apex and then down to the landing height (Fig. 5).

Boundary conditions (Section IV): initial position/velocity/acceleration at
``T1``, terminal position/velocity/acceleration at ``T4``, position and
velocity continuity at ``T2`` and ``T3``, and zero acceleration at ``T2`` and
``T3`` (so the acceleration is continuous too: the linear period has none).

Closed form (what :func:`solve_profile_414` computes). With
``ta = T2 - T1``, ``tc = T3 - T2``, ``td = T4 - T3``, initial state
``(x0, v0, a0)``, terminal state ``(xf, vf, af)`` and cruise velocity
``V = a21``, the two conditions on the end of the acceleration period
(``x1'(T2) = V``, ``x1''(T2) = 0``) give

    a13 = (V - v0 - 2 a0 ta / 3) / ta^2
    a14 = (v0 - V + a0 ta / 2) / (2 ta^3)

and its travel ``x1(T2) - x0 = ta (v0 + V) / 2 + a0 ta^2 / 12``. The
deceleration period is the same expression with ``ta -> -td`` (powers of
``t - T4``), travel ``xf - x3(T3) = td (V + vf) / 2 - af td^2 / 12``.
Adding the three travels to ``xf - x0`` gives the cruise velocity

    V = (xf - x0 - v0 ta/2 - a0 ta^2/12 - vf td/2 + af td^2/12) / (ta/2 + tc + td/2)

which for a rest-to-rest swing with ``ta = td`` is eq. (42) as docs/equations.md
corrects it: ``v_max = (x(T4) - x(T1)) / (T4 - T2)``.

Immediate modification (:meth:`SwingTrajectory.retarget`): a new profile
starts at ``t_now`` from the current position, velocity and acceleration of
the old one, and the remaining time ``T4 - t_now`` is split over the three
periods with the same fractions as the nominal swing ("Time parameters T_i
... distributed according to the remaining traveling time"). Position,
velocity and acceleration are therefore continuous across the modification.
Once less than :attr:`SwingConfig.min_modification_time` remains, the target
of that axis is frozen (the foot lands where it was going): no division by a
vanishing duration, no NaN.

Swing-speed feasibility (used as a bound by the footstep QP):
:func:`reachable_interval` gives, per axis, the landing positions whose
re-planned cruise speed satisfies ``|V| <= v_max``. ``V`` is affine in the
landing position, so the interval is exact and costs a few flops.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.params import param
from reactive_stepping.reference import FootReference

Vec3Like = np.ndarray | Sequence[float]
"""A 3-vector: numpy array of shape (3,) or a sequence of 3 numbers."""

__all__ = [
    "AxisState",
    "Profile414",
    "SwingConfig",
    "SwingSample",
    "SwingTrajectory",
    "cruise_velocity",
    "horizontal_window",
    "reachable_interval",
    "solve_profile_414",
    "wrap_angle",
]


@dataclass(frozen=True)
class SwingConfig:
    """Shape and limits of swing-foot trajectories (Section IV)."""

    apex_height: float = param(
        0.05,
        unit="m",
        description="foot clearance: apex z above the higher of lift-off and landing heights",
        low=0.0,
        high=0.3,
    )
    apex_time_fraction: float = param(
        0.5,
        description="fraction of the swing at which the foot reaches its apex (z up, then down)",
        low=0.1,
        high=0.9,
    )
    accel_fraction: float = param(
        0.25,
        description="acceleration period [T1,T2] as a fraction of each 4-1-4 profile",
        low=0.01,
        high=0.5,
    )
    decel_fraction: float = param(
        0.25,
        description="deceleration period [T3,T4] as a fraction of each 4-1-4 profile",
        low=0.01,
        high=0.5,
    )
    liftoff_margin: float = param(
        0.05,
        description="fraction of the swing at its start with vertical motion only (x, y, yaw held)",
        low=0.0,
        high=0.4,
    )
    touchdown_margin: float = param(
        0.1,
        description="fraction of the swing at its end with vertical motion only (x, y, yaw landed)",
        low=0.0,
        high=0.4,
    )
    v_max: float = param(
        2.0,
        unit="m/s",
        description="swing-foot cruise speed limit per horizontal axis (eq. 42 feasibility)",
        low=0.05,
        high=20.0,
    )
    yaw_rate_max: float = param(
        4.0,
        unit="rad/s",
        description="swing-foot cruise yaw-rate limit (eq. 42 applied to yaw)",
        low=0.05,
        high=50.0,
    )
    min_modification_time: float = param(
        0.03,
        unit="s",
        description="below this remaining time of an axis' motion its landing target is frozen",
        low=1e-3,
        high=0.5,
    )
    retarget_tolerance: float = param(
        1e-6,
        unit="m",
        description="target changes up to this size (m; rad for yaw) keep the current profile",
        low=0.0,
        high=0.01,
    )


@dataclass(frozen=True)
class AxisState:
    """Position, velocity and acceleration of one axis ([m], [m/s], [m/s^2] or rad-based)."""

    position: float
    velocity: float = 0.0
    acceleration: float = 0.0


def _check_finite(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise InvalidInputError(name, value, "must be finite")
    return v


def _check_state(name: str, state: AxisState) -> None:
    for attr in ("position", "velocity", "acceleration"):
        _check_finite(f"{name}.{attr}", getattr(state, attr))


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _split(
    duration: float, accel_fraction: float, decel_fraction: float
) -> tuple[float, float, float]:
    """Durations (ta, tc, td) [s] of the three periods of a profile."""
    ta = accel_fraction * duration
    td = decel_fraction * duration
    return ta, max(duration - ta - td, 0.0), td


def _period_coefficients(tau: float, v0: float, a0: float, cruise: float) -> tuple[float, float]:
    """Cubic and quartic coefficients of a 4th-order period of signed length ``tau``.

    The period is ``x(s) = x0 + v0 s + a0 s^2/2 + c3 s^3 + c4 s^4`` and must reach
    ``x'(tau) = cruise`` and ``x''(tau) = 0`` (eq. 39 with tau = T2 - T1 > 0; eq. 41
    with tau = T3 - T4 < 0).
    """
    c3 = (cruise - v0 - 2.0 * a0 * tau / 3.0) / tau**2
    c4 = (v0 - cruise + 0.5 * a0 * tau) / (2.0 * tau**3)
    return c3, c4


def cruise_velocity(
    initial: AxisState,
    terminal: AxisState,
    duration: float,
    accel_fraction: float,
    decel_fraction: float,
) -> float:
    """Constant velocity ``a21`` of the 4-1-4 profile joining two states (eq. 40, 42).

    Args:
        initial: State at T1.
        terminal: State at T4.
        duration: T4 - T1 [s], > 0.
        accel_fraction: (T2 - T1) / (T4 - T1).
        decel_fraction: (T4 - T3) / (T4 - T1).

    Returns:
        V [m/s] (or [rad/s]). For a rest-to-rest profile with equal fractions
        this is eq. (42): ``(x(T4) - x(T1)) / (T4 - T2)``.
    """
    ta, tc, td = _split(duration, accel_fraction, decel_fraction)
    num = (
        terminal.position
        - initial.position
        - initial.velocity * ta / 2.0
        - initial.acceleration * ta**2 / 12.0
        - terminal.velocity * td / 2.0
        + terminal.acceleration * td**2 / 12.0
    )
    return num / (ta / 2.0 + tc + td / 2.0)


def reachable_interval(
    state: AxisState,
    remaining_time: float,
    v_max: float,
    accel_fraction: float,
    decel_fraction: float,
) -> tuple[float, float]:
    """Landing positions reachable at cruise speed ``|V| <= v_max`` (eq. 42 feasibility).

    Exact for the modification done by :meth:`SwingTrajectory.retarget`: a 4-1-4
    profile from ``state`` (non-rest allowed) that lands at rest after
    ``remaining_time`` with the same period fractions. Its cruise velocity is
    affine in the landing point ``xf``:

        V = (xf - x_coast) / T_eff,
        x_coast = x + v ta/2 + a ta^2/12,   T_eff = ta/2 + tc + td/2,

    so ``|V| <= v_max`` is ``x_coast - v_max T_eff <= xf <= x_coast + v_max T_eff``.
    From rest with equal periods this is eq. (42). From a moving state the speed
    during the new acceleration period can exceed ``|V|`` (it starts at the
    current speed); :meth:`Profile414.peak_speed` gives the exact peak if needed.

    Args:
        state: Current position [m], velocity [m/s], acceleration [m/s^2] of the axis.
        remaining_time: T4 - t_now [s] (values <= 0 give the point interval (x, x)).
        v_max: Cruise speed limit [m/s], >= 0.
        accel_fraction: Acceleration period fraction of the re-planned profile.
        decel_fraction: Deceleration period fraction of the re-planned profile.

    Returns:
        (lo, hi) [m], lo <= hi.
    """
    duration = max(remaining_time, 0.0)
    ta, tc, td = _split(duration, accel_fraction, decel_fraction)
    x_coast = state.position + state.velocity * ta / 2.0 + state.acceleration * ta**2 / 12.0
    half_width = max(v_max, 0.0) * (ta / 2.0 + tc + td / 2.0)
    return x_coast - half_width, x_coast + half_width


@dataclass(frozen=True)
class Profile414:
    """One 4-1-4 profile on ``[t1, t4]`` (eqs. 39–41).

    Attributes:
        t1, t2, t3, t4: Period boundaries [s].
        accel: (a10, ..., a14), powers of (t - t1), eq. (39).
        cruise: (a20, a21), powers of (t - t2), eq. (40).
        decel: (a30, ..., a34), powers of (t - t4), eq. (41).

    Outside ``[t1, t4]`` the profile holds its boundary state (t is clamped).
    """

    t1: float
    t2: float
    t3: float
    t4: float
    accel: tuple[float, float, float, float, float]
    cruise: tuple[float, float]
    decel: tuple[float, float, float, float, float]

    @property
    def cruise_velocity(self) -> float:
        """a21, the constant velocity of [t2, t3] (eq. 40)."""
        return self.cruise[1]

    @property
    def start(self) -> AxisState:
        """State at t1."""
        a = self.accel
        return AxisState(a[0], a[1], 2.0 * a[2])

    @property
    def end(self) -> AxisState:
        """State at t4 (the landing state)."""
        d = self.decel
        return AxisState(d[0], d[1], 2.0 * d[2])

    def evaluate(self, t: float) -> tuple[float, float, float]:
        """Position, velocity, acceleration at time ``t`` [s] (clamped to [t1, t4])."""
        if t >= self.t3:
            c = self.decel
            s = min(t, self.t4) - self.t4  # eq. (41)
        elif t > self.t2:
            s = t - self.t2  # eq. (40)
            return self.cruise[0] + self.cruise[1] * s, self.cruise[1], 0.0
        else:
            c = self.accel
            s = max(t, self.t1) - self.t1  # eq. (39)
        x = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * c[4])))
        v = c[1] + s * (2.0 * c[2] + s * (3.0 * c[3] + s * 4.0 * c[4]))
        a = 2.0 * c[2] + s * (6.0 * c[3] + s * 12.0 * c[4])
        return x, v, a

    def peak_speed(self) -> float:
        """Largest |velocity| over [t1, t4], exact (stationary points of each period)."""
        candidates = [self.t1, self.t2, self.t3, self.t4]
        for coeffs, origin, lo, hi in (
            (self.accel, self.t1, self.t1, self.t2),
            (self.decel, self.t4, self.t3, self.t4),
        ):
            # acceleration 2 c2 + 6 c3 s + 12 c4 s^2 = 0
            qa, qb, qc = 12.0 * coeffs[4], 6.0 * coeffs[3], 2.0 * coeffs[2]
            roots: list[float] = []
            if abs(qa) > 0.0:
                disc = qb * qb - 4.0 * qa * qc
                if disc >= 0.0:
                    sq = math.sqrt(disc)
                    roots = [(-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)]
            elif abs(qb) > 0.0:
                roots = [-qc / qb]
            candidates += [origin + r for r in roots if lo <= origin + r <= hi]
        return max(abs(self.evaluate(t)[1]) for t in candidates)


def solve_profile_414(
    t1: float,
    t4: float,
    initial: AxisState,
    terminal: AxisState,
    accel_fraction: float,
    decel_fraction: float,
) -> Profile414:
    """Coefficients of eqs. (39)–(41) from the Section IV conditions, in closed form.

    Args:
        t1: Start time T1 [s].
        t4: End time T4 [s], > t1.
        initial: Position/velocity/acceleration at T1.
        terminal: Position/velocity/acceleration at T4.
        accel_fraction: (T2 - T1)/(T4 - T1), in (0, 1].
        decel_fraction: (T4 - T3)/(T4 - T1), in (0, 1], accel + decel <= 1.

    Raises:
        InvalidInputError: non-finite input, ``t4 <= t1`` or bad fractions.
    """
    _check_finite("t1", t1)
    _check_finite("t4", t4)
    duration = t4 - t1
    if not duration > 0.0:
        raise InvalidInputError("duration", duration, "T4 - T1 must be > 0 [s]")
    _check_state("initial", initial)
    _check_state("terminal", terminal)
    if not 0.0 < accel_fraction <= 1.0:
        raise InvalidInputError("accel_fraction", accel_fraction, "must be in (0, 1]")
    if not 0.0 < decel_fraction <= 1.0 - accel_fraction + 1e-12:
        raise InvalidInputError(
            "decel_fraction",
            decel_fraction,
            f"must be in (0, 1 - accel_fraction = {1 - accel_fraction}]",
        )
    ta, tc, td = _split(duration, accel_fraction, decel_fraction)
    x0, v0, a0 = initial.position, initial.velocity, initial.acceleration
    xf, vf, af = terminal.position, terminal.velocity, terminal.acceleration
    v_c = cruise_velocity(initial, terminal, duration, accel_fraction, decel_fraction)  # a21
    a13, a14 = _period_coefficients(ta, v0, a0, v_c)  # eq. (39)
    a33, a34 = _period_coefficients(-td, vf, af, v_c)  # eq. (41)
    a20 = x0 + ta * (v0 + v_c) / 2.0 + a0 * ta**2 / 12.0  # x1(T2) = x2(T2)
    t2 = t1 + ta
    t3 = t2 + tc
    return Profile414(
        t1=t1,
        t2=t2,
        t3=t3,
        t4=t4,
        accel=(x0, v0, a0 / 2.0, a13, a14),
        cruise=(a20, v_c),
        decel=(xf, vf, af / 2.0, a33, a34),
    )


def horizontal_window(t_start: float, duration: float, cfg: SwingConfig) -> tuple[float, float]:
    """[T1, T4] [s] of the x, y, yaw profiles of a swing: inside the lift-off/touch-down margins.

    For a swing not yet started, the landing box reachable at ``v_max`` is
    ``start ± v_max (T_eff)`` with ``T_eff = (T4 - T1) (1 - (accel + decel) / 2)``,
    i.e. ``reachable_interval(AxisState(start), T4 - T1, v_max, ...)``.
    """
    return (
        t_start + cfg.liftoff_margin * duration,
        t_start + (1.0 - cfg.touchdown_margin) * duration,
    )


class SwingSample(NamedTuple):
    """Swing-foot state at one instant, world frame (unpacks as a 6-tuple)."""

    position: np.ndarray  # [m], (3,)
    velocity: np.ndarray  # [m/s], (3,)
    acceleration: np.ndarray  # [m/s^2], (3,)
    yaw: float  # [rad]
    yaw_rate: float  # [rad/s]
    yaw_acc: float  # [rad/s^2]


_X, _Y, _YAW = 0, 1, 2  # indices of the horizontal profiles


@dataclass(frozen=True)
class SwingTrajectory:
    """The trajectory of one swing foot, from lift-off to landing, world frame.

    Build with :meth:`plan`; modify with :meth:`retarget` (returns a new
    trajectory, this one is immutable).

    Attributes:
        t_start: Lift-off time [s].
        t_end: Landing time [s].
        start_position: Sole origin at lift-off [m], (3,).
        start_yaw: Sole yaw at lift-off [rad].
        target_position: Landing position [m], (3,): where this trajectory lands.
        target_yaw: Landing yaw [rad] (unwrapped to within pi of ``start_yaw``).
        config: Shape and limits.
        horizontal: 4-1-4 profiles of x, y, yaw over the horizontal window.
        z_up: Vertical profile from lift-off to the apex.
        z_down: Vertical profile from the apex to landing.
    """

    t_start: float
    t_end: float
    start_position: tuple[float, float, float]
    start_yaw: float
    target_position: tuple[float, float, float]
    target_yaw: float
    config: SwingConfig
    horizontal: tuple[Profile414, Profile414, Profile414]
    z_up: Profile414
    z_down: Profile414
    modifications: int = field(default=0)

    # ------------------------------------------------------------------ build
    @classmethod
    def plan(
        cls,
        start_position: Vec3Like,
        start_yaw: float,
        target_position: Vec3Like,
        target_yaw: float,
        t_start: float,
        duration: float,
        config: SwingConfig | None = None,
    ) -> SwingTrajectory:
        """Nominal swing from rest at the start pose to rest at the target pose.

        Args:
            start_position: Sole origin at lift-off, world [m], (3,).
            start_yaw: [rad].
            target_position: Landing sole origin, world [m], (3,).
            target_yaw: [rad]; the foot turns the short way.
            t_start: Lift-off time [s].
            duration: Swing (single-support) duration [s], > 0.
            config: Shape and limits (defaults if None).

        Raises:
            InvalidInputError: non-positive duration or non-finite input (names the value).
        """
        cfg = config if config is not None else SwingConfig()
        p0 = _vec3("start_position", start_position)
        pf = _vec3("target_position", target_position)
        yaw0 = _check_finite("start_yaw", start_yaw)
        yawf = yaw0 + wrap_angle(_check_finite("target_yaw", target_yaw) - yaw0)
        t0 = _check_finite("t_start", t_start)
        dur = _check_finite("duration", duration)
        if dur <= 0.0:
            raise InvalidInputError("duration", duration, "swing duration must be > 0 [s]")
        t_end = t0 + dur
        h1, h4 = cls._horizontal_window(t0, dur, cfg)
        horizontal = tuple(
            solve_profile_414(
                h1, h4, AxisState(a), AxisState(b), cfg.accel_fraction, cfg.decel_fraction
            )
            for a, b in ((p0[0], pf[0]), (p0[1], pf[1]), (yaw0, yawf))
        )
        t_apex = t0 + cfg.apex_time_fraction * dur
        z_apex = max(p0[2], pf[2]) + cfg.apex_height
        z_up = solve_profile_414(
            t0, t_apex, AxisState(p0[2]), AxisState(z_apex), cfg.accel_fraction, cfg.decel_fraction
        )
        z_down = solve_profile_414(
            t_apex,
            t_end,
            AxisState(z_apex),
            AxisState(pf[2]),
            cfg.accel_fraction,
            cfg.decel_fraction,
        )
        return cls(
            t_start=t0,
            t_end=t_end,
            start_position=(p0[0], p0[1], p0[2]),
            start_yaw=yaw0,
            target_position=(pf[0], pf[1], pf[2]),
            target_yaw=yawf,
            config=cfg,
            horizontal=horizontal,  # type: ignore[arg-type]
            z_up=z_up,
            z_down=z_down,
        )

    @staticmethod
    def _horizontal_window(
        t_start: float, duration: float, cfg: SwingConfig
    ) -> tuple[float, float]:
        return horizontal_window(t_start, duration, cfg)

    @property
    def duration(self) -> float:
        """t_end - t_start [s]."""
        return self.t_end - self.t_start

    @property
    def t_apex(self) -> float:
        """End of the up profile / start of the down profile [s]."""
        return self.z_up.t4

    # --------------------------------------------------------------- evaluate
    def evaluate(self, t: float) -> SwingSample:
        """Position, velocity, acceleration (world, (3,) each), yaw, yaw rate, yaw acceleration.

        ``t`` [s] is clamped to [t_start, t_end]: before lift-off and after landing the
        foot is at rest at its start / target pose.
        """
        x, vx, ax = self.horizontal[_X].evaluate(t)
        y, vy, ay = self.horizontal[_Y].evaluate(t)
        yaw, wz, dwz = self.horizontal[_YAW].evaluate(t)
        z, vz, az = (self.z_up if t < self.z_up.t4 else self.z_down).evaluate(t)
        return SwingSample(
            np.array([x, y, z]), np.array([vx, vy, vz]), np.array([ax, ay, az]), yaw, wz, dwz
        )

    def foot_reference(self, t: float) -> FootReference:
        """The swing foot's :class:`~reactive_stepping.reference.FootReference` at ``t`` [s]."""
        s = self.evaluate(t)
        return FootReference(
            position=s.position,
            yaw=s.yaw,
            velocity=s.velocity,
            yaw_rate=s.yaw_rate,
            acceleration=s.acceleration,
            in_contact=False,
        )

    # ---------------------------------------------------------- feasibility
    def _axis_remaining(self, axis: int, t_now: float) -> tuple[AxisState, float] | None:
        """State and remaining time a re-plan of ``axis`` would start from, None if frozen."""
        h1, h4 = self._horizontal_window(self.t_start, self.duration, self.config)
        if t_now <= h1:  # not lifted off yet: the nominal timing, from rest at the start pose
            start = (self.start_position[0], self.start_position[1], self.start_yaw)[axis]
            return AxisState(start), h4 - h1
        prof = self.horizontal[axis]
        if h4 - t_now < self.config.min_modification_time:
            return None
        x, v, a = prof.evaluate(t_now)
        return AxisState(x, v, a), h4 - t_now

    def reachable_box(
        self, t_now: float, v_max: float | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """World x/y landing box reachable at cruise speed <= v_max per axis (eq. 42).

        Exactly what :meth:`retarget` at ``t_now`` can do: retargeting to a corner
        gives a profile whose cruise speed is ``v_max`` on that axis. When the axis
        is frozen (less than ``min_modification_time`` left) the box collapses to
        the current target on that axis.

        Args:
            t_now: Current time [s].
            v_max: Cruise speed limit [m/s]; ``config.v_max`` if None.

        Returns:
            (lo, hi): (2,) arrays [m], lower and upper bounds of the landing x, y.
        """
        vm = self.config.v_max if v_max is None else v_max
        lo = np.empty(2)
        hi = np.empty(2)
        for axis in (_X, _Y):
            lo[axis], hi[axis] = self._axis_interval(axis, t_now, vm)
        return lo, hi

    def reachable_yaw(self, t_now: float, yaw_rate_max: float | None = None) -> tuple[float, float]:
        """Landing yaw interval [rad] reachable at cruise yaw rate <= ``yaw_rate_max`` [rad/s]."""
        wm = self.config.yaw_rate_max if yaw_rate_max is None else yaw_rate_max
        return self._axis_interval(_YAW, t_now, wm)

    def _axis_interval(self, axis: int, t_now: float, v_max: float) -> tuple[float, float]:
        origin = self._axis_remaining(axis, t_now)
        if origin is None:
            end = self.horizontal[axis].end.position
            return end, end
        state, remaining = origin
        return reachable_interval(
            state, remaining, v_max, self.config.accel_fraction, self.config.decel_fraction
        )

    def required_cruise_speed(self, t_now: float, target_position: Vec3Like) -> np.ndarray:
        """|cruise velocity| per world x, y [m/s] that ``retarget(t_now, target)`` would use.

        The eq. (42) figure of a modification: compare with ``config.v_max``. An axis
        that is frozen reports 0 when the target is its current one and ``inf`` otherwise.
        """
        pf = _vec3("target_position", target_position)
        cfg = self.config
        out = np.empty(2)
        for axis in (_X, _Y):
            origin = self._axis_remaining(axis, t_now)
            if origin is None:
                moved = abs(pf[axis] - self.target_position[axis]) > cfg.retarget_tolerance
                out[axis] = math.inf if moved else 0.0
                continue
            state, remaining = origin
            v_c = cruise_velocity(
                state, AxisState(pf[axis]), remaining, cfg.accel_fraction, cfg.decel_fraction
            )
            out[axis] = abs(v_c)
        return out

    # ---------------------------------------------------------- modification
    def retarget(
        self,
        t_now: float,
        target_position: Vec3Like,
        target_yaw: float | None = None,
    ) -> SwingTrajectory:
        """Immediate modification toward a new landing pose (Section IV, Fig. 6).

        Each axis whose target moved by more than ``retarget_tolerance`` gets a new
        4-1-4 profile from its current position/velocity/acceleration at ``t_now``
        to rest at the new target, the remaining time split with the nominal period
        fractions. Before lift-off the nominal timing is kept. An axis with less
        than ``min_modification_time`` left keeps its target (see
        :attr:`target_position` of the result for where the foot will land).

        Args:
            t_now: Time of the modification [s].
            target_position: New landing position, world [m], (3,).
            target_yaw: New landing yaw [rad]; unchanged if None.

        Returns:
            A new trajectory (``self`` if nothing changed or the swing is over).
        """
        t = _check_finite("t_now", t_now)
        pf = _vec3("target_position", target_position)
        yawf = self.target_yaw
        if target_yaw is not None:
            yawf = self.target_yaw + wrap_angle(
                _check_finite("target_yaw", target_yaw) - self.target_yaw
            )
        if t >= self.t_end:
            return self
        cfg = self.config
        tol = cfg.retarget_tolerance
        horizontal = list(self.horizontal)
        new_targets = [pf[0], pf[1], yawf]
        old_targets = [self.target_position[0], self.target_position[1], self.target_yaw]
        h4 = self._horizontal_window(self.t_start, self.duration, cfg)[1]
        changed = False
        for axis in (_X, _Y, _YAW):
            if abs(new_targets[axis] - old_targets[axis]) <= tol:
                new_targets[axis] = old_targets[axis]
                continue
            origin = self._axis_remaining(axis, t)
            if origin is None:
                new_targets[axis] = old_targets[axis]  # frozen: lands where it was going
                continue
            state, remaining = origin
            t1 = h4 - remaining
            horizontal[axis] = solve_profile_414(
                t1, h4, state, AxisState(new_targets[axis]), cfg.accel_fraction, cfg.decel_fraction
            )
            changed = True
        z_up, z_down = self.z_up, self.z_down
        zf = pf[2]
        if abs(zf - self.target_position[2]) > tol:
            z_up, z_down, zf, z_changed = self._retarget_z(t, zf)
            changed = changed or z_changed
        else:
            zf = self.target_position[2]
        if not changed:
            return self
        return SwingTrajectory(
            t_start=self.t_start,
            t_end=self.t_end,
            start_position=self.start_position,
            start_yaw=self.start_yaw,
            target_position=(new_targets[_X], new_targets[_Y], zf),
            target_yaw=new_targets[_YAW],
            config=cfg,
            horizontal=(horizontal[_X], horizontal[_Y], horizontal[_YAW]),
            z_up=z_up,
            z_down=z_down,
            modifications=self.modifications + 1,
        )

    def earliest_landing(self, t_now: float) -> float:
        """Earliest landing time [s] :meth:`retime` at ``t_now`` accepts.

        Every horizontal axis keeps at least ``min_modification_time`` of motion after
        ``t_now`` (the horizontal window ends at a fixed fraction of the swing, see
        :func:`horizontal_window`), and the descent at least as long.
        """
        cfg = self.config
        mmt = cfg.min_modification_time
        by_window = self.t_start + (t_now + mmt - self.t_start) / (1.0 - cfg.touchdown_margin)
        return max(by_window, t_now + 2.0 * mmt)

    def retime(self, t_now: float, t_end: float) -> SwingTrajectory:
        """Land earlier: the same target, at ``t_end`` [s] instead of :attr:`t_end`.

        Step-timing adaptation after a push (the landing time is moved, the target is
        kept; :meth:`retarget` moves the target). From ``t_now`` each axis gets a new
        4-1-4 profile from its current position, velocity and acceleration (continuous
        at ``t_now``) to rest at its target at the end of the new horizontal window; a
        foot still rising goes on to rest at the old apex (the clearance ``apex_height``;
        lower only if descending from it in the second half of the remaining time would
        take a cruise speed above ``v_max``) over the first half of the remaining time,
        then descends to the landing height at ``t_end``.

        ``t_end`` is raised to :meth:`earliest_landing` if needed; a time not before the
        current landing (or a swing already over) returns ``self``.
        """
        t = _check_finite("t_now", t_now)
        new_end = max(_check_finite("t_end", t_end), self.earliest_landing(t))
        if t >= self.t_end or new_end >= self.t_end:
            return self
        cfg = self.config
        fa, fd = cfg.accel_fraction, cfg.decel_fraction
        if t <= self.t_start:  # not lifted off: the nominal swing, shorter
            shorter = SwingTrajectory.plan(
                self.start_position,
                self.start_yaw,
                self.target_position,
                self.target_yaw,
                self.t_start,
                new_end - self.t_start,
                cfg,
            )
            return replace(shorter, modifications=self.modifications + 1)
        h1, h4 = self._horizontal_window(self.t_start, new_end - self.t_start, cfg)
        targets = (self.target_position[0], self.target_position[1], self.target_yaw)
        starts = (self.start_position[0], self.start_position[1], self.start_yaw)
        horizontal = []
        for axis in (_X, _Y, _YAW):
            if t <= h1:  # still in the lift-off margin: from rest at the start pose
                state, t1 = AxisState(starts[axis]), h1
            else:
                state, t1 = AxisState(*self.horizontal[axis].evaluate(t)), t
            horizontal.append(solve_profile_414(t1, h4, state, AxisState(targets[axis]), fa, fd))
        zf = self.target_position[2]
        z, vz, az = (self.z_up if t < self.z_up.t4 else self.z_down).evaluate(t)
        if t < self.z_up.t4:  # rising: up to the clearance, then down (see the docstring)
            t_apex = t + 0.5 * (new_end - t)
            # The old apex (apex_height above lift-off and landing) unless the descent over
            # the second half would need a cruise speed above v_max (eq. 42 on z); never
            # below the foot. (Stopping where the rise could coast to left a swing retimed
            # soon after lift-off 1-2 mm above the floor: the foot dragged and caught.)
            descent = (1.0 - 0.5 * (fa + fd)) * (new_end - t_apex) * cfg.v_max  # [m]
            z_apex = max(z, min(self.z_up.end.position, zf + descent))
            z_up = solve_profile_414(t, t_apex, AxisState(z, vz, az), AxisState(z_apex), fa, fd)
            z_down = solve_profile_414(t_apex, new_end, AxisState(z_apex), AxisState(zf), fa, fd)
        else:
            z_up = self.z_up
            z_down = solve_profile_414(t, new_end, AxisState(z, vz, az), AxisState(zf), fa, fd)
        return replace(
            self,
            t_end=new_end,
            horizontal=(horizontal[_X], horizontal[_Y], horizontal[_YAW]),
            z_up=z_up,
            z_down=z_down,
            modifications=self.modifications + 1,
        )

    def _retarget_z(self, t: float, zf: float) -> tuple[Profile414, Profile414, float, bool]:
        """New up/down profiles toward landing height ``zf`` [m]; (up, down, zf, changed)."""
        cfg = self.config
        fa, fd = cfg.accel_fraction, cfg.decel_fraction
        t_apex = self.t_apex
        min_t = cfg.min_modification_time
        if t < t_apex:
            z_apex = max(self.start_position[2], zf) + cfg.apex_height
            if t <= self.t_start:
                z_up = solve_profile_414(
                    self.t_start,
                    t_apex,
                    AxisState(self.start_position[2]),
                    AxisState(z_apex),
                    fa,
                    fd,
                )
            elif t_apex - t >= min_t:
                z, vz, az = self.z_up.evaluate(t)
                z_up = solve_profile_414(t, t_apex, AxisState(z, vz, az), AxisState(z_apex), fa, fd)
            else:
                z_up = self.z_up  # apex too close to move: keep it, re-plan the descent
                z_apex = z_up.end.position
            z_down = solve_profile_414(t_apex, self.t_end, AxisState(z_apex), AxisState(zf), fa, fd)
            return z_up, z_down, zf, True
        if self.t_end - t < min_t:
            return self.z_up, self.z_down, self.target_position[2], False
        z, vz, az = self.z_down.evaluate(t)
        z_down = solve_profile_414(t, self.t_end, AxisState(z, vz, az), AxisState(zf), fa, fd)
        return self.z_up, z_down, zf, True


def _vec3(name: str, values: Vec3Like) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.shape != (3,):
        raise InvalidInputError(name, values, "expected 3 numbers [m]")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(name, values, "must be finite")
    return arr
