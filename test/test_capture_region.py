"""The capture region of the box LIPM (planning/capture_region.py): closed forms, the LIPM
integrated numerically, and the region's monotonicity in its limits."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.planning.capture_region import (
    BoxStepModel,
    StepDurations,
    TimingBounds,
    capture_box,
    capture_box_in_double_support,
    capture_boxes,
    capture_margins,
    first_landing_values,
    largest_capturable_push,
    ray_exit,
)

OMEGA = 3.36  # [1/s]
HALF = (0.105, 0.065)  # [m] sole half length, half width
FAST = 100.0  # [m/s] a swing speed that never binds


def _model(swing_speed: float = FAST) -> BoxStepModel:
    return BoxStepModel(
        omega=OMEGA,
        sole_half_extents=HALF,
        reach_forward=0.4,
        reach_backward=0.3,
        lateral_min=0.14,
        lateral_max=0.37,
        swing_speed=swing_speed,
    )


def test_one_step_region_is_the_lipm_solution() -> None:
    """One step, ZMP on the sole's edge until the landing (T2): xi(T1) = h + (xi0 - h) e^{w T1}
    must end inside both soles' box, whose far end is the reach plus h."""
    t1 = 0.3  # [s]
    b1 = math.exp(-OMEGA * t1)
    lo, hi = capture_box(_model(), StepDurations(t1, 0.5, 0.1), +1.0, np.array([0.0, 0.17]), 1)
    hx, hy = HALF
    assert hi[0] == pytest.approx(hx + 0.4 * b1, abs=1e-12)  # forward reach
    assert lo[0] == pytest.approx(-hx - 0.3 * b1, abs=1e-12)  # backward reach
    assert hi[1] == pytest.approx(hy + 0.37 * b1, abs=1e-12)  # the left foot steps out
    # toward the stance side the left foot cannot land: only the stance sole holds the DCM
    assert lo[1] == pytest.approx(-hy, abs=1e-12)


def _integrate(xi0: float, phases: list[tuple[float, float]], dt: float = 1e-4) -> float:
    """DCM after the phases (duration [s], ZMP [m]) of xddot = w^2 (x - r), RK4 from x = 0."""
    x, v = 0.0, OMEGA * xi0
    for duration, r in phases:
        n = max(1, round(duration / dt))
        h = duration / n
        for _ in range(n):
            k1x, k1v = v, OMEGA**2 * (x - r)
            k2x, k2v = v + 0.5 * h * k1v, OMEGA**2 * (x + 0.5 * h * k1x - r)
            k3x, k3v = v + 0.5 * h * k2v, OMEGA**2 * (x + 0.5 * h * k2x - r)
            k4x, k4v = v + h * k3v, OMEGA**2 * (x + h * k3x - r)
            x += h * (k1x + 2 * k2x + 2 * k3x + k4x) / 6.0
            v += h * (k1v + 2 * k2v + 2 * k3v + k4v) / 6.0
    return x + v / OMEGA


def test_forward_region_matches_the_integrated_lipm() -> None:
    """Three forward steps at full reach with the ZMP at each support's front edge (the
    extremal strategy when the swing speed does not bind): from the region's front end
    the integrated DCM ends on the last sole's front edge, 1 mm beyond it outside."""
    d = StepDurations(first=0.25, single=0.3, double=0.08)
    _, hi = capture_box(_model(), d, +1.0, np.array([0.0, 0.17]), 3)
    h, reach = HALF[0], 0.4
    phases = [(d.first, h)]
    for k in (1, 2):  # land at k reach, double support, single support on that foot
        phases += [(d.double, k * reach + h), (d.single, k * reach + h)]
    final = 3 * reach + h  # front edge of the last sole
    assert _integrate(hi[0] - 1e-3, phases) < final < _integrate(hi[0] + 1e-3, phases)
    assert _integrate(hi[0], phases) == pytest.approx(final, abs=1e-6)


