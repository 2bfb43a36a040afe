"""Warm start of the footstep QP across a change of horizon (a phase starts or ends).

Within a horizon (the same sections) :class:`~reactive_stepping.footstep.elastic.
FootstepSolver` warm-starts proxsuite from its previous result. When the horizon moves
(a phase begins, a footstep lands) the variables and rows of the new problem are not
those of the previous one at the same positions, and a cold solve of the elastic problem
takes 30-50 proxsuite iterations (~2-3 ms on the bench machine): the duals of the
ZMP bounds start at 0 while at the optimum they are of the order of the slack weight.
A primal warm start alone does not help (measured: as many iterations as cold); the
duals do.

So every variable and row gets a *key* that names what it stands for independently of
its position in a given horizon:

* a footstep by its index in the footstep plan (``('u', plane, k)``);
* a section's fluctuation amplitude and slack by the walk phase whose end closes it
  (``('f', plane, q)``, ``('sigma', q)``), a pass-point shift by the phase ending at it;
* a reach row by its footstep and side, a ZMP row by its section's phase, its kind
  (regular sample of the sole, early sample of the section being executed, hull edge of a
  double support, shifted pass point) and its place in that group; an elastic row by the
  posed row (or variable) it bounds and the side.

The new problem's primal and dual warm start is the previous solution read through the
keys; what has no counterpart starts at the posed problem's reference (eq. 33) for a
variable and at 0 for a multiplier. This only chooses where proxsuite starts: the
solution is the same problem's to its tolerance whatever the start.
"""

from __future__ import annotations

import itertools
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from reactive_stepping.footstep.qp import N_PLANES, FootstepQP
from reactive_stepping.footstep.rows import EARLY_SAMPLES, ZMP_SAMPLES

Key = Hashable


@dataclass(frozen=True)
class HorizonKeys:
    """What the footstep QP of one tick was built for (compared to decide a warm start).

    Attributes:
        end_phases: Per section, the walk phase whose end closes it (-1: beyond the walk).
        free: Index in the footstep plan of each decision footstep.
        first_double: Whether the section being executed is a double support (its ZMP
            rows are the support hull's edges instead of the stance sole's).
    """

    end_phases: tuple[int, ...]
    free: tuple[int, ...]
    first_double: bool


@dataclass(frozen=True)
class ProblemKeys:
    """Keys of the variables, equality rows and inequality rows of one problem."""

    variables: tuple[Key, ...]
    equalities: tuple[Key, ...]
    inequalities: tuple[Key, ...]

    @cached_property
    def index(self) -> tuple[dict[Key, int], dict[Key, int], dict[Key, int]]:
        """Position of each key of the variables, equalities and inequalities."""
        return tuple(  # type: ignore[return-value]
            {key: i for i, key in enumerate(keys)}
            for keys in (self.variables, self.equalities, self.inequalities)
        )


def _phase_key(horizon: HorizonKeys, j: int) -> Key:
    q = horizon.end_phases[j]
    return q if q >= 0 else ("beyond", j - len(horizon.end_phases))


