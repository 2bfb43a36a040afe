"""Benchmark of the full reactive update: analytic re-plan + footstep QP, both planes, N = 3.

``ReactiveStepper.update`` is timed along a long walk at the default control
rate, with a trunk error every ``PUSH_PERIOD`` that moves the plan beyond the
dead zone, so that the QP bounds (stance-sole ZMP, reach, swing speed) are
active in some ticks and proxsuite runs warm-started; the other ticks take the
closed-form path (the analytic plan already inside every bound) or hold the last
QP plan. The result records, besides the percentiles over every tick, how many
timed ticks ran proxsuite and their own percentiles.
"""

from __future__ import annotations

import time

import numpy as np

from reactive_stepping.reference import TrunkError
from reactive_stepping.stepper import ReactiveStepper, StepperConfig, WalkCommand
from reactive_stepping.timing import percentiles_us

DT = 5e-3  # [s] control tick (planner_node default rate, 200 Hz)
WARMUP = 200  # [-] untimed ticks (imports, caches, first proxsuite init)
PUSH_PERIOD = 1.6  # [s] one disturbance every two steps
PUSH_VELOCITIES = ((0.25, 0.0), (0.0, 0.18), (-0.2, 0.0), (0.0, -0.18))  # [m/s]


def _stepper(n_ticks: int) -> ReactiveStepper:
    cfg = StepperConfig()
    gait = cfg.gait
    period = gait.single_support_duration + gait.double_support_duration
    n_steps = int((n_ticks + WARMUP) * DT / period) + 4
    stepper = ReactiveStepper(cfg)
    half = 0.5 * gait.step_width
    stepper.reset(
        0.0,
        np.array([0.0, 0.0, gait.com_height]),
        left_foot=(np.array([0.0, half, 0.0]), 0.0),
        right_foot=(np.array([0.0, -half, 0.0]), 0.0),
        walk=WalkCommand(n_steps),
    )
    return stepper


def run(n: int) -> dict[str, dict[str, float]]:
    """Time ``n`` full updates.

    Returns ``{"full_update_us": {p50, p99, max, n, qp_ticks, qp_tick_p50, qp_tick_p99,
    qp_fallbacks}}``: percentiles over every tick, and over the ticks that ran proxsuite.
    """
    stepper = _stepper(n)
    samples: list[float] = []
    qp_samples: list[float] = []
    push_k = 0
    next_push = 1.0  # [s]
    qp_ticks = 0
    for i in range(n + WARMUP):
        t = i * DT
        error = None
        if t >= next_push:
            vx, vy = PUSH_VELOCITIES[push_k % len(PUSH_VELOCITIES)]
            error = TrunkError(np.zeros(3), np.array([-vx, -vy, 0.0]), t)  # desired - measured
            push_k += 1
            next_push += PUSH_PERIOD
        before = stepper.stats.qp_solves
        t0 = time.perf_counter()
        stepper.update(t, error)
        elapsed = time.perf_counter() - t0
        if i >= WARMUP:
            samples.append(elapsed)
            if stepper.stats.qp_solves != before:
                qp_ticks += 1
                qp_samples.append(elapsed)
    out: dict[str, float] = dict(percentiles_us(samples))
    out["qp_ticks"] = float(qp_ticks)
    qp = percentiles_us(qp_samples)
    out["qp_tick_p50"] = qp["p50"]
    out["qp_tick_p99"] = qp["p99"]
    out["qp_fallbacks"] = float(stepper.stats.qp_fallbacks)
    return {"full_update_us": out}
