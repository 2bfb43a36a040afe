"""``robustness-check``: a fixed sample of grid cases, in-process vs over ROS, compared.

Fast: the sample (fixed by the seed, spread, distinct), the comparison rule, and the
command's exit status on a disagreement (fake runners, no simulation). Slow: a
reduced sample for real (2 cases, 1 s after the impact), both transports, asserted
to agree.
"""

from __future__ import annotations

import collections
import json
import subprocess
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import pytest

from reactive_stepping.cli.main import build_parser
from sim_bridge.grid.cases import Case, Gait, robustness_cases
from sim_bridge.grid.transport_check import (
    Tolerances,
    change_points,
    compare_rows,
    differences,
    domain_ids,
    outcome_of,
    sample_cases,
)
from sim_bridge.grid.worker import row_of

CLI = str(Path(sys.prefix) / "bin" / "reactive-stepping")
CONTROL_PERIOD = 0.005  # [s]
RUN_TIMEOUT = 900.0  # [s] wall, the whole reduced check (2 ROS runs of ~3 s simulated)


def test_the_sample_is_fixed_by_the_seed_spread_over_the_grid_and_distinct() -> None:
    grid = robustness_cases(16, 8, list(Gait))
    sample = sample_cases(grid, 16, seed=13)
    assert [c.key for c in sample] == [c.key for c in sample_cases(grid, 16, seed=13)]
    assert [c.key for c in sample] != [c.key for c in sample_cases(grid, 16, seed=14)]
    keys = [c.key for c in sample]
    assert len(set(keys)) == 16 and set(keys) <= {c.key for c in grid}
    assert keys == [c.key for c in grid if c.key in set(keys)]  # grid order
    # every direction once; both arms of every gait 2-3 times; every moment twice
    assert sorted(c.azimuth_deg for c in sample) == sorted({c.azimuth_deg for c in grid})
    pairs = collections.Counter((c.labels["gait"], c.reactive) for c in sample)
    assert len(pairs) == 6 and set(pairs.values()) <= {2, 3}
    times = {g.value: sorted({c.impact_time for c in grid if c.labels["gait"] == g.value})
             for g in Gait}
    moments = collections.Counter(times[c.labels["gait"]].index(c.impact_time) for c in sample)
    assert sorted(moments) == list(range(8)) and set(moments.values()) == {2}
    assert sample_cases(grid[:5], 9) == grid[:5]


def _row(fell: bool, fall_time: float | None, ttr: float | None, count: int,
         largest: float) -> dict[str, Any]:
    return {
        "status": "ok", "fell": fell, "fall_time": fall_time, "time_to_recover": ttr,
        "footsteps_modified": {"count": count, "largest_change": largest},
    }


def test_the_comparison_names_every_difference() -> None:
    base = outcome_of(_row(False, None, 1.2, 4, 0.30))
    tol = Tolerances(time=0.005, length=0.001)
    assert differences(base, outcome_of(_row(False, None, 1.204, 4, 0.3005)), tol) == []
    cases = {
        "fell": _row(True, 3.1, None, 4, 0.30),
        "time_to_recover": _row(False, None, 1.25, 4, 0.30),
        "footsteps_modified.count": _row(False, None, 1.2, 5, 0.30),
        "footsteps_modified.largest_change": _row(False, None, 1.2, 4, 0.31),
    }
    for key, other in cases.items():
        found = differences(base, outcome_of(other), tol)
        assert any(d.startswith(key) for d in found), (key, found)
    fallen = outcome_of(_row(True, 3.1, None, 2, 0.2))
    assert differences(fallen, outcome_of(_row(True, 3.1049, None, 2, 0.2)), tol) == []
    assert differences(fallen, outcome_of(_row(True, 3.2, None, 2, 0.2)), tol)[0].startswith(
        "fall_time"
    )
    # a case that failed or never ran on one side does not agree
    assert differences(fallen, outcome_of(None), tol)
    assert differences(outcome_of({"status": "error", "error": "boom"}), fallen, tol)


def test_footsteps_are_compared_at_the_ros_samples_not_only_at_the_fall() -> None:
    """Seen on the grid: a footstep modified 0.05 s before a fall, after the last sample."""
    case = Case("robustness_stand", True, impact_time=1.65, azimuth_deg=22.5, duration=5.65)
    ticks = [k * CONTROL_PERIOD for k in range(700)]  # 0 .. 3.495 s
    timeline = change_points(
        (t, 0 if t < 2.47 else 1 if t < 2.82 else 2, 0.0 if t < 2.47 else 0.36 if t < 2.82
         else 0.41) for t in ticks
    )
    assert [p[:2] for p in timeline] == [[0.0, 0], [2.47, 1], [2.82, 2]]
    inproc = {**_row(True, 2.868, None, 2, 0.41), "sim_time": 3.37,
              "footsteps_timeline": timeline}

    def ros(samples: list[list[float]]) -> dict[str, Any]:
        last = [s for s in samples if s[0] <= 2.868][-1]
        return {**_row(True, 2.868, None, int(last[1]), last[2]), "footsteps_samples": samples}

    same = [[round(0.1 * k, 1), 0 if k < 25 else 1 if k < 29 else 2,
             0.0 if k < 25 else 0.36 if k < 29 else 0.41] for k in range(1, 57)]
    row = compare_rows(case, inproc, ros(same))
    assert row["agree"] and row["differences"] == [], row
    assert row["ros"]["footsteps_modified"]["count"] == 1  # its last sample, at 2.8 s
    assert row["ros"]["footsteps_sampled_at"] == pytest.approx(2.8)
    assert row["notes"] and "2.80 s" in row["notes"][0]
    # a sample taken just before the planner's tick of its time still agrees
    late = sorted([*same, [2.47, 0, 0.0]])  # in-process: 1 from the tick of 2.47 s on
    assert compare_rows(case, inproc, ros(late))["agree"]
    early = sorted([*same, [2.465, 1, 0.36]])  # one tick before it: not the same run
    assert not compare_rows(case, inproc, ros(early))["agree"]
    # a footstep the ROS run modified and the in-process one did not: found at its sample
    extra = [list(s) for s in same]
    extra[25] = [2.6, 2, 0.41]
    row = compare_rows(case, inproc, ros(extra))
    assert not row["agree"] and row["differences"][0].startswith(
        "footsteps_modified at t = 2.600 s"
    ), row
    # samples after the fall do not count (the planner goes on while Talos lies down)
    after = [*same, [3.0, 5, 0.9]]
    assert compare_rows(case, inproc, ros(after))["agree"]


