"""N-step capture region of the box LIPM with the step timing free within its bounds.

An upper bound on the push any stepping controller can recover on the ideal LIPM within
the footstep and timing limits it is configured with (docs/equations.md, "Capture region
of the box LIPM"). The model relaxes every limit to an axis-aligned box, so the x and y
planes decouple and every capturable set is an interval per plane:

* the ZMP anywhere in the stance sole in a single support, anywhere in the bounding box of
  both soles in a double support (a superset of their hull);
* each footstep anywhere in the reach box of the footstep QP relative to the previous
  foothold (forward / backward reach, lateral between the no-crossing limit and the outward
  reach), and within ``swing_speed`` times its single support of where its foot lifted off
  per axis (eq. 42's box without its acceleration phases, a superset; the current swing:
  times its remaining time, from where its foot is);
* durations chosen freely between the configured minimum and the nominal one;
* captured when, at a landing of at most ``n_steps`` steps, the DCM is inside the bounding
  box of the last two soles (the COG can then come to rest over the support).

With the ZMP ``r`` held over a phase of duration ``T`` the DCM obeys (T2)
``ξ(T) = r + (ξ(0) − r) e^{ωT}``, so the set of DCMs at the phase's start from which a
set ``Y`` is reached is ``(1 − e^{−ωT}) R ⊕ e^{−ωT} Y`` for the ZMP region ``R``: intervals
stay intervals, and the recursion runs backwards from the last step (:func:`capture_box`).
A step's swing starts where the step before the previous one landed, so the ends of each
interval depend on the previous step: a dynamic programme over a grid of footsteps
(``FOOTSTEP_GRID`` values per step and plane).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from reactive_stepping.errors import InvalidInputError

N_PLANES = 2  # [-] x and y


@dataclass(frozen=True)
class BoxStepModel:
    """Limits of the box LIPM (every length in the stance sole's frame, yaw 0)."""

    omega: float  # [1/s] sqrt(g / z)
    sole_half_extents: tuple[float, float]  # [m] (half length, half width) of a sole
    reach_forward: float  # [m] footstep forward of the previous foothold, at most
    reach_backward: float  # [m] footstep behind the previous foothold, at most
    lateral_min: float  # [m] outward foot separation, at least (the no-crossing limit)
    lateral_max: float  # [m] outward foot separation, at most
    swing_speed: float  # [m/s] horizontal speed of the current swing foot, at most

    def reach(self, lateral_sign: float) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) (2,) [m] of a footstep of the foot on side ``lateral_sign`` (+1 left)
        relative to the previous foothold."""
        y = sorted((lateral_sign * self.lateral_min, lateral_sign * self.lateral_max))
        return (
            np.array([-self.reach_backward, y[0]]),
            np.array([self.reach_forward, y[1]]),
        )


@dataclass(frozen=True)
class StepDurations:
    """Durations [s] of one candidate timing: the current swing's remaining time, then
    every later single and double support."""

    first: float
    single: float
    double: float


@dataclass(frozen=True)
class TimingBounds:
    """Admissible durations [s]: (lowest, highest) of each kind."""

    first: tuple[float, float]  # remaining time of the current swing
    single: tuple[float, float]  # later single supports
    double: tuple[float, float]  # double supports


@dataclass(frozen=True)
class CaptureLimit:
    """The largest capturable push along a direction and the timing that captures it."""

    dv: float  # [m/s] |Δv| (0 when even the unpushed state is outside every region)
    durations: StepDurations | None


FOOTSTEP_GRID = 101  # [-] footstep values per step and plane of the dynamic programme


def _first_landing_values(
    reach: list[tuple[float, float]],
    half: float,
    a: float,
    b: float,
    travel: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(grid, H_1 on it) of one plane's upper end (stance frame): the DCM at the first
    landing at u from which the steps of ``reach`` (footstep intervals relative to the
    previous foothold, the first one's grid spanning it) capture, sole half extent
    ``half``, a = e^{−ω D}, b = e^{−ω T} and the later swings' travel bound [m].

    Value of step i given the previous step p (its foot lifted off at −p from the stance):
    ``G_i(p) = (1 − b) h + b max_{u, |u + p| <= travel} H_i(u)`` with the landing's
    ``H_i(u) = max(B(u), (1 − a) B(u) + a (u + G_{i+1}(u)))``, B(u) = max(h, u + h) the
    upper end of both soles' box: captured there (the robot stands), or T2 over the double
    support and on to the next step; ``H_n = B``. -inf: nothing reachable."""
    grids = [np.linspace(lo, hi, FOOTSTEP_GRID) for lo, hi in reach]
    box = [np.maximum(half, g + half) for g in grids]  # upper end of both soles' box
    value = box[-1]  # H_n on the grid of the last step
    for i in range(len(grids) - 1, 0, -1):
        p = grids[i - 1][:, None]
        u = grids[i][None, :]
        ok = np.abs(u + p) <= travel
        best = np.where(ok, value[None, :], -math.inf).max(axis=1)
        g_next = (1.0 - b) * half + b * best  # G_i on the grid of step i - 1
        go_on = (1.0 - a) * box[i - 1] + a * (grids[i - 1] + g_next)
        value = np.maximum(box[i - 1], go_on)  # H_{i-1}: stand at that landing, or step on
    return grids[0], value


