"""Benchmark of the full reactive update: analytic re-plan + footstep QP, both planes, N = 3.

``ReactiveStepper.update`` is timed along a long walk at the default control
rate, with a trunk error every ``PUSH_PERIOD`` that moves the plan beyond the
dead zone, so that the QP bounds (stance-sole ZMP, reach, swing speed) are
active in some ticks and proxsuite runs warm-started; the other ticks take the
closed-form path (the analytic plan already inside every bound) or hold the last
QP plan. The pushes are given as their excess over the dead zone
(``compensation.velocity_threshold``), so the same compensation reaches the
planner whatever the configured thresholds.

``full_update_us`` is wall time (``perf_counter_ns``):
it includes preemption by other processes on a shared machine.
``full_update_cpu_us`` times the same ticks in thread CPU time
(``thread_time_ns``): the stepper's own cost, what a dedicated real-time core
would see. Both also give, over the ticks that ran proxsuite, their own
percentiles (``qp_tick_p50``, ``qp_tick_p99``) and how many there were.
"""

from __future__ import annotations

import gc
import math
import time

import numpy as np

from reactive_stepping.reference import TrunkError
from reactive_stepping.stepping.config import StepperConfig, WalkCommand
from reactive_stepping.stepping.stepper import ReactiveStepper
from reactive_stepping.timing import percentiles_us

DT = 5e-3  # [s] control tick (planner_node default rate, 200 Hz)
WARMUP = 200  # [-] untimed ticks (imports, caches, first proxsuite init)
PUSH_PERIOD = 1.6  # [s] one disturbance every two steps
FIRST_PUSH = 1.0  # [s]
PUSH_EXCESS = ((0.2, 0.0), (0.0, 0.13), (-0.15, 0.0), (0.0, -0.13))  # [m/s] beyond the dead zone
NS = 1e-9  # [s] per nanosecond


def _stepper(n_ticks: int, cfg: StepperConfig | None = None) -> ReactiveStepper:
    cfg = cfg if cfg is not None else StepperConfig()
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


def push_velocity(k: int, threshold: float) -> tuple[float, float]:
    """COG velocity offset [m/s] of push ``k``: ``PUSH_EXCESS`` beyond the dead zone."""
    ex, ey = PUSH_EXCESS[k % len(PUSH_EXCESS)]
    return (
        math.copysign(abs(ex) + threshold, ex) if ex else 0.0,
        math.copysign(abs(ey) + threshold, ey) if ey else 0.0,
    )


def run(n: int) -> dict[str, dict[str, float]]:
    """Time ``n`` full updates in wall and thread CPU time.

    Returns ``{"full_update_us": {p50, p99, max, n, qp_ticks, qp_tick_p50, qp_tick_p99,
    qp_fallbacks}, "full_update_cpu_us": {p50, p99, max, n, qp_ticks, qp_tick_p50,
    qp_tick_p99}}``: percentiles over every tick, and over the ticks that ran proxsuite.
    """
    stepper = _stepper(n)
    threshold = stepper.config.compensation.velocity_threshold
    wall = [0.0] * n
    cpu = [0.0] * n
    qp_wall: list[float] = []
    qp_cpu: list[float] = []
    push_k = 0
    next_push = FIRST_PUSH
    wall_clock = time.perf_counter_ns
    cpu_clock = time.thread_time_ns
    for i in range(n + WARMUP):
        if i == WARMUP:
            gc.collect()
        t = i * DT
        error = None
        if t >= next_push:
            vx, vy = push_velocity(push_k, threshold)
            error = TrunkError(np.zeros(3), np.array([-vx, -vy, 0.0]), t)  # desired - measured
            push_k += 1
            next_push += PUSH_PERIOD
        before = stepper.stats.qp_solves
        c0 = cpu_clock()
        w0 = wall_clock()
        stepper.update(t, error)
        w1 = wall_clock()
        c1 = cpu_clock()
        if i >= WARMUP:
            wall[i - WARMUP] = (w1 - w0) * NS
            cpu[i - WARMUP] = (c1 - c0) * NS
            if stepper.stats.qp_solves != before:
                qp_wall.append(wall[i - WARMUP])
                qp_cpu.append(cpu[i - WARMUP])
    out: dict[str, dict[str, float]] = {}
    for key, samples, qp_samples in (
        ("full_update_us", wall, qp_wall),
        ("full_update_cpu_us", cpu, qp_cpu),
    ):
        stats: dict[str, float] = dict(percentiles_us(samples))
        stats["qp_ticks"] = float(len(qp_samples))
        qp = percentiles_us(qp_samples)
        stats["qp_tick_p50"] = qp["p50"]
        stats["qp_tick_p99"] = qp["p99"]
        out[key] = stats
    out["full_update_us"]["qp_fallbacks"] = float(stepper.stats.qp_fallbacks)
    return out
