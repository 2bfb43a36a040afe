"""Grid cases against the box-LIPM capture bound (sim_bridge/grid/capture.py)."""

from __future__ import annotations

import math

import numpy as np

from reactive_stepping.cli import envelope as lipm
from reactive_stepping.stepping.config import StepperConfig
from sim_bridge.grid.capture import bound_table, with_timing_bounds


def _row(gait: str, support: str, dv: tuple[float, float], fell: bool) -> dict[str, object]:
    return {
        "gait": gait,
        "support": support,
        "phase_fraction": 0.5,
        "reactive": True,
        "status": "ok",
        "fell": fell,
        "push_velocity_change": {"x": dv[0], "y": dv[1], "norm": math.hypot(*dv)},
    }


def test_a_push_beyond_the_region_is_flagged_and_others_are_not() -> None:
    """The bound is the envelope's timing bound along the strike's velocity change; a
    push beyond it is flagged; a double support gets the bound from its coming single
    support on, standing none."""
    cfg = lipm.lipm_config(StepperConfig())
    sc = lipm.scenario(cfg, 0.5)
    toward_stance = np.array([0.0, sc.stance.lateral_sign])  # the stance foot's outer side
    bound = lipm.timing_capture_bound(sc, toward_stance, cfg).dv
    assert 0.1 < bound < 1.0
    small = tuple(0.5 * bound * toward_stance)
    large = tuple(1.5 * bound * toward_stance)
    ds = lipm.double_support_scenario(cfg, 0.5)
    assert ds.double_support and ds.stance is sc.stance.other  # the foot that landed
    toward_coming = np.array([0.0, ds.stance.lateral_sign])
    ds_bound = lipm.timing_capture_bound(ds, toward_coming, cfg).dv
    assert 0.1 < ds_bound < 1.0
    rows = with_timing_bounds(
        [
            _row("in_place", "single", small, fell=False),
            _row("in_place", "single", large, fell=True),
            _row("in_place", "double", tuple(1.5 * ds_bound * toward_coming), fell=True),
            _row("standing", "single", large, fell=False),
        ]
    )
    assert [r["beyond_timing_bound"] for r in rows] == [False, True, True, None]
    assert math.isclose(rows[0]["timing_bound"], bound, rel_tol=1e-12)
    assert math.isclose(rows[2]["timing_bound"], ds_bound, rel_tol=1e-12)
    assert rows[3]["timing_bound"] is None
    table = bound_table(rows, ["standing", "in_place"])
    assert "| in_place | on | 3 | 2 | 0 | 0 |" in table
    assert "standing" not in table
