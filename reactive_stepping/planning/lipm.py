"""Analytic COG/ZMP sections of the linear inverted pendulum (paper eqs. 1–24).

Each section ``j`` of the gait (a single or double support phase, or a part of
one) lasts ``dT_j`` and has a constant ``omega_j`` (eq. 3). Its ZMP is the
quartic ``p(t) = sum_i P_i (t - T_j)^i`` (eq. 2) and its COG the closed-form
solution of ``x'' = omega^2 (x - p)`` (eqs. 4–8). Sections chain through the
transition matrices of eq. (13) (corrected by docs/equations.md), the elimination of
``P2, P3`` (eqs. 14–16, corrected signs) and the composition over ``m``
sections (eqs. 17–22, as written out in docs/equations.md). The ZMP fluctuation
``P4`` closes the terminal condition by eq. (24) (first and last sections,
default) or eq. (23) (all sections, minimum-norm pseudo-inverse).

API (everything is per horizontal axis; x and y share the same matrices)::

    sm = section_matrices(duration, omega)      # SectionMatrices, eqs. (13)/(16) as numpy
    comp = compose([sm_1, ..., sm_m])           # Composition, eqs. (17)-(22)
    comp.A_hat            # (2, 2)
    comp.B_hat            # (2, 2(m+1)), columns [p_1, pdot_1, ..., p_{m+1}, pdot_{m+1}]
    comp.C_hat            # (2, m), column j = Phi(j) Cbar_j
    comp.phi              # [Phi(1), ..., Phi(m)], Phi(m) = I
    r = comp.residual(x_end, x_start, p_hat)    # X(T_{m+1}) - A_hat X(T_1) - B_hat p_hat
    p4 = solve_p4(comp, r)                      # eq. (24); method=P4Method.ALL: eq. (23)
    p4 = solve_p4(comp, r, fixed=[q])           # section 1 keeps P4 = q; (24) on 2 and m
    trajs = chain_sections(durations, omegas, x_start, p_hat, p4)  # [SectionTrajectory]
    trajs[0].com_position(tau)                  # tau = local time in [0, duration] [s]
    trajs, p4, comp = plan_axis(durations, omegas, x_start, p_hat, x_end)  # all of it

States ``X = (x, xdot)`` and pass points ``p = (p, pdot)`` are 2-tuples of
floats [m, m/s]; ``p_hat`` is the flat list of eq. (18). The hot path works on
plain floats (numpy overhead dominates 2x2 algebra): :func:`reduced_section`
gives (Abar, B1bar, B2bar, Cbar) as row-major tuples, :func:`compose_reduced`,
:func:`compose_durations` (cached) and :func:`prepend_section` compose them,
:func:`chain_states` propagates X by eq. (15). Numpy views are built on demand.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from reactive_stepping.errors import InvalidInputError, SolverError

GRAVITY = 9.81  # [m/s^2]

# Below this |omega dT| the hyperbolic remainders are summed as Taylor series
# (the direct formulas cancel catastrophically for short sections).
_SERIES_LIMIT = 1.0  # [-]
_C5 = 1.0 / 120.0  # 1/5!
_C6 = 1.0 / 720.0  # 1/6!
_C7 = 1.0 / 5040.0  # 1/7!
_C8 = 1.0 / 40320.0  # 1/8!
_C9 = 1.0 / 362880.0  # 1/9!
_C10 = 1.0 / 3628800.0  # 1/10!
_C11 = 1.0 / 39916800.0  # 1/11!
_C12 = 1.0 / 479001600.0  # 1/12!
_C13 = 1.0 / 6227020800.0  # 1/13!
_C14 = 1.0 / 87178291200.0  # 1/14!
_C15 = 1.0 / 1307674368000.0  # 1/15!
_C16 = 1.0 / 20922789888000.0  # 1/16!
_C17 = 1.0 / 355687428096000.0  # 1/17!
_C18 = 1.0 / 6402373705728000.0  # 1/18!
_C19 = 1.0 / 121645100408832000.0  # 1/19!
_C20 = 1.0 / 2432902008176640000.0  # 1/20!
_C21 = 1.0 / 51090942171709440000.0  # 1/21!
_C22 = 1.0 / 1124000727777607680000.0  # 1/22!
_C23 = 1.0 / 25852016738884976640000.0  # 1/23!

Float2 = tuple[float, float]
Float4 = tuple[float, float, float, float]  # row-major 2x2: (m11, m12, m21, m22)
ReducedSection = tuple[Float4, Float4, Float4, Float2]  # (Abar, B1bar, B2bar, Cbar), eq. (16)


class P4Method(enum.Enum):
    """How the ZMP fluctuation P4 is distributed over the sections."""

    FIRST_LAST = "first_last"  # eq. (24): first and last sections only (default)
    ALL = "all"  # eq. (23): every section, minimum-norm pseudo-inverse


# --------------------------------------------------------------------------- inputs


def check_duration(duration: float, name: str = "duration") -> float:
    """Return ``duration`` as a float, or raise if it is not finite and > 0 [s]."""
    d = float(duration)
    if not math.isfinite(d) or d <= 0.0:
        raise InvalidInputError(name, duration, "must be a finite duration > 0 [s]")
    return d


def check_omega(omega: float, name: str = "omega") -> float:
    """Return ``omega`` as a float, or raise if it is not finite and > 0 [1/s]."""
    w = float(omega)
    if not math.isfinite(w) or w <= 0.0:
        raise InvalidInputError(name, omega, "must be a finite natural frequency > 0 [1/s]")
    return w


def _check_finite(name: str, values: Sequence[float]) -> None:
    for v in values:
        if not math.isfinite(v):
            raise InvalidInputError(name, tuple(values), "must be finite")


def section_height(com_height_start: float, com_height_end: float) -> float:
    """COG height of a section above the ZMP, eq. (3) as corrected (the average) [m].

    Args:
        com_height_start: ``z(T_j) - p_z(T_j)`` [m].
        com_height_end: ``z(T_{j+1}) - p_z(T_{j+1})`` [m].
    """
    return 0.5 * (float(com_height_start) + float(com_height_end))  # eq. (3), docs/equations.md


def omega_from_height(com_height: float, gravity: float = GRAVITY) -> float:
    """``omega = sqrt(g / z~)`` of eqs. (1)/(3) [1/s]; raises for a height <= 0."""
    z = float(com_height)
    if not math.isfinite(z) or z <= 0.0:
        raise InvalidInputError("com_height", com_height, "must be a finite height > 0 [m]")
    if not math.isfinite(gravity) or gravity <= 0.0:
        raise InvalidInputError("gravity", gravity, "must be finite and > 0 [m/s^2]")
    return math.sqrt(gravity / z)  # eq. (1)


# ------------------------------------------------------------ hyperbolic remainders


def hyperbolic_tails(x: float) -> tuple[float, float, float, float, float, float, float]:
    """``(cosh x, sinh x, cm1, cm2, cm4, sm1, sm3)`` with the Taylor remainders

    ``cm1 = cosh x - 1``, ``cm2 = cm1 - x^2/2``, ``cm4 = cm2 - x^4/24``,
    ``sm1 = sinh x - x``, ``sm3 = sm1 - x^3/6``, summed as series for |x| < 1 where
    the direct differences cancel catastrophically (short sections).
    """
    if abs(x) >= _SERIES_LIMIT:
        c = math.cosh(x)
        s = math.sinh(x)
        x2 = x * x
        cm1 = c - 1.0
        cm2 = cm1 - 0.5 * x2
        cm4 = cm2 - x2 * x2 / 24.0
        sm1 = s - x
        sm3 = sm1 - x2 * x / 6.0
        return c, s, cm1, cm2, cm4, sm1, sm3
    x2 = x * x
    # Horner forms of sum_{n >= 6, even} x^n/n! and sum_{n >= 5, odd} x^n/n!
    # (terms to x^22 / x^23: below double precision for |x| < 1)
    cm4 = x2 * x2 * x2 * (
        _C6 + x2 * (_C8 + x2 * (_C10 + x2 * (_C12 + x2 * (_C14 + x2 * (_C16 + x2 * (
            _C18 + x2 * (_C20 + x2 * _C22)))))))
    )
    sm3 = x2 * x2 * x * (
        _C5 + x2 * (_C7 + x2 * (_C9 + x2 * (_C11 + x2 * (_C13 + x2 * (_C15 + x2 * (
            _C17 + x2 * (_C19 + x2 * (_C21 + x2 * _C23))))))))
    )
    cm2 = cm4 + x2 * x2 / 24.0
    cm1 = cm2 + 0.5 * x2
    sm1 = sm3 + x2 * x / 6.0
    return 1.0 + cm1, x + sm1, cm1, cm2, cm4, sm1, sm3


# ---------------------------------------------------------------- one section


@dataclass(frozen=True)
class SectionMatrices:
    """Transition matrices of one section (eq. 13, docs/equations.md) and their reduction (eq. 16).

    ``[X(T_{j+1}); p(T_{j+1})] = [[A11, A12], [0, A22]] [X(T_j); p(T_j)]
    + [[B11, B12], [B21, B22]] [P2; P3; P4]`` and, after eliminating P2, P3 (eq. 14),
    ``X(T_{j+1}) = Abar X(T_j) + B1bar p(T_j) + B2bar p(T_{j+1}) + Cbar P4`` (eq. 15).

    Attributes:
        duration: dT_j [s].
        omega: omega_j [1/s].
        A11, A12, A22, B11, B21: (2, 2).
        B12, B22, Cbar: (2,).
        Abar, B1bar, B2bar: (2, 2).
    """

    duration: float
    omega: float
    A11: np.ndarray
    A12: np.ndarray
    A22: np.ndarray
    B11: np.ndarray
    B12: np.ndarray
    B21: np.ndarray
    B22: np.ndarray
    Abar: np.ndarray
    B1bar: np.ndarray
    B2bar: np.ndarray
    Cbar: np.ndarray

    @property
    def reduced(self) -> ReducedSection:
        """(Abar, B1bar, B2bar, Cbar) as row-major float tuples (the hot-path form)."""
        return _reduced(self.duration, self.omega)


def _raw(d: float, w: float) -> tuple[Float4, Float4, Float4, Float2, Float4, Float2]:
    """(A11, A12, B11, B12, B21, B22) of eq. (13), corrected in docs/equations.md, as floats."""
    c, s, cm1, cm2, cm4, sm1, sm3 = hyperbolic_tails(w * d)
    w2 = w * w
    w3 = w2 * w
    w4 = w2 * w2
    a11 = (c, s / w, w * s, c)
    a12 = (-cm1, -sm1 / w, -w * s, -cm1)  # [[1 - c, dT - s/w], [-w s, 1 - c]]
    # B11 = [[2/w^2 (1 - c) + dT^2, 6/w^2 (dT - s/w) + dT^3],
    #        [-2 s/w + 2 dT,       6/w^2 (1 - c) + 3 dT^2]]       eq. (13), docs/equations.md
    b11 = (-2.0 * cm2 / w2, -6.0 * sm3 / w3, -2.0 * sm1 / w, -6.0 * cm2 / w2)
    # B12 = [24/w^4 (1 - c) + 12/w^2 dT^2 + dT^4, 24/w^2 (dT - s/w) + 4 dT^3]  eq. (13)
    b12 = (-24.0 * cm4 / w4, -24.0 * sm3 / w3)
    d2 = d * d
    d3 = d2 * d
    b21 = (d2, d3, 2.0 * d, 3.0 * d2)
    b22 = (d2 * d2, 4.0 * d3)
    return a11, a12, b11, b12, b21, b22


def reduced_section(d: float, w: float) -> ReducedSection:
    """(Abar, B1bar, B2bar, Cbar) of eq. (16), corrected signs, as floats (not validated).

    The hot-path form of :func:`section_matrices` (row-major 2x2 tuples).
    """
    a11, a12, b11, b12, _b21, b22 = _raw(d, w)
    # B21^-1 = [[3/dT^2, -1/dT], [-2/dT^3, 1/dT^2]]  (det B21 = dT^4)
    i11 = 3.0 / (d * d)
    i12 = -1.0 / d
    i21 = -2.0 / (d * d * d)
    i22 = 1.0 / (d * d)
    # B2bar = B11 B21^-1                                              eq. (16)
    e11 = b11[0] * i11 + b11[1] * i21
    e12 = b11[0] * i12 + b11[1] * i22
    e21 = b11[2] * i11 + b11[3] * i21
    e22 = b11[2] * i12 + b11[3] * i22
    # B1bar = A12 - B11 B21^-1 A22, A22 = [[1, dT], [0, 1]]           eq. (16), docs/equations.md
    b1 = (a12[0] - e11, a12[1] - (e11 * d + e12), a12[2] - e21, a12[3] - (e21 * d + e22))
    # Cbar = B12 - B11 B21^-1 B22                                     eq. (16), docs/equations.md
    cbar = (b12[0] - (e11 * b22[0] + e12 * b22[1]), b12[1] - (e21 * b22[0] + e22 * b22[1]))
    return a11, b1, (e11, e12, e21, e22), cbar


_reduced = lru_cache(maxsize=256)(reduced_section)  # repeated full phases


def _m(t: Float4) -> np.ndarray:
    return np.array([[t[0], t[1]], [t[2], t[3]]])


def section_matrices(duration: float, omega: float) -> SectionMatrices:
    """Transition matrices of a section of ``duration`` [s] at ``omega`` [1/s] (eqs. 13, 16)."""
    d = check_duration(duration)
    w = check_omega(omega)
    a11, a12, b11, b12, b21, b22 = _raw(d, w)
    abar, b1, b2, cbar = _reduced(d, w)
    return SectionMatrices(
        duration=d,
        omega=w,
        A11=_m(a11),
        A12=_m(a12),
        A22=np.array([[1.0, d], [0.0, 1.0]]),
        B11=_m(b11),
        B12=np.array(b12),
        B21=_m(b21),
        B22=np.array(b22),
        Abar=_m(abar),
        B1bar=_m(b1),
        B2bar=_m(b2),
        Cbar=np.array(cbar),
    )


# ------------------------------------------------------------------ composition


def _mul(a: Float4, b: Float4) -> Float4:
    return (
        a[0] * b[0] + a[1] * b[2],
        a[0] * b[1] + a[1] * b[3],
        a[2] * b[0] + a[3] * b[2],
        a[2] * b[1] + a[3] * b[3],
    )


_IDENTITY: Float4 = (1.0, 0.0, 0.0, 1.0)


class Composition:
    """``X(T_{m+1}) = A_hat X(T_1) + B_hat p_hat + C_hat P4_hat`` (eqs. 17–22, docs/equations.md).

    ``p_hat = [p_1, pdot_1, p_2, pdot_2, ..., p_{m+1}, pdot_{m+1}]`` (eq. 18): pass
    point j is the ZMP position and velocity at T_j. Float tuples are the primary
    storage (``a_hat``, ``b_blocks``, ``c_cols``, ``phi_f``); the numpy matrices
    ``A_hat``, ``B_hat``, ``C_hat``, ``phi`` are built on first access.
    """

    __slots__ = ("__dict__", "a_hat", "b_blocks", "c_cols", "m", "phi_f")

    def __init__(
        self, a_hat: Float4, b_blocks: list[Float4], c_cols: list[Float2], phi_f: list[Float4]
    ) -> None:
        self.a_hat = a_hat
        self.b_blocks = b_blocks  # m+1 blocks (2x2) acting on (p_j, pdot_j)
        self.c_cols = c_cols  # m columns Phi(j) Cbar_j
        self.phi_f = phi_f  # Phi(1) .. Phi(m)
        self.m = len(c_cols)

    @cached_property
    def A_hat(self) -> np.ndarray:
        """(2, 2) = Abar_m ... Abar_1 (eq. 20)."""
        return _m(self.a_hat)

    @cached_property
    def B_hat(self) -> np.ndarray:
        """(2, 2(m+1)); block j = Phi(j) B1bar_j + Phi(j-1) B2bar_{j-1} (eq. 21)."""
        return np.hstack([_m(b) for b in self.b_blocks])

    @cached_property
    def C_hat(self) -> np.ndarray:
        """(2, m); column j = Phi(j) Cbar_j (eq. 22, docs/equations.md)."""
        return np.array(self.c_cols).T.copy()

    @cached_property
    def phi(self) -> list[np.ndarray]:
        """[Phi(1), ..., Phi(m)], Phi(j) = Abar_m ... Abar_{j+1}, Phi(m) = I."""
        return [_m(p) for p in self.phi_f]

    def residual(self, x_end: Float2, x_start: Float2, p_hat: Sequence[float]) -> Float2:
        """``X(T_{m+1}) - A_hat X(T_1) - B_hat p_hat`` (right-hand side of eqs. 23/24)."""
        a = self.a_hat
        r0 = x_end[0] - (a[0] * x_start[0] + a[1] * x_start[1])
        r1 = x_end[1] - (a[2] * x_start[0] + a[3] * x_start[1])
        k = 0
        for b in self.b_blocks:
            p = p_hat[k]
            v = p_hat[k + 1]
            r0 -= b[0] * p + b[1] * v
            r1 -= b[2] * p + b[3] * v
            k += 2
        return (r0, r1)


def compose_reduced(reduced: Sequence[ReducedSection]) -> Composition:
    """:func:`compose` from (Abar, B1bar, B2bar, Cbar) float tuples (hot path)."""
    m = len(reduced)
    if m < 1:
        raise InvalidInputError("sections", m, "need at least one section")
    phi: list[Float4] = [_IDENTITY] * m
    for j in range(m - 2, -1, -1):  # Phi(j) = Phi(j+1) Abar_{j+1}, 0-based
        phi[j] = _mul(phi[j + 1], reduced[j + 1][0])
    a_hat = _mul(phi[0], reduced[0][0])  # eq. (20)
    blocks: list[Float4] = []
    cols: list[Float2] = []
    for j in range(m + 1):
        acc = (0.0, 0.0, 0.0, 0.0)
        if j < m:
            acc = _mul(phi[j], reduced[j][1])  # Phi(j) B1bar_j
        if j > 0:
            t = _mul(phi[j - 1], reduced[j - 1][2])  # Phi(j-1) B2bar_{j-1}
            acc = (acc[0] + t[0], acc[1] + t[1], acc[2] + t[2], acc[3] + t[3])
        blocks.append(acc)  # eq. (21), docs/equations.md
    for j in range(m):
        p = phi[j]
        c = reduced[j][3]
        cols.append((p[0] * c[0] + p[1] * c[1], p[2] * c[0] + p[3] * c[1]))  # eq. (22)
    return Composition(a_hat, blocks, cols, phi)


def prepend_section(first: ReducedSection, tail: Composition) -> Composition:
    """The composition of ``[first] + tail sections`` from the tail's (eqs. 17–22).

    Phi(1) of the whole is the tail's A_hat; the tail's blocks, columns and Phi
    are reused, so a re-plan whose later sections did not change costs a few
    2x2 products.
    """
    abar, b1, b2, cbar = first
    phi1 = tail.a_hat  # Phi(1) = Abar_m ... Abar_2
    f0, f1, f2, f3 = phi1
    a_hat = (  # Phi(1) Abar_1, eq. (20)
        f0 * abar[0] + f1 * abar[2], f0 * abar[1] + f1 * abar[3],
        f2 * abar[0] + f3 * abar[2], f2 * abar[1] + f3 * abar[3],
    )
    blk0 = (  # Phi(1) B1bar_1
        f0 * b1[0] + f1 * b1[2], f0 * b1[1] + f1 * b1[3],
        f2 * b1[0] + f3 * b1[2], f2 * b1[1] + f3 * b1[3],
    )
    tb = tail.b_blocks[0]  # Phi(2) B1bar_2 of the tail
    blk1 = (  # Phi(1) B2bar_1 + Phi(2) B1bar_2, eq. (21)
        f0 * b2[0] + f1 * b2[2] + tb[0], f0 * b2[1] + f1 * b2[3] + tb[1],
        f2 * b2[0] + f3 * b2[2] + tb[2], f2 * b2[1] + f3 * b2[3] + tb[3],
    )
    col0 = (f0 * cbar[0] + f1 * cbar[1], f2 * cbar[0] + f3 * cbar[1])  # Phi(1) Cbar_1
    return Composition(
        a_hat, [blk0, blk1, *tail.b_blocks[1:]], [col0, *tail.c_cols], [phi1, *tail.phi_f]
    )


@lru_cache(maxsize=128)
def compose_durations(
    durations: tuple[float, ...], omega: float
) -> tuple[Composition, tuple[ReducedSection, ...]]:
    """Composition and reduced matrices of sections of ``durations`` at one ``omega`` (cached).

    Re-planning reuses it for the sections after the first, which only change
    when the current phase does.
    """
    reduced = tuple(_reduced(d, omega) for d in durations)
    return compose_reduced(reduced), reduced


def compose(sections: Sequence[SectionMatrices]) -> Composition:
    """Compose m sections into eq. (17): A_hat, B_hat, C_hat and Phi(j)."""
    return compose_reduced([s.reduced for s in sections])


# ------------------------------------------------------------------- P4, eqs. 23/24

# Relative singularity threshold of the 2x2 systems of eqs. (23)/(24).
_SINGULAR_RTOL = 1e-14  # [-]


def solve_p4(
    comp: Composition,
    residual: Float2,
    method: P4Method = P4Method.FIRST_LAST,
    *,
    fixed: Sequence[float] = (),
) -> list[float]:
    """ZMP fluctuations P4_hat (length m) that close the terminal condition.

    Args:
        comp: The composition of the horizon.
        residual: ``X(T_{m+1}) - A_hat X(T_1) - B_hat p_hat`` [m, m/s].
        method: eq. (24) (first and last sections) or eq. (23) (all, pseudo-inverse).
        fixed: Known P4 of the first ``len(fixed)`` sections (e.g. a first section too
            short to carry a fluctuation keeps the quartic it is executing); the
            fluctuation then starts at section ``len(fixed) + 1`` (eq. 24 on that
            section and the last one; eq. 23 over the remaining ones).

    Raises:
        SolverError: when the 2x2 system is singular (e.g. m = 1 with eq. 24).
    """
    m = comp.m
    f = len(fixed)
    r0, r1 = residual
    cols = comp.c_cols
    for j in range(f):
        c = cols[j]
        q = fixed[j]
        r0 -= c[0] * q
        r1 -= c[1] * q
    if method is P4Method.FIRST_LAST:
        if m - f < 2:
            raise SolverError(f"eq. (24) needs m >= 2 free sections, got m = {m} with {f} fixed")
        c1 = cols[f]  # Phi(1) Cbar_1 (first free section)
        cm = cols[-1]  # Cbar_m
        det = c1[0] * cm[1] - cm[0] * c1[1]
        scale = math.hypot(c1[0], c1[1]) * math.hypot(cm[0], cm[1])
        if not abs(det) > _SINGULAR_RTOL * scale:
            raise SolverError(f"eq. (24) matrix is singular (det = {det!r})")
        p4 = [0.0] * m
        for j in range(f):
            p4[j] = float(fixed[j])
        p4[f] = (cm[1] * r0 - cm[0] * r1) / det  # eq. (24), docs/equations.md
        p4[-1] = (-c1[1] * r0 + c1[0] * r1) / det
        return p4
    if m - f < 1:
        raise SolverError(f"eq. (23) needs a free section, got m = {m} with {f} fixed")
    # eq. (23): P4 = C^+ r = C^T (C C^T)^-1 r, computed as C = L Q (Gram-Schmidt of
    # the two rows of C, orthogonalized twice) so that the conditioning of C C^T
    # (squared, ~1e12 over a 3-step horizon) is never formed: P4 = Q^T L^-1 r.
    a = [c[0] for c in comp.c_cols[f:]]
    b = [c[1] for c in comp.c_cols[f:]]
    na = math.sqrt(math.fsum(v * v for v in a))
    if not na > 0.0:
        raise SolverError("eq. (23): C_hat has a zero position row")
    q1 = [v / na for v in a]
    l21 = 0.0
    for _ in range(2):  # classical Gram-Schmidt, twice
        proj = math.fsum(u * v for u, v in zip(q1, b, strict=True))
        l21 += proj
        b = [v - proj * u for u, v in zip(q1, b, strict=True)]
    nb = math.sqrt(math.fsum(v * v for v in b))
    if not nb > _SINGULAR_RTOL * math.sqrt(math.fsum(c[1] * c[1] for c in comp.c_cols[f:])):
        raise SolverError(f"eq. (23): C_hat is rank deficient (residual row norm {nb!r})")
    y1 = r0 / na
    y2 = (r1 - l21 * y1) / nb
    return [*map(float, fixed), *(y1 * u + y2 * v / nb for u, v in zip(q1, b, strict=True))]


# ----------------------------------------------------------- section trajectory


class SectionTrajectory:
    """COG and ZMP of one section as closed forms of local time ``tau`` in [0, duration].

    ZMP (eq. 2): ``p = P0 + P1 tau + P2 tau^2 + P3 tau^3 + P4 tau^4``.
    COG (eq. 4): ``x = V cosh(w tau) + W sinh(w tau) + (P0 + 2 P2/w^2 + 24 P4/w^4)
    + (P1 + 6 P3/w^2) tau + (P2 + 12 P4/w^2) tau^2 + P3 tau^3 + P4 tau^4``.

    It is evaluated in the algebraically equal form (the rows of eq. 13 at ``tau``)
    ``x = x0 c + xd0 s/w - P0 cm1 - P1 sm1/w - 2 P2 cm2/w^2 - 6 P3 sm3/w^3
    - 24 P4 cm4/w^4`` (see :func:`hyperbolic_tails`), which does not cancel when
    P2, P3 are large (short sections).

    Attributes:
        duration: [s]. omega: [1/s].
        com_start: (x, xdot) at tau = 0 [m, m/s].
        P: (P0, P1, P2, P3, P4) [m, m/s, m/s^2, m/s^3, m/s^4].
    """

    __slots__ = ("P", "com_start", "duration", "omega")

    def __init__(
        self,
        duration: float,
        omega: float,
        com_start: Float2,
        P: tuple[float, float, float, float, float],
    ) -> None:
        self.duration = duration
        self.omega = omega
        self.com_start = com_start
        self.P = P

    @property
    def V(self) -> float:
        """V of eq. (7) [m]."""
        P = self.P
        w2 = self.omega * self.omega
        return self.com_start[0] - P[0] - 2.0 * P[2] / w2 - 24.0 * P[4] / (w2 * w2)

    @property
    def W(self) -> float:
        """W of eq. (8) [m]."""
        P = self.P
        w = self.omega
        return (self.com_start[1] - P[1] - 6.0 * P[3] / (w * w)) / w

    @classmethod
    def from_boundary(
        cls,
        duration: float,
        omega: float,
        com_start: Float2,
        zmp_start: Float2,
        zmp_end: Float2,
        p4: float,
    ) -> SectionTrajectory:
        """The section that starts at COG ``com_start`` = (x, xdot) and ZMP ``zmp_start`` =
        (p, pdot) and whose ZMP ends at ``zmp_end`` with fluctuation ``p4`` (eqs. 5, 6, 14)."""
        d = duration
        p0, p1 = zmp_start  # eqs. (5), (6)
        # eq. (14): [P2, P3] = B21^-1 (p(T_{j+1}) - A22 p(T_j) - B22 P4)
        d2 = d * d
        r0 = zmp_end[0] - p0 - d * p1 - d2 * d2 * p4
        r1 = zmp_end[1] - p1 - 4.0 * d2 * d * p4
        p2 = 3.0 * r0 / d2 - r1 / d
        p3 = -2.0 * r0 / (d2 * d) + r1 / d2
        return cls(d, omega, com_start, (p0, p1, p2, p3, p4))

    # -- evaluation (tau: local time [s]) --
    def com_state(self, tau: float) -> Float2:
        """(x, xdot)(tau) [m, m/s] (eq. 4 and its derivative)."""
        return self.com_state_from_tails(hyperbolic_tails(self.omega * tau))

    def com_state_from_tails(
        self, tails: tuple[float, float, float, float, float, float, float]
    ) -> Float2:
        """(x, xdot) from ``hyperbolic_tails(omega * tau)`` (shared by both planes)."""
        P = self.P
        w = self.omega
        x0, v0 = self.com_start
        c, s, cm1, cm2, cm4, sm1, sm3 = tails
        w2 = w * w
        w3 = w2 * w
        pos = (
            x0 * c
            + v0 * s / w
            - P[0] * cm1
            - P[1] * sm1 / w
            - 2.0 * P[2] * cm2 / w2
            - 6.0 * P[3] * sm3 / w3
            - 24.0 * P[4] * cm4 / (w2 * w2)
        )
        vel = (
            x0 * w * s
            + v0 * c
            - P[0] * w * s
            - P[1] * cm1
            - 2.0 * P[2] * sm1 / w
            - 6.0 * P[3] * cm2 / w2
            - 24.0 * P[4] * sm3 / w3
        )
        return (pos, vel)

    def com_position(self, tau: float) -> float:
        """x(tau) [m], eq. (4)."""
        return self.com_state(tau)[0]

    def com_velocity(self, tau: float) -> float:
        """xdot(tau) [m/s]."""
        return self.com_state(tau)[1]

    def com_acceleration(self, tau: float) -> float:
        """xddot(tau) = omega^2 (x - p) [m/s^2], eq. (1)."""
        return self.omega * self.omega * (self.com_state(tau)[0] - self.zmp_position(tau))

    def zmp_position(self, tau: float) -> float:
        """p(tau) [m], eq. (2)."""
        P = self.P
        return P[0] + tau * (P[1] + tau * (P[2] + tau * (P[3] + tau * P[4])))

    def zmp_velocity(self, tau: float) -> float:
        """pdot(tau) [m/s]."""
        P = self.P
        return P[1] + tau * (2.0 * P[2] + tau * (3.0 * P[3] + tau * 4.0 * P[4]))

    def zmp_acceleration(self, tau: float) -> float:
        """pddot(tau) [m/s^2]."""
        P = self.P
        return 2.0 * P[2] + tau * (6.0 * P[3] + tau * 12.0 * P[4])

    def zmp_state(self, tau: float) -> Float2:
        """(p, pdot)(tau) [m, m/s]."""
        return (self.zmp_position(tau), self.zmp_velocity(tau))

    def __repr__(self) -> str:
        return (
            f"SectionTrajectory(duration={self.duration!r}, omega={self.omega!r}, "
            f"com_start={self.com_start!r}, P={self.P!r})"
        )


def chain_states(
    reduced: Sequence[ReducedSection],
    com_start: Float2,
    p_hat: Sequence[float],
    p4: Sequence[float],
) -> list[Float2]:
    """COG states X(T_1) .. X(T_{m+1}) by eq. (15), section after section."""
    x, v = com_start
    out: list[Float2] = [(x, v)]
    k = 0
    for (a, b1, b2, c), q in zip(reduced, p4, strict=True):
        p0 = p_hat[k]
        d0 = p_hat[k + 1]
        p1 = p_hat[k + 2]
        d1 = p_hat[k + 3]
        x, v = (
            a[0] * x + a[1] * v + b1[0] * p0 + b1[1] * d0 + b2[0] * p1 + b2[1] * d1 + c[0] * q,
            a[2] * x + a[3] * v + b1[2] * p0 + b1[3] * d0 + b2[2] * p1 + b2[3] * d1 + c[1] * q,
        )
        out.append((x, v))
        k += 2
    return out


def chain_sections(
    durations: Sequence[float],
    omegas: Sequence[float],
    com_start: Float2,
    p_hat: Sequence[float],
    p4: Sequence[float],
) -> list[SectionTrajectory]:
    """Build the m section trajectories from X(T_1), the pass points and P4 (eqs. 5–8, 14).

    Each section starts at the end state of the previous one (eqs. 9–12).
    """
    out: list[SectionTrajectory] = []
    com = com_start
    for j, (d, w) in enumerate(zip(durations, omegas, strict=True)):
        k = 2 * j
        traj = SectionTrajectory.from_boundary(
            d, w, com, (p_hat[k], p_hat[k + 1]), (p_hat[k + 2], p_hat[k + 3]), p4[j]
        )
        out.append(traj)
        com = traj.com_state(d)
    return out


def plan_axis(
    durations: Sequence[float],
    omegas: Sequence[float],
    com_start: Float2,
    p_hat: Sequence[float],
    com_end: Float2,
    method: P4Method = P4Method.FIRST_LAST,
) -> tuple[list[SectionTrajectory], list[float], Composition]:
    """One axis planned end to end (validating inputs): sections, P4_hat and composition.

    Args:
        durations, omegas: Per section [s], [1/s].
        com_start: X(T_1) = (x, xdot) [m, m/s].
        p_hat: 2(m+1) pass-point values [p_1, pdot_1, ..., p_{m+1}, pdot_{m+1}].
        com_end: Terminal condition X(T_{m+1}) [m, m/s].
        method: eq. (24) or (23).
    """
    m = len(durations)
    if len(omegas) != m:
        raise InvalidInputError("omegas", len(omegas), f"need one per section ({m})")
    if len(p_hat) != 2 * (m + 1):
        raise InvalidInputError("p_hat", len(p_hat), f"need 2(m+1) = {2 * (m + 1)} values")
    ds = [check_duration(d, f"durations[{j}]") for j, d in enumerate(durations)]
    ws = [check_omega(w, f"omegas[{j}]") for j, w in enumerate(omegas)]
    _check_finite("com_start", com_start)
    _check_finite("com_end", com_end)
    _check_finite("p_hat", p_hat)
    comp = compose_reduced([_reduced(d, w) for d, w in zip(ds, ws, strict=True)])
    p4 = solve_p4(comp, comp.residual(com_end, com_start, p_hat), method)
    return chain_sections(ds, ws, com_start, p_hat, p4), p4, comp
