"""Constraint rows of the footstep QP on the ZMP of the horizon's sections.

Every row is ``lo <= G s <= hi`` on the decision vector of
:func:`reactive_stepping.footstep.qp.build_footstep_qp` (layout per plane:
u (n_u), f (m), o (n_o)). A section's ZMP is the Hermite interpolation of its
end pass points (P4 = 0, eq. 14) plus the fluctuation bump ``f b(tau)`` with
``b = 16 tau^2 (dT - tau)^2 / dT^4`` (eq. 2 with 14); pass points are eq. (29).

* :func:`sole_rows`: single-support sections inside their stance sole, sampled
  (``ZMP_SAMPLES``, plus ``EARLY_SAMPLES`` in the section being executed), and the
  shifted pass points inside their sole.
* :func:`double_support_rows`: the first section, when a double support, inside
  the hull of both soles (:mod:`reactive_stepping.footstep.hulls`).
* :func:`stance_zmp_rows`: the first section inside the stance sole, on the
  fluctuation alone (analysis and tests).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from reactive_stepping.footstep.hulls import double_support_feet, support_hull
from reactive_stepping.planning.gait import PhaseKind, Walk
from reactive_stepping.planning.lipm import Float2
from reactive_stepping.planning.planner import HorizonPlan
from reactive_stepping.reference import Footstep

ZMP_SAMPLES = (
    0.25,
    0.5,
    0.75,
)  # fractions of a single-support section where the ZMP is kept in the sole
EARLY_SAMPLES = (0.005, 0.015, 0.04, 0.1)  # [s] extra samples at the start of the current section
HULL_EDGES_MAX = 8  # [-] edges of the convex hull of two rectangles, at most
N_PLANES = 2  # [-] x and y


def sample_times(d: float, tau0: float, first: bool) -> list[float]:
    """Local times [s] of the ZMP-in-sole rows of a single-support section.

    Always ``len(ZMP_SAMPLES)`` (+ ``len(EARLY_SAMPLES)`` when ``first``) times, so that
    the footstep QP keeps its row count over a phase: an early sample that would fall
    after the first regular one is placed on it (a duplicate row, the same bound).
    """
    taus = [tau0 + a * (d - tau0) for a in ZMP_SAMPLES]
    if first:
        taus += [min(tau0 + e, taus[0]) for e in EARLY_SAMPLES]
    return taus


def hermite(p0: Float2, p1: Float2, d: float, tau: float) -> float:
    """Cubic Hermite ZMP from (p, pdot) = p0 to p1 over ``d`` at ``tau`` (P4 = 0, eq. 14)."""
    s = tau / d
    s2 = s * s
    s3 = s2 * s
    return (
        (2 * s3 - 3 * s2 + 1) * p0[0]
        + (s3 - 2 * s2 + s) * d * p0[1]
        + (-2 * s3 + 3 * s2) * p1[0]
        + (s3 - s2) * d * p1[1]
    )


def hermite_basis(u: Any, d: float) -> tuple[Any, Any, Any, Any]:
    """Cubic Hermite basis (h00, h10, h01, h11) at u = tau / d of a section of length d [s].

    The ZMP of a section with P4 = 0 (eq. 2 with P2, P3 from eq. 14) is
    h00 p0 + h10 pdot0 + h01 p1 + h11 pdot1; ``u`` may be a float or an array.
    """
    u2 = u * u
    u3 = u2 * u
    h00 = 2.0 * u3 - 3.0 * u2 + 1.0
    return h00, (u3 - 2.0 * u2 + u) * d, 1.0 - h00, (u3 - u2) * d


def double_support_rows(
    base: HorizonPlan,
    walk: Walk,
    footsteps: Sequence[Footstep],
    free: tuple[int, ...],
    t: float,
    half: tuple[float, float],
    shifts: tuple[int, ...],
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """ZMP of the first section inside both soles' hull when it is a double support."""
    q0 = base.end_phases[0]
    if q0 < 0:
        return None
    feet = double_support_feet(walk, footsteps, q0)
    if feet is None:
        return None
    normals, offsets = support_hull(feet, half)
    if normals.shape[0] < HULL_EDGES_MAX:  # constant row count: repeat an edge (same bound)
        extra = HULL_EDGES_MAX - normals.shape[0]
        normals = np.vstack([normals, np.repeat(normals[:1], extra, axis=0)])
        offsets = np.concatenate([offsets, np.repeat(offsets[:1], extra)])
    pp = base.pass_points
    K, off, vel = pp.K, pp.offset, pp.velocity
    n_u, m = len(free), base.m
    k = n_u + m + len(shifts)
    o1 = n_u + m + shifts.index(1) if 1 in shifts else -1
    d = base.durations[0]
    x = np.array(sample_times(d, 0.0, True)) / d
    x2, x3 = x * x, x * x * x
    h00 = 2 * x3 - 3 * x2 + 1
    h10 = (x3 - 2 * x2 + x) * d
    h01 = 1.0 - h00
    h11 = (x3 - x2) * d
    b = 16.0 * x2 * (1.0 - x) ** 2
    coef_u = np.outer(h00, K[0]) + np.outer(h01, K[1])  # (n_s, n_u)
    fixed = (
        np.outer(h00, off[0])
        + np.outer(h01, off[1])
        + np.outer(h10, vel[0])
        + np.outer(h11, vel[1])
    )  # (n_s, 2)
    n_s, n_e = x.size, normals.shape[0]
    g = np.zeros((n_s, n_e, 2 * k))
    for plane in (0, 1):
        n_p = normals[:, plane]
        c0 = plane * k
        g[:, :, c0 : c0 + n_u] = coef_u[:, None, :] * n_p[None, :, None]
        g[:, :, c0 + n_u] = b[:, None] * n_p[None, :]
        if o1 >= 0:
            g[:, :, c0 + o1] = h01[:, None] * n_p[None, :]
    hi = offsets[None, :] - fixed @ normals.T  # (n_s, n_e)
    return g.reshape(n_s * n_e, 2 * k), np.full(n_s * n_e, -math.inf), hi.ravel()


