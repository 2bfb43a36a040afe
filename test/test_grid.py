"""The grid engine on a real local Ray instance: Ray = serial, retry then report, resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from sim_bridge.grid.cases import Case, Gait, moments, robustness_cases
from sim_bridge.grid.engine import MAX_ATTEMPTS, run_cases
from sim_bridge.grid.store import CaseStatus, ResultStore
from sim_bridge.robot.config import load_scenario

# equal case for case; floats to 1e-6 (1e-12 rounding differences of numpy's SIMD sums,
# which depend on memory alignment, can reach 1e-10 after the contact dynamics)
OUTCOME_KEYS = ("fell", "fall_time", "contact_time", "separation_time")
FLOAT_KEYS = ("impulse", "max_tilt_deg", "sim_time")
SHORT = 1.6  # [s] simulated per case
IMPACT = 1.0  # [s] (the swing from release takes 0.76 s)


def _cases() -> list[Case]:
    cases = [
        Case("robustness_stand", reactive, impact_time=IMPACT, azimuth_deg=az, duration=SHORT)
        for az in (0.0, 90.0)
        for reactive in (False, True)
    ][:3]
    # raises in every attempt: the impact is earlier than the bob's swing from release
    cases.append(Case("robustness_stand", True, impact_time=0.1, azimuth_deg=0.0, duration=SHORT))
    return cases


def _same(a: dict, b: dict) -> None:
    assert a["status"] == b["status"]
    if a["status"] == CaseStatus.ERROR.value:
        assert a["error"] == b["error"]
        return
    for key in OUTCOME_KEYS:
        assert a.get(key) == b.get(key), key
    for key in FLOAT_KEYS:
        assert a.get(key) == pytest.approx(b.get(key), rel=1e-6), key
    fa, fb = a["footsteps_modified"], b["footsteps_modified"]
    assert fa["count"] == fb["count"]
    assert fa["largest_change"] == pytest.approx(fb["largest_change"], rel=1e-6, abs=1e-9)


def test_moments_cover_one_step_cycle() -> None:
    scenario = load_scenario("paper_push_front")
    m = moments(scenario, 4)
    # single support of the 2nd step: 1.5-2.2 s; double support 2.2-2.3 s
    assert [x.impact_time for x in m] == pytest.approx([1.617, 1.85, 2.083, 2.25])
    assert [x.support.value for x in m] == ["single"] * 3 + ["double"]
    cases = robustness_cases(4, 2, [Gait.IN_PLACE])
    assert len(cases) == 4 * 2 * 2
    words = cases[2].command().split()
    assert words[words.index("--azimuth") + 1] == "90" and "--reactive off" in cases[0].command()


@pytest.mark.sim
@pytest.mark.slow
def test_ray_equals_serial_and_a_failing_case_is_retried_then_reported(tmp_path: Path) -> None:
    cases = _cases()
    serial = run_cases(cases, ResultStore(tmp_path / "serial.jsonl"), workers=0)
    on_ray = run_cases(cases, ResultStore(tmp_path / "ray.jsonl"), workers=2)
    assert (serial.run, serial.errors, on_ray.run, on_ray.errors) == (4, 1, 4, 1)
    a = ResultStore(tmp_path / "serial.jsonl").read()
    b = ResultStore(tmp_path / "ray.jsonl").read()
    assert set(a) == set(b) == {c.key for c in cases}
    for case in cases:
        _same(a[case.key], b[case.key])
    bad = b[cases[-1].key]
    assert bad["status"] == CaseStatus.ERROR.value and bad["attempts"] == MAX_ATTEMPTS
    assert "impact_time" in bad["error"]
    workers = {b[c.key]["worker"] for c in cases[:3]}
    assert len(workers) == 2  # both actors ran cases
    # the strike of a real case is there
    assert b[cases[0].key]["com_velocity_change"]["norm"] > 0.1  # [m/s]


@pytest.mark.sim
@pytest.mark.slow
def test_interrupted_sweep_resumes_without_running_a_case_twice(tmp_path: Path) -> None:
    out = tmp_path / "grid"
    cmd = [
        sys.executable,
        "-m",
        "reactive_stepping.cli.main",
        "robustness",
        "--directions",
        "2",
        "--moments",
        "1",
        "--gaits",
        "standing",
        "--after",
        "1.0",
        "--workers",
        "2",
        "--out",
        str(out),
    ]
    env = {**os.environ, "MUJOCO_GL": "osmesa"}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    jsonl = out / "results.jsonl"
    deadline = time.monotonic() + 300.0  # [s]
    while time.monotonic() < deadline and proc.poll() is None:
        if jsonl.exists() and jsonl.read_text().count("\n") >= 1:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=120)
    before = [json.loads(line) for line in jsonl.read_text().splitlines() if line.strip()]
    assert 1 <= len(before) < 4, "the sweep must be interrupted mid-way"
    done = subprocess.run([*cmd, "--resume"], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = [json.loads(line) for line in jsonl.read_text().splitlines() if line.strip()]
    keys = [r["key"] for r in lines]
    assert len(keys) == len(set(keys)) == 4  # every case once
    assert lines[: len(before)] == before  # what finished before was kept, not re-run
    final = json.loads((out / "robustness.json").read_text())
    assert len(final) == 4 and all(r["status"] == CaseStatus.OK.value for r in final)
    # the same JSON as one uninterrupted (serial) run of the same cases
    cases = robustness_cases(2, 1, [Gait.STANDING], post_impact=1.0)
    run_cases(cases, ResultStore(tmp_path / "ref.jsonl"), workers=0)
    ref = ResultStore(tmp_path / "ref.jsonl").read()
    for row, case in zip(final, cases, strict=True):
        assert row["command"] == case.command()
        _same(row, ref[case.key])
    for name in ("robustness.md", "robustness.png"):
        assert (out / name).stat().st_size > 0


def test_envelope_bisection_brackets_the_threshold(tmp_path: Path) -> None:
    """The bisection of envelope --model mujoco on a known threshold (no simulation)."""
    from sim_bridge.grid.envelope import SPEED_STEP, bisect, envelope_cells

    threshold = {False: 2.345, True: 5.1}  # [m/s] survived below, per arm
    store = ResultStore(tmp_path / "results.jsonl")
    cells = envelope_cells(1, 1, [Gait.IN_PLACE], mass=None, speed_max=8.0)
    tried: list[str] = []

    def run_round(cases: list[Case], resume: bool) -> None:
        store.start(fresh=not resume)
        for case in cases:
            tried.append(case.key)
            fell = float(case.speed or 0.0) >= threshold[case.reactive]
            store.append(
                {
                    "key": case.key,
                    "status": CaseStatus.OK.value,
                    "fell": fell,
                    "command": case.command(),
                    "com_velocity_change": None,
                    "push_velocity_change": None,
                }
            )
        store.close()

    iterations = 6
    bisect(cells, store, iterations, run_round, resume=False)
    assert len(tried) == len(set(tried)) == 2 * (1 + iterations)
    for cell in cells:
        t = threshold[cell.base.reactive]
        assert cell.lo < t <= cell.hi
        assert cell.hi - cell.lo <= (8.0 - 0.5) / 2**iterations + SPEED_STEP


def test_envelope_pairs_the_arms_of_each_cell() -> None:
    """arm_ratios: on / off of dv per (gait, moment, direction); None when unmeasured."""
    from sim_bridge.grid.envelope import arm_ratios, ratio_summary

    def cell(az: float, reactive: bool, dv: float | None, top: bool = False) -> dict[str, Any]:
        return {
            "gait": "in_place",
            "phase": "SS 0.50",
            "azimuth_deg": az,
            "reactive": reactive,
            "dv": dv,
            "speed": None if dv is None else 10.0 * dv,  # [m/s]
            "survived_top": top,
        }

    rows = arm_ratios(
        [
            cell(0.0, False, 0.2),
            cell(0.0, True, 0.5),
            cell(90.0, True, 0.8, top=True),
            cell(90.0, False, 0.1),
            cell(180.0, False, None),
            cell(180.0, True, 0.3),
            cell(270.0, True, 0.3),  # no off arm: not compared
        ]
    )
    by_az = {r["azimuth_deg"]: r for r in rows}
    assert sorted(by_az) == [0.0, 90.0, 180.0]
    assert by_az[0.0]["ratio"] == pytest.approx(2.5) and not by_az[0.0]["lower_bound"]
    assert by_az[0.0]["speed_ratio"] == pytest.approx(2.5)
    assert by_az[90.0]["ratio"] == pytest.approx(8.0) and by_az[90.0]["lower_bound"]
    assert by_az[180.0]["ratio"] is None and by_az[180.0]["speed_ratio"] is None
    assert ratio_summary(rows) == {
        "min_ratio_on_off": pytest.approx(2.5),
        "cells_at_least_2x": 2,
        "cells_at_least_2x_speed": 2,
        "cells_compared": 3,
    }


@pytest.mark.sim
def test_the_command_of_a_case_reproduces_it(tmp_path: Path) -> None:
    import shlex

    from reactive_stepping.cli.main import main
    from sim_bridge.grid.worker import CaseRunner

    case = Case("robustness_walk", True, impact_time=IMPACT, azimuth_deg=-90.0, duration=SHORT)
    row = CaseRunner().run(case.to_dict())
    argv = [*shlex.split(case.command())[1:], "--out", str(tmp_path)]
    assert main(argv) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    push = summary["push"]
    assert summary["fell"] == row["fell"] and push["contact_time"] == row["contact_time"]
    assert push["azimuth_deg"] == -90.0 and push["separation_time"] == row["separation_time"]
    assert push["impulse"] == pytest.approx(row["impulse"], rel=1e-6)
    assert push["com_velocity_change"]["y"] > 0.1  # [m/s] from the right: pushed to +y
