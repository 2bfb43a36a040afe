"""Grid cases against the box-LIPM capture bound: which pushes no controller could recover.

For a case of a stepping gait, the bound is the box-LIPM capture bound with the step timing
free (``reactive_stepping.planning.capture_region``, the ``timing_bound`` of ``envelope
--model lipm``) at that moment of the step (a single support, or the double support after
it), along the strike's own velocity change (``push_velocity_change``). A push beyond it is
beyond every controller within the planner's reach, sole, swing-speed and timing limits on
the ideal LIPM (a model that only errs on the optimistic side, docs/equations.md
(T13)-(T14)); a fall inside it is a limit of this controller (or of its tracking), not of
those limits.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sim_bridge.grid.cases import Gait
from sim_bridge.grid.plots import ARMS
from sim_bridge.grid.store import CaseStatus


def with_timing_bounds(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """``rows`` with ``timing_bound`` [m/s] and ``beyond_timing_bound`` (None where the
    bound is not defined: standing, an error, no measured push)."""
    from reactive_stepping.cli import envelope as lipm
    from reactive_stepping.stepping.config import StepperConfig
    from sim_bridge.grid.envelope import _step_length

    cfg = lipm.lipm_config(StepperConfig())
    regions: dict[tuple[str, str, float], tuple[Any, Any]] = {}
    out = []
    for row in rows:
        bound: float | None = None
        beyond: bool | None = None
        push = row.get("push_velocity_change")
        if (
            row.get("status", CaseStatus.OK.value) == CaseStatus.OK.value
            and row.get("support") in ("single", "double")
            and row.get("gait") in (Gait.IN_PLACE.value, Gait.WALKING.value)
            and push is not None
            and float(push.get("norm", 0.0)) > 0.0
        ):
            key = (str(row["gait"]), str(row["support"]), float(row["phase_fraction"]))
            if key not in regions:
                gait = Gait(key[0])
                step = 0.0 if gait is Gait.IN_PLACE else _step_length(gait)
                make = lipm.scenario if key[1] == "single" else lipm.double_support_scenario
                sc = make(cfg, key[2], step)
                regions[key] = (sc, lipm.timing_capture_boxes(sc, cfg))
            sc, boxes = regions[key]
            dv = np.array([float(push["x"]), float(push["y"])])
            direction = dv / float(np.linalg.norm(dv))
            bound = lipm.timing_capture_bound(sc, direction, cfg, boxes).dv
            beyond = bool(math.hypot(float(dv[0]), float(dv[1])) > bound)
        out.append({**row, "timing_bound": bound, "beyond_timing_bound": beyond})
    return out


def bound_table(rows: Sequence[Mapping[str, Any]], gaits: Sequence[str]) -> str:
    """Markdown: per gait and arm, the cases whose push is beyond the bound (and how many of
    them stood), and the falls inside it."""
    lines = [
        "| gait | reactive | cases | push beyond the box-LIPM bound "
        "| of those stood | fell inside the bound |",
        "|---|---|---|---|---|---|",
    ]
    for gait in gaits:
        for reactive, arm in ARMS:
            mine = [
                r
                for r in rows
                if r.get("gait") == gait
                and r.get("reactive") == reactive
                and r.get("beyond_timing_bound") is not None
            ]
            if not mine:
                continue
            beyond = [r for r in mine if r["beyond_timing_bound"]]
            stood = sum(1 for r in beyond if not r["fell"])
            fell_inside = sum(1 for r in mine if r["fell"] and not r["beyond_timing_bound"])
            lines.append(
                f"| {gait} | {arm} | {len(mine)} | {len(beyond)} | {stood} | {fell_inside} |"
            )
    return "\n".join(lines)


__all__ = ["bound_table", "with_timing_bounds"]