def single_sections(base: HorizonPlan, walk: Walk) -> list[int]:
    """Sections of the horizon that end a single support (their ZMP must stay in the sole;
    the leading ``n_fixed`` ones keep the fluctuation they execute, see ``plan_horizon``)."""
    out = []
    for j, q in enumerate(base.end_phases):
        if q >= 0 and walk.phases[q].kind is PhaseKind.SINGLE:
            out.append(j)
    return out


def sole_rows(
    base: HorizonPlan,
    walk: Walk,
    footsteps: Sequence[Footstep],
    free: tuple[int, ...],
    t: float,
    sections: list[int],
    half: tuple[float, float],
    *,
    shift: bool,
) -> tuple[tuple[int, ...], tuple[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """ZMP of every single-support section inside its sole, with shiftable pass points.

    Section j runs from pass point j to j+1 (rows of K). Its ZMP is the Hermite
    interpolation of the end points (P4 = 0, eq. 14) plus the fluctuation bump
    ``f b(tau)``; pass points on a sole may shift by o inside it (the ZMP offsets
    v_i, v_f of eqs. 25–26 become decisions within the sole). Relative to the sole
    the footstep itself cancels (both ends move with it), so the rows act on f and o.
    Returns (shifted pass-point rows, (G, lo, hi), section of each row) in the layout
    of :func:`build_footstep_qp`.
    """
    pp = base.pass_points
    K = pp.K
    off = pp.offset
    vel = pp.velocity
    n_u = len(free)
    m = base.m
    col = {kk: c for c, kk in enumerate(free)}
    shifted: list[int] = []
    if shift:
        for j in sections:
            for r in (j, j + 1):
                if r >= 1 and r not in shifted:
                    shifted.append(r)
        shifted.sort()
    n_o = len(shifted)
    k = n_u + m + n_o
    o_col = {r: n_u + m + q for q, r in enumerate(shifted)}
    parts = []
    half_arr = np.array(half)
    for j in sections:
        phase = walk.phases[base.end_phases[j]]
        s_k = phase.step - 1  # stance footstep of this single support
        stance = footsteps[s_k]
        if j == 0:  # the section being executed: its samples start now
            tau0 = max(phase.t_start - t, 0.0)
            parts.append(
                _section_sole_rows(
                    j, tau0, base, K, off, vel, stance, col.get(s_k), o_col, k, n_u, half_arr
                )
            )
            continue
        # later sections depend on the tick only through the phase skeleton: keyed by value
        key = (
            j,
            base.durations[j],
            K[j].tobytes(),
            K[j + 1].tobytes(),
            off[j : j + 2].tobytes(),
            vel[j : j + 2].tobytes(),
            stance.position[:2] if s_k not in col else None,  # a free sole cancels out
            stance.yaw,
            col.get(s_k),
            o_col.get(j),
            o_col.get(j + 1),
            k,
            n_u,
            half,
        )
        block = _SECTION_ROWS.get(key)
        if block is None:
            block = _section_sole_rows(
                j, 0.0, base, K, off, vel, stance, col.get(s_k), o_col, k, n_u, half_arr
            )
            if len(_SECTION_ROWS) >= _SECTION_ROWS_SIZE:
                _SECTION_ROWS.clear()
            _SECTION_ROWS[key] = block
        parts.append(block)
    return (
        tuple(shifted),
        (
            np.vstack([q[0] for q in parts]),
            np.concatenate([q[1] for q in parts]),
            np.concatenate([q[2] for q in parts]),
        ),
        np.concatenate([q[3] for q in parts]),
    )


_SECTION_ROWS: dict[tuple[object, ...], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
_SECTION_ROWS_SIZE = 256  # [-] cached section blocks (a few per phase)


def _section_sole_rows(
    j: int,
    tau0: float,
    base: HorizonPlan,
    K: np.ndarray,
    off: np.ndarray,
    vel: np.ndarray,
    stance: Footstep,
    stance_col: int | None,
    o_col: dict[int, int],
    k: int,
    n_u: int,
    half_arr: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(G, lo, hi, section) of single-support section j (see :func:`sole_rows`); its samples
    start at ``tau0`` [s] into the section. The arrays are shared by the cache: not written."""
    c, sn = math.cos(stance.yaw), math.sin(stance.yaw)
    axes = np.array([[c, sn], [-sn, c]])  # sole forward, lateral (rows)
    fixed_center = np.zeros(2) if stance_col is not None else np.array(stance.position[:2])
    d = base.durations[j]
    x = np.array(sample_times(d, tau0, j == 0)) / d
    x2 = x * x
    h00, h10, h01, h11 = hermite_basis(x, d)  # P4 = 0, eq. (14)
    b = 16.0 * x2 * (1.0 - x) ** 2  # fluctuation bump, peak 1 at mid-section
    outer = np.multiply.outer
    coef_u = outer(h00, K[j]) + outer(h01, K[j + 1])  # (n_s, n_u)
    if stance_col is not None:
        coef_u[:, stance_col] -= 1.0  # relative to the (moving) sole: cancels
    fixed = (
        outer(h00, off[j]) + outer(h01, off[j + 1]) + outer(h10, vel[j]) + outer(h11, vel[j + 1])
    ) - fixed_center  # (n_s, 2)
    n_s = x.size
    # sample, sole axis, plane, decision of the plane: one broadcast per block of columns
    g4 = np.zeros((n_s, 2, N_PLANES, k))
    g4[:, :, :, :n_u] = coef_u[:, None, None, :] * axes[None, :, :, None]
    g4[:, :, :, n_u + j] = b[:, None, None] * axes[None]
    if j in o_col:
        g4[:, :, :, o_col[j]] = h00[:, None, None] * axes[None]
    if j + 1 in o_col:
        g4[:, :, :, o_col[j + 1]] = h01[:, None, None] * axes[None]
    g = g4.reshape(n_s, 2, N_PLANES * k)
    val = fixed @ axes.T  # (n_s, 2)
    blocks = [g.reshape(2 * n_s, 2 * k)]
    lo_parts = [(-half_arr[None, :] - val).ravel()]
    hi_parts = [(half_arr[None, :] - val).ravel()]
    sec_parts = [np.full(2 * n_s, j)]
    # the shifted pass points stay inside this sole
    for r in (j, j + 1):
        if r not in o_col:
            continue
        rel = off[r] - fixed_center  # v_bar of the point
        gs = np.zeros((2, 2 * k))
        gs[:, o_col[r]] = axes[:, 0]
        gs[:, k + o_col[r]] = axes[:, 1]
        v = axes @ rel
        blocks.append(gs)
        lo_parts.append(-half_arr - v)
        hi_parts.append(half_arr - v)
        sec_parts.append(np.full(2, j))
    return (
        np.vstack(blocks),
        np.concatenate(lo_parts),
        np.concatenate(hi_parts),
        np.concatenate(sec_parts),
    )


def stance_zmp_rows(
    base: HorizonPlan, stance_sole: tuple[np.ndarray, float, float, float], tau0: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rows keeping the first section's ZMP inside the stance sole at sample times
    of its single-support part ``[tau0, dT]``.

    ZMP(tau) = H(tau) + h01(tau) o + f b(tau) with H the fluctuation-free Hermite part
    (end points of a single support on a landed foot), o the shift of the end pass
    point and b = 16 tau^2 (dT - tau)^2 / dT^4. Returns (G_f, lo, hi, G_o).
    """
    center, yaw, half_l, half_w = stance_sole
    d = base.durations[0]
    px, py = base.p_hat_x, base.p_hat_y
    axes = (np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)]))
    rows: list[np.ndarray] = []
    rows_o: list[np.ndarray] = []
    lo: list[float] = []
    hi: list[float] = []
    for a in ZMP_SAMPLES:
        tau = tau0 + a * (d - tau0)
        frac = tau / d
        h = np.array(
            [
                hermite((px[0], px[1]), (px[2], px[3]), d, tau),
                hermite((py[0], py[1]), (py[2], py[3]), d, tau),
            ]
        )
        b = 16.0 * frac * frac * (1.0 - frac) * (1.0 - frac)
        h01 = -2.0 * frac**3 + 3.0 * frac**2
        for axis, half in zip(axes, (half_l, half_w), strict=True):
            off = float(axis @ (h - center))
            rows.append(b * axis)
            rows_o.append(h01 * axis)
            lo.append(-half - off)
            hi.append(half - off)
    return np.array(rows), np.array(lo), np.array(hi), np.array(rows_o)