def _plane_values(
    steps: list[tuple[float, float]], half: float, a: float, b: float, travel: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(grid, upper, lower) of one plane: :func:`_first_landing_values` of ``steps`` and of
    the mirrored programme (x -> -x, its landing -u on ``-grid``) for the lower end."""
    grid, upper = _first_landing_values(steps, half, a, b, travel)
    mirrored = [(-u_hi, -u_lo) for u_lo, u_hi in steps]
    _, lower = _first_landing_values(mirrored, half, a, b, travel)
    return grid, upper, lower


def _plane_steps(reach: list[tuple[np.ndarray, np.ndarray]], k: int) -> list[tuple[float, float]]:
    """The footstep intervals [m] of plane k of the steps' reach boxes."""
    return [(float(lo[k]), float(hi[k])) for lo, hi in reach]


def capture_box(
    model: BoxStepModel,
    durations: StepDurations,
    first_lateral_sign: float,
    swing_foot: np.ndarray,
    n_steps: int,
) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (2,) [m] of the DCM offsets from the stance sole that ``n_steps`` steps
    capture with ``durations``; the current swing (its foot at ``swing_foot`` (2,) [m] in
    the stance frame) is on side ``first_lateral_sign`` and the sides then alternate.

    Raises:
        InvalidInputError: no step, non-positive durations, or the current swing unable
            to reach its reach box in its remaining time (an empty region).
    """
    if n_steps < 1:
        raise InvalidInputError("n_steps", n_steps, "must be >= 1")
    if not (durations.first > 0.0 and durations.single > 0.0 and durations.double >= 0.0):
        raise InvalidInputError("durations", durations, "must be > 0 [s] (double >= 0)")
    w = model.omega
    reach = [model.reach(first_lateral_sign * (-1.0) ** i) for i in range(n_steps)]
    swing = np.asarray(swing_foot, dtype=float)[:N_PLANES]
    first = model.swing_speed * durations.first  # eq. (42) without acceleration phases
    lo0 = np.maximum(reach[0][0], swing - first)
    hi0 = np.minimum(reach[0][1], swing + first)
    if np.any(lo0 > hi0):
        raise InvalidInputError("durations.first", durations.first, "too short to reach")
    a = math.exp(-w * durations.double)
    b = math.exp(-w * durations.single)
    b1 = math.exp(-w * durations.first)
    travel = model.swing_speed * durations.single  # [m] a later swing, per axis
    reach[0] = (lo0, hi0)
    lo = np.empty(N_PLANES)
    hi = np.empty(N_PLANES)
    for k in range(N_PLANES):
        h = model.sole_half_extents[k]
        _, upper, lower = _plane_values(_plane_steps(reach, k), h, a, b, travel)
        hi[k] = (1.0 - b1) * h + b1 * upper.max()  # (T13) over the current swing
        lo[k] = -((1.0 - b1) * h + b1 * lower.max())
    return lo, hi


@dataclass(frozen=True)
class FirstLandingValues:
    """What the steps after the current swing's landing can capture, per plane, for a
    landing anywhere in its reach box: the upper end of the DCM interval at the landing
    (``upper``, on ``grid``) and the lower one (``lower``, mirrored: on ``-grid``)."""

    grid: tuple[np.ndarray, ...]  # per plane (FOOTSTEP_GRID,) [m] landings, stance frame
    upper: tuple[np.ndarray, ...]  # per plane [m]
    lower: tuple[np.ndarray, ...]  # per plane [m], the mirrored programme's upper end


@functools.lru_cache(maxsize=32)
def first_landing_values(
    model: BoxStepModel,
    first_lateral_sign: float,
    single: float,
    double: float,
    n_steps: int,
) -> FirstLandingValues:
    """:class:`FirstLandingValues` of (T14) with the later supports lasting ``single`` and
    ``double`` [s] (built once per model and timing: the arrays are shared, not written)."""
    reach = [model.reach(first_lateral_sign * (-1.0) ** i) for i in range(n_steps)]
    a = math.exp(-model.omega * double)
    b = math.exp(-model.omega * single)
    travel = model.swing_speed * single
    grid, upper, lower = [], [], []
    for k in range(N_PLANES):
        g, up, down = _plane_values(
            _plane_steps(reach, k), model.sole_half_extents[k], a, b, travel
        )
        for array in (g, up, down):
            array.flags.writeable = False
        grid.append(g)
        upper.append(up)
        lower.append(down)
    return FirstLandingValues(tuple(grid), tuple(upper), tuple(lower))


def capture_margins(
    model: BoxStepModel,
    values: FirstLandingValues,
    remaining: np.ndarray,
    swing_foot: np.ndarray,
    dcm_offset: np.ndarray,
) -> np.ndarray:
    """[m] per remaining swing time of ``remaining`` (K,) [s]: how far the DCM offset
    (2,) [m] from the stance sole is inside the capture region (negative: outside), the
    swing foot at ``swing_foot`` (2,) [m] landing within ``model.swing_speed`` times the
    remaining time of it (the landings of ``values``' grid inside that box)."""
    t1 = np.asarray(remaining, dtype=float)
    b1 = np.exp(-model.omega * t1)
    reach = model.swing_speed * t1
    foot = np.asarray(swing_foot, dtype=float)[:N_PLANES]
    xi = np.asarray(dcm_offset, dtype=float)[:N_PLANES]
    margin = np.full(t1.shape, math.inf)
    for k in range(N_PLANES):
        g = values.grid[k][None, :]
        inside = np.abs(g - foot[k]) <= reach[:, None]  # (K, grid) landings in the speed box
        up = np.where(inside, values.upper[k][None, :], -math.inf).max(axis=1)
        # the mirrored programme's landing -u is inside iff u is
        down = np.where(inside[:, ::-1], values.lower[k][None, :], -math.inf).max(axis=1)
        h = model.sole_half_extents[k]
        hi = (1.0 - b1) * h + b1 * up
        lo = -((1.0 - b1) * h + b1 * down)
        margin = np.minimum(margin, np.minimum(xi[k] - lo, hi - xi[k]))
    return margin


def capture_box_in_double_support(
    model: BoxStepModel,
    remaining: float,
    durations: StepDurations,
    first_lateral_sign: float,
    swing_foot: np.ndarray,
    n_steps: int,
) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (2,) [m] of the DCM offsets from the coming stance sole captured from a
    double support with ``remaining`` [s] left: standing in both soles' box, or (T13) over
    the rest of it with the ZMP in that box, then :func:`capture_box` from the coming
    single support (``durations.first``; its swing foot, at rest at ``swing_foot`` (2,) [m]
    in the coming stance frame, on side ``first_lateral_sign``)."""
    if remaining < 0.0:
        raise InvalidInputError("remaining", remaining, "must be >= 0 [s]")
    lo1, hi1 = capture_box(model, durations, first_lateral_sign, swing_foot, n_steps)
    half = np.asarray(model.sole_half_extents, dtype=float)
    foot = np.asarray(swing_foot, dtype=float)[:N_PLANES]
    box_lo = np.minimum(-half, foot - half)
    box_hi = np.maximum(half, foot + half)
    a0 = math.exp(-model.omega * remaining)
    return (
        np.minimum(box_lo, (1.0 - a0) * box_lo + a0 * lo1),
        np.maximum(box_hi, (1.0 - a0) * box_hi + a0 * hi1),
    )


def ray_exit(lo: np.ndarray, hi: np.ndarray, start: np.ndarray, direction: np.ndarray) -> float:
    """Largest s >= 0 [m] with ``start + s direction`` inside the box [lo, hi]; -inf when
    ``start`` is outside it."""
    s = math.inf
    for k in range(N_PLANES):
        e, x = float(direction[k]), float(start[k])
        if not lo[k] <= x <= hi[k]:
            return -math.inf
        if e > 0.0:
            s = min(s, (hi[k] - x) / e)
        elif e < 0.0:
            s = min(s, (lo[k] - x) / e)
    return s


@dataclass(frozen=True)
class CaptureBox:
    """The capture region of one candidate timing: DCM offsets [m] in [lo, hi] (2,)."""

    durations: StepDurations
    lo: np.ndarray
    hi: np.ndarray


def capture_boxes(
    model: BoxStepModel,
    bounds: TimingBounds,
    first_lateral_sign: float,
    swing_foot: np.ndarray,
    n_steps: int,
    grid: int = 6,
    double_support_left: float | None = None,
) -> list[CaptureBox]:
    """The regions of ``grid`` durations per kind of ``bounds`` (the later supports sharing
    theirs); timings whose current swing cannot reach its reach box are left out. With
    ``double_support_left`` [s] the push is in a double support
    (:func:`capture_box_in_double_support`; ``bounds.first``: the coming single support)."""
    out = []
    for t1 in np.linspace(*bounds.first, grid):
        for ts in np.linspace(*bounds.single, grid):
            for td in np.linspace(*bounds.double, grid):
                durations = StepDurations(float(t1), float(ts), float(td))
                try:
                    if double_support_left is None:
                        lo, hi = capture_box(
                            model, durations, first_lateral_sign, swing_foot, n_steps
                        )
                    else:
                        lo, hi = capture_box_in_double_support(
                            model,
                            double_support_left,
                            durations,
                            first_lateral_sign,
                            swing_foot,
                            n_steps,
                        )
                except InvalidInputError:
                    continue  # the current swing cannot land in its reach that soon
                out.append(CaptureBox(durations, lo, hi))
    return out


def largest_capturable_push(
    boxes: list[CaptureBox], omega: float, dcm_offset: np.ndarray, direction: np.ndarray
) -> CaptureLimit:
    """Largest |Δv| [m/s] along the unit ``direction`` (2,) whose DCM ``dcm_offset + Δv e /
    ω`` (offsets [m] from the stance sole; ω [1/s]) one of ``boxes`` contains."""
    best = CaptureLimit(0.0, None)
    xi = np.asarray(dcm_offset, dtype=float)[:N_PLANES]
    e = np.asarray(direction, dtype=float)[:N_PLANES]
    for box in boxes:
        dv = omega * ray_exit(box.lo, box.hi, xi, e)  # [m/s]
        if dv > best.dv:
            best = CaptureLimit(float(dv), box.durations)
    return best


__all__ = [
    "BoxStepModel",
    "CaptureBox",
    "CaptureLimit",
    "FirstLandingValues",
    "StepDurations",
    "TimingBounds",
    "capture_box",
    "capture_box_in_double_support",
    "capture_boxes",
    "capture_margins",
    "first_landing_values",
    "largest_capturable_push",
    "ray_exit",
]