def test_domain_ids_stay_within_the_linux_safe_range() -> None:
    ids = domain_ids(99)
    assert [next(ids) for _ in range(4)] == [99, 100, 1, 2]


class _FakeRunner:
    """A runner with made-up outcomes (``outcome(case) -> (fell, fall_time, ttr)``)."""

    def __init__(self, outcome: Callable[[Case], tuple[bool, float | None, float | None]]):
        self._outcome = outcome

    def run_safe(self, case_doc: Mapping[str, Any]) -> dict[str, Any]:
        case = Case.from_dict(case_doc)
        fell, fall_time, ttr = self._outcome(case)
        summary = {
            "fell": fell, "fall_time": fall_time, "time_to_recover": ttr,
            "max_tilt_deg": 90.0 if fell else 2.0, "duration": case.duration,
            "footsteps_modified": {"count": 3 if case.reactive else 0, "largest_change": 0.1},
            "push": {"contact_time": case.impact_time},
        }
        return {**row_of(case, summary), "wall_time": 0.01, "real_time_factor": 100.0}


def _truth(case: Case) -> tuple[bool, float | None, float | None]:
    if case.reactive:
        return False, None, 1.0
    return True, round((case.impact_time or 0.0) + 1.0, 3), None


def _check(tmp_path: Path, ros_outcome: Callable[[Case], Any]) -> tuple[int, dict[str, Any]]:
    from reactive_stepping.cli import robustness_check

    argv = ["robustness-check", "--sample", "4", "--directions", "4", "--moments", "2",
            "--gaits", "in_place,standing", "--out", str(tmp_path)]
    args = build_parser(argv).parse_args(argv)
    code = robustness_check.run(
        args, inproc_factory=lambda: _FakeRunner(_truth),
        ros_factory=lambda: _FakeRunner(ros_outcome),
    )
    doc: dict[str, Any] = json.loads((tmp_path / "robustness-check.json").read_text())
    return code, doc


def test_the_check_passes_when_both_agree_and_fails_on_one_disagreement(tmp_path: Path) -> None:
    code, doc = _check(tmp_path / "same", _truth)
    assert code == 0 and doc["totals"]["agree"] == doc["sample"] == 4
    assert not doc["code"]["changed"]
    md = (tmp_path / "same" / "robustness-check.md").read_text()
    assert "**4 of 4 cases agree**" in md

    flipped: list[str] = []

    def one_differs(case: Case) -> tuple[bool, float | None, float | None]:
        if not flipped and not case.reactive:  # the first off case stands over "ROS"
            flipped.append(case.key)
            return False, None, None
        return _truth(case)

    code, doc = _check(tmp_path / "differs", one_differs)
    assert code == 1
    bad = [c for c in doc["cases"] if not c["agree"]]
    assert [c["command"] for c in bad] == flipped
    assert any(d.startswith("fell") for d in bad[0]["differences"])
    assert doc["totals"]["agree"] == 3


@pytest.mark.sim
@pytest.mark.slow
def test_a_reduced_sample_gives_the_same_outcomes_over_ros(
    tmp_path: Path, ros_env: dict[str, str]
) -> None:
    out = tmp_path / "check"
    cmd = [CLI, "robustness-check", "--sample", "2", "--after", "1.0", "--out", str(out),
           "--domain-id", ros_env["ROS_DOMAIN_ID"], "--no-recordings"]
    proc = subprocess.run(cmd, env=ros_env, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    log = proc.stdout[-4000:] + proc.stderr[-4000:]
    doc = json.loads((out / "robustness-check.json").read_text())
    if doc["code"]["changed"]:  # a shared tree edited meanwhile: the check proves nothing
        pytest.skip(f"the source tree changed during the check: {doc['code']}")
    assert len(doc["cases"]) == 2, log
    for case in doc["cases"]:
        assert case["inproc"]["status"] == case["ros"]["status"] == "ok", case
        # the ROS run simulated every tick of the case, each answered in lockstep
        assert case["ros"]["ros_ticks"] == round(case["duration"] / CONTROL_PERIOD), case
        assert case["ros"]["ros_lost"] == 0, case
    assert [c["differences"] for c in doc["cases"]] == [[], []], log
    assert all(c["agree"] for c in doc["cases"]) and doc["totals"]["agree"] == 2
    assert proc.returncode == 0, log
