"""``reactive-stepping envelope --model lipm``: the N-step capture bound and a reduced run."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from reactive_stepping.cli.envelope import (
    PushOutcome,
    Scenario,
    capture_bound,
    lipm_config,
    push_limit,
    recovered,
    scenario,
    simulate_push,
    zmp_excess,
    zmp_supported,
)
from reactive_stepping.reference import FootReference, Reference
from reactive_stepping.stepping.stepper import ReactiveStepper
from reactive_stepping.types import Side, Support


def _scenario(remaining: float, capture_point: tuple[float, float], stance: Side) -> Scenario:
    cfg = lipm_config()
    return Scenario(ReactiveStepper(cfg), 0.0, stance, np.array(capture_point), remaining)


def test_capture_bound_matches_the_koolen_recursion() -> None:
    """d_N = (l_max + d_{N-1} - r) e^(-w dt) + r, d_0 = r, along +x (forward)."""
    cfg = lipm_config()
    w = cfg.gait.omega
    r = 0.5 * cfg.stepping.foot_length  # support function of the sole along x
    l_max = cfg.footstep.reach_forward
    dt1 = 0.4  # [s] remaining swing at the push
    period = cfg.gait.single_support_duration + cfg.gait.double_support_duration
    d = r
    for dt in reversed([dt1] + [period] * (cfg.gait.n_steps_ahead - 1)):
        d = (l_max + d - r) * math.exp(-w * dt) + r
    xi = 0.01  # [m] nominal capture point ahead of the stance sole
    sc = _scenario(dt1, (xi, 0.0), Side.LEFT)
    assert math.isclose(capture_bound(sc, np.array([1.0, 0.0]), cfg), w * (d - xi), rel_tol=1e-12)
    # more time left in the swing means a smaller bound (the capture point runs away)
    later = _scenario(0.2, (xi, 0.0), Side.LEFT)
    assert capture_bound(later, np.array([1.0, 0.0]), cfg) > capture_bound(
        sc, np.array([1.0, 0.0]), cfg
    )
    # inward (toward the stance side): the no-crossing limit makes it the smallest
    out = capture_bound(sc, np.array([0.0, -1.0]), cfg)  # right foot steps outward
    inward = capture_bound(sc, np.array([0.0, 1.0]), cfg)
    assert inward < out


def test_support_region_checks() -> None:
    half = (0.105, 0.065)
    left = FootReference(position=np.array([0.0, 0.085, 0.0]))
    right = FootReference(position=np.array([0.0, -0.085, 0.0]))
    ref = Reference(zmp=np.array([0.1, 0.0, 0.0]), left_foot=left, right_foot=right)
    assert zmp_supported(ref, half)  # double support: the hull spans both soles
    ref.zmp = np.array([0.11, 0.0, 0.0])
    assert not zmp_supported(ref, half)
    ref.support = Support.LEFT
    ref.zmp = np.array([0.1, 0.14, 0.0])
    assert zmp_supported(ref, half)
    ref.zmp = np.array([0.0, 0.0, 0.0])
    assert not zmp_supported(ref, half)
    assert math.isclose(zmp_excess(ref, half), 0.085 - 0.065)  # 2 cm right of the left sole
    ref.zmp = np.array([0.1, 0.14, 0.0])
    assert zmp_excess(ref, half) <= 0.0
    ref.support = Support.DOUBLE
    ref.zmp = np.array([0.11, 0.0, 0.0])  # the hull's front edge is at x = 0.105
    assert math.isclose(zmp_excess(ref, half), 0.005)
    ref.zmp = np.array([0.0, 0.0, 0.0])
    assert zmp_excess(ref, half) < 0.0


def test_push_limit_reports_what_failed_at_the_smallest_failing_push() -> None:
    """The bisection's bracket: the largest |dv| recovered, the smallest found to fail with
    its reason; the same simulation ends the same way again."""
    cfg = lipm_config()
    sc = scenario(cfg, 0.4)
    e = np.array([0.0, 1.0])  # toward the stance (left) foot: the shortest envelope
    lim = push_limit(sc, e, cfg, iterations=3, dv_max=0.8)
    assert lim.failure is not None and lim.failed_dv is not None
    assert 0.0 < lim.dv < lim.failed_dv <= 0.8
    assert math.isclose(lim.failed_dv - lim.dv, 0.8 / 2**3)  # 3 halvings of the bracket
    assert lim.failure.outcome is not PushOutcome.RECOVERED
    assert recovered(sc, lim.dv * e, cfg) and not recovered(sc, lim.failed_dv * e, cfg)
    again = simulate_push(sc, lim.failed_dv * e, cfg)  # the same push again: the same end
    first = lim.failure
    assert (again.outcome, again.support) == (first.outcome, first.support)
    assert math.isclose(again.time_after_push, first.time_after_push, abs_tol=1e-9)
    # floating-point sums may differ in the last bits between runs (cached blocks, layout)
    assert math.isclose(again.max_qp_slack, first.max_qp_slack, rel_tol=1e-9, abs_tol=1e-12)
    assert math.isclose(again.zmp_excess, first.zmp_excess, rel_tol=1e-9, abs_tol=1e-12)
    assert 0.0 < again.time_after_push < 20.0
    assert again.max_qp_slack >= 0.0
    if again.outcome is PushOutcome.ZMP_OUTSIDE_SUPPORT:
        assert again.zmp_excess > 0.0  # beyond the check's tolerance of 1e-6 m
    ok = simulate_push(sc, lim.dv * e, cfg)
    assert ok.outcome is PushOutcome.RECOVERED and ok.zmp_excess == 0.0


@pytest.mark.slow
def test_envelope_command_reduced(tmp_path: Path) -> None:
    """A reduced run of the real command: JSON contract, plot, reactive above fixed."""
    plot = tmp_path / "envelope.png"
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "reactive_stepping.cli.main",
            "envelope",
            "--model",
            "lipm",
            "--json",
            "--directions",
            "4",
            "--phases",
            "0.5",
            "--iterations",
            "3",
            "--dv-max",
            "0.8",
            "--plot",
            str(plot),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert set(result) >= {"min_ratio_to_bound", "per_direction"}
    rows = result["per_direction"]
    assert [r["direction_deg"] for r in rows] == [0.0, 90.0, 180.0, 270.0]
    for r in rows:
        assert r["reactive"] >= r["fixed"]
        assert r["bound"] > 0.0
        limit = r["limit"]  # below --dv-max every direction has a failing push
        assert limit["failed_dv"] > r["reactive"]
        assert limit["reason"] in {o.value for o in PushOutcome} - {"recovered"}
        assert set(limit) == {
            "failed_dv",
            "reason",
            "time_after_push_s",
            "support",
            "zmp_excess_m",
            "max_qp_slack_m",
        }
        assert r["by_phase"]["0.5"]["reactive_limit"] == limit
        assert math.isclose(r["ratio_to_bound"], r["reactive"] / r["bound"])
        # the box-LIPM bound with free timing holds the planner's recovered push
        assert r["reactive"] <= r["timing_bound"]
        assert math.isclose(r["ratio_to_timing_bound"], r["reactive"] / r["timing_bound"])
    assert sum(r["reactive"] for r in rows) > 1.5 * sum(r["fixed"] for r in rows)
    assert math.isclose(result["min_ratio_to_bound"], min(r["ratio_to_bound"] for r in rows))
    assert math.isclose(
        result["min_ratio_to_timing_bound"], min(r["ratio_to_timing_bound"] for r in rows)
    )
    assert plot.is_file() and plot.stat().st_size > 1000
