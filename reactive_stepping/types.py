"""Small shared vocabulary: feet and contact phases."""

from __future__ import annotations

import enum


class Side(enum.Enum):
    """A foot."""

    LEFT = "left"
    RIGHT = "right"

    @property
    def other(self) -> Side:
        """The opposite foot."""
        return Side.RIGHT if self is Side.LEFT else Side.LEFT

    @property
    def lateral_sign(self) -> float:
        """+1 for the left foot (y points left), -1 for the right foot."""
        return 1.0 if self is Side.LEFT else -1.0


class Support(enum.Enum):
    """Contact phase; the string values are those written in PLAN.csv."""

    DOUBLE = "double"
    LEFT = "left"
    RIGHT = "right"

    @staticmethod
    def single(stance: Side) -> Support:
        """Single support on ``stance``."""
        return Support.LEFT if stance is Side.LEFT else Support.RIGHT

    @property
    def stance(self) -> Side | None:
        """The stance foot in single support, None in double support."""
        if self is Support.LEFT:
            return Side.LEFT
        if self is Support.RIGHT:
            return Side.RIGHT
        return None
