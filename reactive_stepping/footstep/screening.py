"""The rows a solve of the elastic footstep QP carries: a working set of fixed size.

proxsuite's dense backend factorizes every inequality row it is given, active or not,
when a solve starts and whenever its proximal parameters change. On the elastic problem
of a single support (41 variables, 119 rows; :mod:`reactive_stepping.footstep.elastic`)
most rows are far from their bounds (median 15 within 2 cm of activity on the bench's
push cases), yet they set the cost: replaying 1 017 recorded push-case problems, a cold
solve of the near-active rows alone took 270 us against 2 170 us for all of them (20 vs
34 iterations), for the same solution (1.6e-7 m).

So a solve carries a fixed number of rows: the hard ones (reach, no crossing, swing
speed) and the slacks' ``sigma >= 0`` always ("pinned"), plus the ``screened_rows``
elastic rows (sole, support hull, fluctuation) nearest to their bounds at the start
point. After the solve every row of the problem is checked at the solution:

* none violated: the solution is the whole problem's. It satisfies every row, and the
  KKT conditions of the carried rows are those of the whole problem with zero
  multipliers on the others (a convex QP: KKT is sufficient);
* some violated: they replace the carried rows farthest from their bounds among the
  inactive ones and the solve continues from where it stopped (same positions: the
  multipliers carried over stay those of their rows).

Within a horizon the rows keep their positions from tick to tick (a position's row
changes only while inactive, multiplier 0), so proxsuite's warm start from its previous
result stays consistent.
"""

from __future__ import annotations

import numpy as np

ACTIVE_MULTIPLIER = 1e-7  # [-] a carried row with |multiplier| above this is active: kept


def row_distances(C: np.ndarray, lo: np.ndarray, hi: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(n_in,) distance [m] of ``x`` to each row's bound, along the row's normal (negative
    when violated). Every row of the elastic problem bounds one side (the other is
    infinite) and has a non-zero coefficient (its slack's at least)."""
    cx = C @ x
    gap = np.minimum(hi - cx, cx - lo)
    return gap / np.sqrt(np.einsum("ij,ij->i", C, C))


def violations(C: np.ndarray, lo: np.ndarray, hi: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(n_in,) violation of each row by ``x`` [m] (0 when satisfied)."""
    cx = C @ x
    return np.maximum(np.maximum(lo - cx, cx - hi), 0.0)


def initial_rows(pinned: np.ndarray, distance: np.ndarray, size: int) -> np.ndarray:
    """The rows of a first solve: every pinned row, then the ``size - n_pinned`` others
    nearest to their bounds (``distance``, -inf first). Sorted by row."""
    n_in = distance.size
    if size >= n_in:
        return np.arange(n_in)
    d = np.where(pinned, -np.inf, distance)
    return np.sort(np.argpartition(d, size - 1)[:size])


def refresh_rows(
    rows: np.ndarray, multipliers: np.ndarray, pinned: np.ndarray, distance: np.ndarray
) -> np.ndarray:
    """The carried rows for the next solve of the same horizon, position by position.

    A row outside nearer to its bound than an inactive carried one takes that one's
    position (nearest outside rows for the farthest carried ones); pinned and active
    (|multiplier| > :data:`ACTIVE_MULTIPLIER`) carried rows keep theirs.
    """
    n_in = distance.size
    if rows.size >= n_in:
        return rows
    carried = np.zeros(n_in, dtype=bool)
    carried[rows] = True
    movable = np.flatnonzero(~pinned[rows] & (np.abs(multipliers) <= ACTIVE_MULTIPLIER))
    outside = np.flatnonzero(~carried & ~pinned)
    if movable.size == 0 or outside.size == 0:
        return rows
    far = movable[np.argsort(-distance[rows[movable]])]  # farthest carried first
    near = outside[np.argsort(distance[outside])]  # nearest outside first
    k = min(far.size, near.size)
    # far: distances decreasing, near: increasing, so the swaps that bring a row nearer
    # than the one it replaces are a prefix.
    better = distance[near[:k]] < distance[rows[far[:k]]]
    n_swap = int(np.argmin(better)) if not better.all() else k
    if n_swap == 0:
        return rows
    out = rows.copy()
    out[far[:n_swap]] = near[:n_swap]
    return out


def admit_violated(
    rows: np.ndarray,
    multipliers: np.ndarray,
    pinned: np.ndarray,
    distance: np.ndarray,
    violated: np.ndarray,
) -> tuple[np.ndarray, bool]:
    """``rows`` with the ``violated`` rows (most violated first) in the positions of the
    inactive carried rows farthest from their bounds.

    Returns:
        (the new rows, whether every violated row found a position).
    """
    movable = np.flatnonzero(~pinned[rows] & (np.abs(multipliers) <= ACTIVE_MULTIPLIER))
    far = movable[np.argsort(-distance[rows[movable]])]
    incoming = violated[np.argsort(distance[violated])]  # most violated first
    k = min(far.size, incoming.size)
    out = rows.copy()
    out[far[:k]] = incoming[:k]
    return out, k == incoming.size
