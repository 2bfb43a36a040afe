"""Support regions of the double supports: the convex hull of both soles, cached.

The hull of the two (shrunk) soles bounds the ZMP of a double-support section;
it depends only on the two landed feet, so it is cached by their poses.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np

from reactive_stepping.geometry import convex_hull_2d
from reactive_stepping.planning.gait import PhaseKind, Walk
from reactive_stepping.reference import Footstep


def double_support_feet(
    walk: Walk, footsteps: Sequence[Footstep], q: int
) -> tuple[Footstep, Footstep] | None:
    """The two landed feet of double-support phase ``q`` (None for a single support)."""
    phase = walk.phases[q]
    if phase.kind is PhaseKind.SINGLE:
        return None
    if phase.kind is PhaseKind.INITIAL:
        return footsteps[0], walk.initial_swing_foot
    k = phase.step
    return footsteps[k], footsteps[k - 1]


def support_hull(
    feet: tuple[Footstep, Footstep], half: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Half-planes ``N p <= c`` of the convex hull of both soles (shrunk to ``half``)."""
    a, b = feet
    return _support_hull_cached(
        (a.position[0], a.position[1], a.yaw, b.position[0], b.position[1], b.yaw), half
    )


def support_hull_edges(
    feet: tuple[Footstep, Footstep], half: tuple[float, float]
) -> tuple[tuple[float, float, float], ...]:
    """:func:`support_hull` as (n_x, n_y, c) per edge, plain floats (per-tick checks)."""
    a, b = feet
    return _support_hull_edges_cached(
        (a.position[0], a.position[1], a.yaw, b.position[0], b.position[1], b.yaw), half
    )


@functools.lru_cache(maxsize=64)
def _support_hull_edges_cached(
    poses: tuple[float, float, float, float, float, float], half: tuple[float, float]
) -> tuple[tuple[float, float, float], ...]:
    hull = _hull_vertices(poses, half)
    edges = []
    for i in range(len(hull)):
        a, b = hull[i], hull[(i + 1) % len(hull)]
        nx, ny = b[1] - a[1], a[0] - b[0]  # outward for a counter-clockwise hull
        norm = math.sqrt(nx * nx + ny * ny)
        nx, ny = nx / norm, ny / norm
        edges.append((nx, ny, nx * a[0] + ny * a[1]))
    return tuple(edges)


def _hull_vertices(
    poses: tuple[float, float, float, float, float, float], half: tuple[float, float]
) -> list[tuple[float, float]]:
    """Counter-clockwise convex hull of the corners of both soles (monotone chain)."""
    pts = []
    for x0, y0, yaw in (poses[:3], poses[3:]):
        c, s = math.cos(yaw), math.sin(yaw)
        for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1)):
            dx, dy = sx * half[0], sy * half[1]
            pts.append((x0 + c * dx - s * dy, y0 + s * dx + c * dy))
    return convex_hull_2d(pts)


@functools.lru_cache(maxsize=64)
def _support_hull_cached(
    poses: tuple[float, float, float, float, float, float], half: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    hull = _hull_vertices(poses, half)  # counter-clockwise
    normals = []
    offsets = []
    for i in range(len(hull)):
        a, b = hull[i], hull[(i + 1) % len(hull)]
        n = np.array([b[1] - a[1], a[0] - b[0]])  # outward for a counter-clockwise hull
        n /= np.linalg.norm(n)
        normals.append(n)
        offsets.append(float(n @ np.array(a)))
    return np.array(normals), np.array(offsets)