def test_region_grows_with_steps_and_shrinks_with_a_slower_swing() -> None:
    d = StepDurations(0.2, 0.3, 0.05)
    swing = np.array([0.0, 0.17])
    boxes = [capture_box(_model(2.0), d, +1.0, swing, n) for n in (1, 2, 4, 8)]
    for (lo_a, hi_a), (lo_b, hi_b) in itertools.pairwise(boxes):
        assert np.all(lo_b <= lo_a + 1e-12) and np.all(hi_b >= hi_a - 1e-12)
    fast_lo, fast_hi = capture_box(_model(FAST), d, +1.0, swing, 8)
    slow_lo, slow_hi = boxes[-1]
    assert np.all(fast_lo <= slow_lo + 1e-12) and np.all(fast_hi >= slow_hi - 1e-12)
    assert fast_hi[0] > slow_hi[0] + 0.02  # forward steps at full reach need a fast swing
    with pytest.raises(InvalidInputError, match="too short"):
        capture_box(_model(0.1), StepDurations(0.1, 0.3, 0.05), +1.0, np.array([0.0, 0.6]), 2)


def test_largest_push_exits_the_best_timing_region() -> None:
    """Shorter supports capture more; the push along an axis exits through that axis' face."""
    bounds = TimingBounds(first=(0.1, 0.4), single=(0.25, 0.7), double=(0.05, 0.1))
    boxes = capture_boxes(_model(2.0), bounds, +1.0, np.array([0.0, 0.17]), 6, grid=3)
    xi = np.array([0.0, 0.02])
    e = np.array([1.0, 0.0])
    limit = largest_capturable_push(boxes, OMEGA, xi, e)
    assert limit.durations is not None
    best = max(OMEGA * (b.hi[0] - xi[0]) for b in boxes)
    assert limit.dv == pytest.approx(best, rel=1e-12)
    assert limit.durations.first == pytest.approx(min(b.durations.first for b in boxes))
    diagonal = largest_capturable_push(boxes, OMEGA, xi, np.array([0.6, 0.8]))
    # a box's exit along (0.6, 0.8) is its first face: not beyond either axis' own exit
    assert diagonal.dv <= 1e-9 + min(
        max(OMEGA * ray_exit(b.lo, b.hi, xi, e) for b in boxes) / 0.6,
        max(OMEGA * ray_exit(b.lo, b.hi, xi, np.array([0.0, 1.0])) for b in boxes) / 0.8,
    )
    assert ray_exit(np.zeros(2), np.ones(2), np.array([2.0, 0.5]), e) == -math.inf


def test_double_support_region_is_the_box_then_the_coming_single_support() -> None:
    """From a double support: standing in both soles' box, or (T13) over the rest of the
    double support (ZMP in that box) into the coming single support's region."""
    model = _model(2.0)
    d = StepDurations(0.3, 0.3, 0.05)
    other = np.array([0.0, 0.17])  # the next swing foot, at rest left of the coming stance
    lo1, hi1 = capture_box(model, d, +1.0, other, 4)
    hx, hy = HALF
    box_lo, box_hi = np.array([-hx, -hy]), np.array([hx, 0.17 + hy])
    for remaining in (0.0, 0.05):
        a0 = math.exp(-OMEGA * remaining)
        lo, hi = capture_box_in_double_support(model, remaining, d, +1.0, other, 4)
        assert np.allclose(lo, np.minimum(box_lo, (1 - a0) * box_lo + a0 * lo1), atol=1e-12)
        assert np.allclose(hi, np.maximum(box_hi, (1 - a0) * box_hi + a0 * hi1), atol=1e-12)
        assert np.all(lo <= box_lo) and np.all(hi >= box_hi)
    with pytest.raises(InvalidInputError, match="remaining"):
        capture_box_in_double_support(model, -0.1, d, +1.0, other, 4)


def test_capture_margins_match_the_region_of_each_landing_time() -> None:
    """The margins of the precomputed first-landing values (T15's fast path) are the
    distance of the DCM to the edge of capture_box's region for each remaining time."""
    model = _model(2.0)
    values = first_landing_values(model, -1.0, 0.25, 0.05, 4)
    remaining = np.array([0.05, 0.12, 0.3, 0.5])
    swing, xi = np.array([0.0, -0.17]), np.array([0.01, 0.05])
    margins = capture_margins(model, values, remaining, swing, xi)
    for t1, margin in zip(remaining, margins, strict=True):
        lo, hi = capture_box(model, StepDurations(float(t1), 0.25, 0.05), -1.0, swing, 4)
        assert margin == pytest.approx(min(np.min(xi - lo), np.min(hi - xi)), abs=1e-3)
    assert not np.allclose(margins, margins[0])  # the landing time matters
    far = capture_margins(model, values, np.array([0.01]), np.array([0.0, -1.0]), xi)
    assert far[0] == -math.inf  # the swing foot cannot reach its reach box that soon
