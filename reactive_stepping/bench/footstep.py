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

The tick keys, each ``{p50, p99, max, n}`` [us] (wall time) plus ``qp_ticks``:

* ``push_update_us``: every tick of the 1 s after a push, for ``PUSH_CASES`` (eight
  directions x two phases of the step, the same cases every run, each from a fresh
  stepper along the same walk);
* ``phase_change_us``: the ticks where a phase starts, over the ``full_update_us`` walk
  and the push cases;
* ``large_error_update_us``: every tick of the ``LARGE_ERROR_TICKS`` after a single
  0.3 m trunk position error at tick ``LARGE_ERROR_AT`` (``config/planner.yaml`` gains,
  200 Hz).
"""

from __future__ import annotations

import gc
import math
import time

import numpy as np

from reactive_stepping.bench import between_ticks
from reactive_stepping.reference import TrunkError
from reactive_stepping.resources import config_path
from reactive_stepping.stepping.config import StepperConfig, WalkCommand, load_stepper_config
from reactive_stepping.stepping.stepper import ReactiveStepper
from reactive_stepping.timing import percentiles_us

DT = 5e-3  # [s] control tick (planner_node default rate, 200 Hz)
WARMUP = 200  # [-] untimed ticks (imports, caches, first proxsuite init)
PUSH_PERIOD = 1.6  # [s] one disturbance every two steps
FIRST_PUSH = 1.0  # [s]
PUSH_EXCESS = ((0.2, 0.0), (0.0, 0.13), (-0.15, 0.0), (0.0, -0.13))  # [m/s] beyond the dead zone
NS = 1e-9  # [s] per nanosecond
PUSH_SPEED = 0.35  # [m/s] beyond the dead zone: push cases
PUSH_DIRECTIONS_DEG = (0, 45, 90, 135, 180, 225, 270, 315)  # [deg] azimuth of the push
PUSH_PHASES = (2.05, 2.45)  # [s] push times: early and late in a single support
AFTER_PUSH = 1.0  # [s] timed after each push
LARGE_ERROR = 0.3  # [m] trunk position error (x) of the large-error case
LARGE_ERROR_AT = 200  # [-] tick of the large error
LARGE_ERROR_TICKS = 640  # [-] ticks timed after it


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


def _phase_index(stepper: ReactiveStepper, t: float) -> int:
    walk = stepper._walk
    return -1 if walk is None else walk.phase_index_at(t)


def _stats(samples: list[float], qp_ticks: int) -> dict[str, float]:
    out: dict[str, float] = dict(percentiles_us(samples))
    out["qp_ticks"] = float(qp_ticks)
    return out


def push_cases(phase_changes: list[float]) -> tuple[dict[str, float], dict[str, float]]:
    """``push_update_us``: the 1 s after each push of ``PUSH_CASES`` (ticks where a phase
    starts are appended to ``phase_changes`` [s]); wall and thread CPU time."""
    samples: list[float] = []
    cpu_samples: list[float] = []
    qp_ticks = 0
    clock = time.perf_counter_ns
    cpu_clock = time.thread_time_ns
    n_ticks = round((max(PUSH_PHASES) + AFTER_PUSH) / DT) + 1
    for t_push in PUSH_PHASES:
        k_push = round(t_push / DT)
        for azimuth in PUSH_DIRECTIONS_DEG:
            stepper = _stepper(n_ticks)
            threshold = stepper.config.compensation.velocity_threshold
            a = math.radians(azimuth)
            v = (PUSH_SPEED + threshold) * np.array([math.cos(a), math.sin(a), 0.0])
            phase = -1
            for i in range(k_push + round(AFTER_PUSH / DT)):
                t = i * DT
                error = TrunkError(np.zeros(3), -v, t) if i == k_push else None
                before = stepper.stats.qp_solves
                c0 = cpu_clock()
                w0 = clock()
                stepper.update(t, error)
                dt = (clock() - w0) * NS
                cpu = (cpu_clock() - c0) * NS
                between_ticks()
                new_phase = _phase_index(stepper, t)
                if i > WARMUP and new_phase != phase:
                    phase_changes.append(dt)
                phase = new_phase
                if i >= k_push:
                    samples.append(dt)
                    cpu_samples.append(cpu)
                    qp_ticks += stepper.stats.qp_solves != before
    return _stats(samples, qp_ticks), _stats(cpu_samples, qp_ticks)


def large_error_case() -> tuple[dict[str, float], dict[str, float]]:
    """``large_error_update_us``: every tick after a single 0.3 m trunk error (wall, CPU)."""
    cfg = load_stepper_config(config_path("planner.yaml"))
    stepper = _stepper(LARGE_ERROR_AT + LARGE_ERROR_TICKS, cfg)
    samples: list[float] = []
    cpu_samples: list[float] = []
    before = stepper.stats.qp_solves
    clock = time.perf_counter_ns
    cpu_clock = time.thread_time_ns
    for i in range(LARGE_ERROR_AT + LARGE_ERROR_TICKS):
        t = i * DT
        error = None
        if i == LARGE_ERROR_AT:
            error = TrunkError(np.array([LARGE_ERROR, 0.0, 0.0]), np.zeros(3), t)
            before = stepper.stats.qp_solves
        c0 = cpu_clock()
        w0 = clock()
        stepper.update(t, error)
        dt = (clock() - w0) * NS
        cpu = (cpu_clock() - c0) * NS
        between_ticks()
        if i >= LARGE_ERROR_AT:
            samples.append(dt)
            cpu_samples.append(cpu)
    n_qp = stepper.stats.qp_solves - before
    return _stats(samples, n_qp), _stats(cpu_samples, n_qp)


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
    phase_changes: list[float] = []
    phase = -1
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
        between_ticks()
        new_phase = _phase_index(stepper, t)
        if i >= WARMUP and new_phase != phase:
            phase_changes.append((w1 - w0) * NS)
        phase = new_phase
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
    out["full_update_us"]["qp_iterations_max"] = float(stepper.stats.qp_iterations_max)
    gc.collect()
    out["push_update_us"], out["push_update_cpu_us"] = push_cases(phase_changes)
    out["phase_change_us"] = _stats(phase_changes, 0)
    gc.collect()
    out["large_error_update_us"], out["large_error_update_cpu_us"] = large_error_case()
    return out
