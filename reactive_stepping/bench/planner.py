"""Benchmark of the analytic re-plan (``planner_update_us``).

One timed sample is one control tick of :class:`SequentialPlanner`: read the
commanded COG/ZMP state from the previous plan, re-plan both planes over
N = 3 steps (eqs. 13–24, m = 2N+1 or 2N sections) and keep the new plan.
Target on the 2-core reference machine: p99 <= 60 us.

``planner_update_us`` is wall time (``perf_counter``): it includes preemption by
other processes on a shared machine. ``planner_update_cpu_us`` times the same
ticks in thread CPU time (``thread_time``): the planner's own cost, what a
dedicated real-time core would see.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import time

from reactive_stepping.bench import between_ticks
from reactive_stepping.planning.gait import GaitConfig, nominal_walk
from reactive_stepping.planning.planner import PlannerConfig, SequentialPlanner
from reactive_stepping.timing import percentiles_us

N_STEPS_AHEAD = 3  # [-] N of the benchmark
WARMUP_TICKS = 500  # [-] untimed ticks (caches, first allocations)


def run(n: int) -> dict[str, dict[str, float]]:
    """Time ``n`` re-plans (one per 1 ms tick along a long nominal walk)."""
    cfg = PlannerConfig(gait=dataclasses.replace(GaitConfig(), n_steps_ahead=N_STEPS_AHEAD))
    tick = cfg.control_period
    cycle = cfg.gait.single_support_duration + cfg.gait.double_support_duration  # [s] per step
    n_steps = math.ceil((2 * n + WARMUP_TICKS) * tick / cycle) + N_STEPS_AHEAD + 2
    walk = nominal_walk(cfg.gait, n_steps)
    planner = SequentialPlanner(walk, cfg)
    for k in range(WARMUP_TICKS):
        planner.update(k * tick)
    results: dict[str, dict[str, float]] = {}
    t0 = WARMUP_TICKS
    for key, clock in (
        ("planner_update_us", time.perf_counter),
        ("planner_update_cpu_us", time.thread_time),
    ):
        samples = [0.0] * n
        gc.collect()
        for i in range(n):
            t = (t0 + i) * tick
            start = clock()
            planner.update(t)
            samples[i] = clock() - start
            between_ticks()
        t0 += n
        results[key] = percentiles_us(samples)
    return results
