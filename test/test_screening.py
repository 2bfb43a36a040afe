"""Which rows a solve of the elastic footstep QP carries (footstep/screening.py)."""

from __future__ import annotations

import numpy as np

from reactive_stepping.footstep import screening

INF = np.inf


def test_distance_is_along_the_row_normal_and_negative_when_violated() -> None:
    C = np.array([[2.0, 0.0], [0.0, -1.0], [3.0, 4.0]])
    lo = np.array([-INF, -INF, 10.0])
    hi = np.array([1.0, 0.5, INF])
    x = np.array([0.0, 0.0])
    d = screening.row_distances(C, lo, hi, x)
    np.testing.assert_allclose(d, [0.5, 0.5, -2.0])  # 1/2, 0.5/1, (0 - 10)/5
    np.testing.assert_allclose(screening.violations(C, lo, hi, x), [0.0, 0.0, 10.0])


def test_first_rows_are_the_pinned_then_the_nearest() -> None:
    pinned = np.array([True, False, False, True, False, False])
    d = np.array([9.0, 0.3, 5.0, 9.0, 0.1, 2.0])
    rows = screening.initial_rows(pinned, d, 4)
    np.testing.assert_array_equal(rows, [0, 1, 3, 4])
    np.testing.assert_array_equal(screening.initial_rows(pinned, d, 6), np.arange(6))


def test_refresh_keeps_active_and_pinned_rows_in_place() -> None:
    pinned = np.array([True, False, False, False, False, False])
    rows = np.array([0, 1, 2])  # carried: pinned 0, active 1, inactive 2
    z = np.array([5.0, 3.0, 0.0])
    d = np.array([1.0, 4.0, 0.9, 0.05, 0.5, 7.0])  # 1 is far but active: it stays
    out = screening.refresh_rows(rows, z, pinned, d)
    np.testing.assert_array_equal(out, [0, 1, 3])  # 3 (0.05) replaces 2 (0.9) in its place
    # nothing outside is nearer than the inactive carried row: nothing moves
    d_far = np.array([1.0, 4.0, 0.1, 0.5, 0.6, 7.0])
    np.testing.assert_array_equal(screening.refresh_rows(rows, z, pinned, d_far), rows)


def test_refresh_swaps_as_many_rows_as_are_nearer() -> None:
    pinned = np.zeros(8, dtype=bool)
    rows = np.array([0, 1, 2, 3])
    z = np.zeros(4)
    d = np.array([0.1, 3.0, 2.0, 0.2, 0.15, 2.5, 9.0, 9.0])
    out = screening.refresh_rows(rows, z, pinned, d)
    # 4 (0.15) replaces 1 (3.0); 5 (2.5) is not nearer than 2 (2.0): it stays out
    np.testing.assert_array_equal(out, [0, 4, 2, 3])


def test_violated_rows_take_the_places_of_the_farthest_inactive_rows() -> None:
    pinned = np.array([True, False, False, False, False, False])
    rows = np.array([0, 1, 2, 3])
    z = np.array([1.0, 0.0, 2.0, 0.0])  # 2 is active
    d = np.array([0.0, 0.4, 0.0, 0.8, -0.3, -0.1])
    out, complete = screening.admit_violated(rows, z, pinned, d, np.array([4, 5]))
    assert complete
    np.testing.assert_array_equal(out, [0, 5, 2, 4])  # most violated (4) where 3 (0.8) was
    out, complete = screening.admit_violated(rows, np.ones(4), pinned, d, np.array([4]))
    assert not complete  # every carried row active or pinned: no place
    np.testing.assert_array_equal(out, rows)
