"""Whether the analytic plan (eq. 24) already respects every bound of the footstep QP.

When it does, s_ref = (u_ref, eq. 24 fluctuation) satisfies (30) by construction
and is the optimum of (31): eq. (32)'s correction vanishes and no QP is solved.
What does not change within a phase is prepared once per skeleton
(:class:`FeasibilityTail`); per tick only the P4 terms and the current section
are evaluated.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from reactive_stepping.footstep.hulls import double_support_feet, support_hull_edges
from reactive_stepping.footstep.qp import FootstepQPConfig
from reactive_stepping.footstep.rows import hermite_basis, sample_times, single_sections
from reactive_stepping.planning.gait import PhaseKind, Walk
from reactive_stepping.planning.planner import HorizonPlan
from reactive_stepping.reference import Footstep


@dataclass(slots=True)
class FeasibilityTail:
    """What :func:`analytic_plan_feasible` checks that does not change within a phase.

    Sections 2..m of a horizon (their timing, pass points and stance soles come from
    the planner's per-phase skeleton) and the reach of the free footsteps depend on
    the tick only through P4, so their Hermite parts are evaluated once per skeleton.
    The entry holds the objects whose identity keys it, so their ids are not reused.
    """

    end_phases: list[int]
    footsteps: Sequence[Footstep]
    walk: Walk
    qp_cfg: FootstepQPConfig
    fluctuation: list[tuple[int, float, float, float]]  # (section, scale, lx, ly), j >= 1
    sole: list[tuple[int, float, float, float, float, float, float, float]]
    # per sample of a single support j >= 1: (j, Hermite x, Hermite y, bump, cos, sin,
    # sole x, sole y) with the Hermite sums in the order of the per-tick formula
    reach_ok: bool


_FEASIBILITY_TAILS: dict[tuple[object, ...], FeasibilityTail] = {}
_FEASIBILITY_CACHE_SIZE = 64  # [-] entries (a few per phase: base and held plans)
FEASIBILITY_TOL = 1e-9  # [m] slack of the bound checks of the analytic plan


def _reach_ok(
    base: HorizonPlan, walk: Walk, footsteps: Sequence[Footstep], qp_cfg: FootstepQPConfig
) -> bool:
    """Reach and no-crossing of every free footstep relative to its predecessor."""
    tol = FEASIBILITY_TOL
    width = walk.config.step_width
    lat_lo = max(width - qp_cfg.reach_inward, qp_cfg.min_foot_separation)
    lat_hi = max(width + qp_cfg.reach_outward, lat_lo)
    for k in base.pass_points.free_steps:
        prev = footsteps[k - 1]
        cur = footsteps[k]
        dx = cur.position[0] - prev.position[0]
        dy = cur.position[1] - prev.position[1]
        c, s = math.cos(prev.yaw), math.sin(prev.yaw)
        fwd = c * dx + s * dy
        lat = cur.side.lateral_sign * (-s * dx + c * dy)
        if not (-qp_cfg.reach_backward - tol <= fwd <= qp_cfg.reach_forward + tol):
            return False
        if not (lat_lo - tol <= lat <= lat_hi + tol):
            return False
    return True


def _fluctuation_limits(single: bool, qp_cfg: FootstepQPConfig) -> tuple[float, float]:
    if single:
        return qp_cfg.max_fluctuation_x, qp_cfg.max_fluctuation_y
    return qp_cfg.max_fluctuation_double_x, qp_cfg.max_fluctuation_double_y


def _checks_sole(j: int, q: int, walk: Walk, sole: bool) -> bool:
    """Whether section j's ZMP is checked against a sole/hull instead of its fluctuation."""
    return sole and q >= 0 and (j == 0 or walk.phases[q].kind is PhaseKind.SINGLE)


def _feasibility_tail(
    base: HorizonPlan,
    walk: Walk,
    footsteps: Sequence[Footstep],
    qp_cfg: FootstepQPConfig,
    sole_half_extents: tuple[float, float] | None,
) -> FeasibilityTail:
    key = (
        id(base.end_phases),
        id(footsteps),
        id(walk),
        id(qp_cfg),
        sole_half_extents,
        tuple(base.p_hat_x[2:]),
        tuple(base.p_hat_y[2:]),
        tuple(base.durations[1:]),
    )
    entry = _FEASIBILITY_TAILS.get(key)
    if (
        entry is not None
        and entry.end_phases is base.end_phases
        and entry.footsteps is footsteps
        and entry.walk is walk
        and entry.qp_cfg is qp_cfg
    ):
        return entry
    phases = walk.phases
    sole = sole_half_extents is not None
    fluctuation = []
    for j in range(1, len(base.durations)):
        q = base.end_phases[j]
        if _checks_sole(j, q, walk, sole):
            continue  # checked on the ZMP itself
        d = base.durations[j]
        lx, ly = _fluctuation_limits(q >= 0 and phases[q].kind is PhaseKind.SINGLE, qp_cfg)
        fluctuation.append((j, d * d * d * d / 16.0, lx, ly))
    samples = []
    if sole:
        px, py = base.p_hat_x, base.p_hat_y
        for j in single_sections(base, walk):
            if j == 0:
                continue  # the current section: its start changes every tick
            phase = phases[base.end_phases[j]]
            stance = footsteps[phase.step - 1]
            d = base.durations[j]
            c, s = math.cos(stance.yaw), math.sin(stance.yaw)
            i = 2 * j
            p0x, v0x, p1x, v1x = px[i], px[i + 1], px[i + 2], px[i + 3]
            p0y, v0y, p1y, v1y = py[i], py[i + 1], py[i + 2], py[i + 3]
            for tau in sample_times(d, 0.0, False):
                u = tau / d
                h00, h10, h01, h11 = hermite_basis(u, d)  # P4 = 0, eq. (14)
                bump = tau * tau * (d - tau) * (d - tau)  # the P4 term of eq. (2) with (14)
                hx = h00 * p0x + h10 * v0x + h01 * p1x + h11 * v1x
                hy = h00 * p0y + h10 * v0y + h01 * p1y + h11 * v1y
                samples.append((j, hx, hy, bump, c, s, stance.position[0], stance.position[1]))
    entry = FeasibilityTail(
        end_phases=base.end_phases,
        footsteps=footsteps,
        walk=walk,
        qp_cfg=qp_cfg,
        fluctuation=fluctuation,
        sole=samples,
        reach_ok=_reach_ok(base, walk, footsteps, qp_cfg),
    )
    if len(_FEASIBILITY_TAILS) >= _FEASIBILITY_CACHE_SIZE:
        _FEASIBILITY_TAILS.clear()
    _FEASIBILITY_TAILS[key] = entry
    return entry


def analytic_plan_feasible(
    base: HorizonPlan,
    walk: Walk,
    footsteps: Sequence[Footstep],
    t: float,
    qp_cfg: FootstepQPConfig,
    sole_half_extents: tuple[float, float] | None,
) -> bool:
    """Whether the analytic plan (eq. 24 with the current footsteps) respects the QP's
    fluctuation, stance-ZMP and reach bounds (the same bounds as :func:`reactive_plan`).

    What does not change within a phase is prepared once (:class:`FeasibilityTail`);
    per tick only the P4 terms and the current section are evaluated.
    """
    tail = _feasibility_tail(base, walk, footsteps, qp_cfg, sole_half_extents)
    if not tail.reach_ok:
        return False
    tol = FEASIBILITY_TOL
    phases = walk.phases
    p4x, p4y = base.p4_x, base.p4_y
    for j, scale, lx, ly in tail.fluctuation:
        if abs(p4x[j]) * scale > lx + tol or abs(p4y[j]) * scale > ly + tol:
            return False
    q0 = base.end_phases[0]
    if not _checks_sole(0, q0, walk, sole_half_extents is not None):
        d = base.durations[0]
        lx, ly = _fluctuation_limits(q0 >= 0 and phases[q0].kind is PhaseKind.SINGLE, qp_cfg)
        scale = d * d * d * d / 16.0
        if abs(p4x[0]) * scale > lx + tol or abs(p4y[0]) * scale > ly + tol:
            return False
    if sole_half_extents is None:
        return True
    hl, hw = sole_half_extents[0] + tol, sole_half_extents[1] + tol
    for j, hx, hy, bump, c, s, sx0, sy0 in tail.sole:
        dx = hx + p4x[j] * bump - sx0
        dy = hy + p4y[j] * bump - sy0
        if abs(c * dx + s * dy) > hl or abs(-s * dx + c * dy) > hw:
            return False
    if q0 < 0:
        return True
    phase = phases[q0]
    if phase.kind is PhaseKind.SINGLE:  # the current single support, from now on
        stance = footsteps[phase.step - 1]
        d = base.durations[0]
        tau0 = max(phase.t_start - t, 0.0)
        c, s = math.cos(stance.yaw), math.sin(stance.yaw)
        px, py = base.p_hat_x, base.p_hat_y
        p0x, v0x, p1x, v1x = px[0], px[1], px[2], px[3]
        p0y, v0y, p1y, v1y = py[0], py[1], py[2], py[3]
        q4x, q4y = p4x[0], p4y[0]
        sx0, sy0 = stance.position[0], stance.position[1]
        for tau in sample_times(d, tau0, True):
            u = tau / d
            h00, h10, h01, h11 = hermite_basis(u, d)  # P4 = 0, eq. (14)
            bump = tau * tau * (d - tau) * (d - tau)  # the P4 term of eq. (2) with (14)
            dx = h00 * p0x + h10 * v0x + h01 * p1x + h11 * v1x + q4x * bump - sx0
            dy = h00 * p0y + h10 * v0y + h01 * p1y + h11 * v1y + q4y * bump - sy0
            if abs(c * dx + s * dy) > hl or abs(-s * dx + c * dy) > hw:
                return False
        return True
    feet = double_support_feet(walk, footsteps, q0)
    if feet is not None:  # the current double support: ZMP inside both soles' hull
        edges = support_hull_edges(feet, sole_half_extents)
        d = base.durations[0]
        a0, a1, a2, a3 = base.p_hat_x[0], base.p_hat_x[1], base.p_hat_x[2], base.p_hat_x[3]
        b0, b1, b2, b3 = base.p_hat_y[0], base.p_hat_y[1], base.p_hat_y[2], base.p_hat_y[3]
        q4x, q4y = p4x[0], p4y[0]
        for tau in sample_times(d, 0.0, True):
            u = tau / d
            g00, g10, g01, g11 = hermite_basis(u, d)  # P4 = 0, eq. (14)
            tu = u * d
            bump = (tu * tu) * ((d - tu) * (d - tu))  # the P4 term of eq. (2) with (14)
            zx = a0 * g00 + a1 * g10 + a2 * g01 + a3 * g11 + q4x * bump
            zy = b0 * g00 + b1 * g10 + b2 * g01 + b3 * g11 + q4y * bump
            for n0, n1, c in edges:
                if n0 * zx + n1 * zy > c + tol:
                    return False
    return True