def posed_keys(qp: FootstepQP, row_sections: np.ndarray, horizon: HorizonKeys) -> ProblemKeys:
    """Keys of the problem of :func:`~reactive_stepping.footstep.qp.build_footstep_qp` as
    :func:`~reactive_stepping.footstep.reactive.reactive_plan` poses it: ``2 n_u`` reach
    rows, then the sole / hull rows (:mod:`reactive_stepping.footstep.rows`) section by
    section, each section's samples first and its shifted pass points after."""
    n_u, m = qp.n_u, qp.m
    shifted = tuple(qp.shifts)
    per_plane: list[Key] = [("u", horizon.free[c]) for c in range(n_u)]
    per_plane += [("f", _phase_key(horizon, j)) for j in range(m)]
    per_plane += [("o", _phase_key(horizon, r - 1)) for r in shifted]
    variables = tuple((p, key) for p in range(N_PLANES) for key in per_plane)
    r_eq = qp.A_eq.shape[0] // N_PLANES
    equalities = tuple(("eq", p, i) for p in range(N_PLANES) for i in range(r_eq))
    rows: list[Key] = [("reach", horizon.free[c], a) for c in range(n_u) for a in (0, 1)]
    n_regular = 2 * len(ZMP_SAMPLES)  # samples x sole axes
    n_early = 2 * len(EARLY_SAMPLES)
    for j, group in itertools.groupby(np.asarray(row_sections, dtype=int).tolist()):
        size = len(list(group))  # rows of section j (consecutive)
        phase = _phase_key(horizon, j)
        if j == 0 and horizon.first_double:
            rows += [("hull", phase, o) for o in range(size)]
            continue
        n_samples = n_regular + (n_early if j == 0 else 0)
        points = [_phase_key(horizon, r - 1) for r in (j, j + 1) if r in shifted]
        for o in range(size):
            if o < n_regular:
                rows.append(("sole", phase, o))
            elif o < n_samples:
                rows.append(("early", phase, o - n_regular))
            else:  # a pair (sole axes) per shifted pass point r in (j, j + 1)
                pair, axis = divmod(o - n_samples, 2)
                rows.append(("shift", phase, points[pair], axis))
    return ProblemKeys(variables, equalities, tuple(rows))


def elastic_keys(
    posed: ProblemKeys,
    horizon: HorizonKeys,
    n_in: int,
    box_rows: np.ndarray,
    box: np.ndarray,
    sigma_rows: np.ndarray,
    bounded: Sequence[tuple[np.ndarray, np.ndarray, str, bool]],
) -> ProblemKeys:
    """Keys of the elastic problem (:mod:`reactive_stepping.footstep.elastic`) from those
    of the posed problem.

    Args:
        posed: Keys of the posed problem (:func:`posed_keys`).
        horizon: What it was built for.
        n_in: Inequality rows of the elastic problem; its first ``2 n_u`` are the posed
            reach rows.
        box_rows, box: Rows of the hard variable boxes and their posed variables.
        sigma_rows: Rows ``sigma_j >= 0``, section order.
        bounded: ``(rows, sources, side, of_variable)`` per group of elastic rows: the
            rows bounding posed variable (``of_variable``) or posed row ``sources`` on
            ``side`` ('up' or 'lo').
    """
    m = len(sigma_rows)
    variables = posed.variables + tuple(("sigma", _phase_key(horizon, j)) for j in range(m))
    rows: list[Key] = [("unkeyed", i) for i in range(n_in)]
    n_r = 2 * len(horizon.free)
    rows[:n_r] = posed.inequalities[:n_r]
    for r, i in zip(box_rows, box, strict=True):
        rows[r] = ("box", posed.variables[i])
    for j, r in enumerate(sigma_rows):
        rows[r] = ("sigma>=0", _phase_key(horizon, j))
    for group_rows, sources, side, of_variable in bounded:
        names = posed.variables if of_variable else posed.inequalities
        for r, i in zip(group_rows, sources, strict=True):
            rows[r] = (side, names[i])
    return ProblemKeys(variables, posed.equalities, tuple(rows))


def _gather(
    index: dict[Key, int], values: np.ndarray, new: Sequence[Key], default: np.ndarray
) -> np.ndarray:
    out = default.copy()
    for i, key in enumerate(new):
        k = index.get(key)
        if k is not None:
            out[i] = values[k]
    return out


def map_solution(
    old: ProblemKeys,
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    new: ProblemKeys,
    x_default: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, y, z) of the old problem read through the keys into the new problem's layout;
    variables without a counterpart take ``x_default``, multipliers 0."""
    i_var, i_eq, i_in = old.index
    return (
        _gather(i_var, x, new.variables, x_default),
        _gather(i_eq, y, new.equalities, np.zeros(len(new.equalities))),
        _gather(i_in, z, new.inequalities, np.zeros(len(new.inequalities))),
    )
