"""Planar geometry shared by the planner, the stabilizer and the evaluations."""

from __future__ import annotations

from collections.abc import Iterable

Point2 = tuple[float, float]


def cross2(o: Point2, a: Point2, b: Point2) -> float:
    """z of (a - o) x (b - o): > 0 when o -> a -> b turns counter-clockwise."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_hull_2d(points: Iterable[Point2]) -> list[Point2]:
    """Counter-clockwise convex hull (Andrew's monotone chain) of 2D points, plain floats.

    Duplicates and collinear points are dropped; fewer than three distinct points
    are returned sorted.
    """
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) <= 2:
        return pts
    lower: list[Point2] = []
    for p in pts:
        while len(lower) >= 2 and cross2(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[Point2] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross2(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]
