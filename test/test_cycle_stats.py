"""Cycle timing of the nodes (reactive_stepping/timing.py CycleStats): wall and CPU time."""

from __future__ import annotations

import time

from reactive_stepping.timing import CycleStats

INTERVAL = 0.02  # [s] length of each measured cycle


def _busy(duration: float) -> None:
    end = time.perf_counter() + duration
    while time.perf_counter() < end:
        pass


def test_a_sleeping_cycle_takes_wall_time_but_no_cpu_time() -> None:
    stats = CycleStats()
    stats.start()
    time.sleep(INTERVAL)
    wall = stats.stop()
    assert wall >= INTERVAL
    assert stats.last_cpu < 0.25 * INTERVAL  # the thread did not run while asleep
    assert stats.cpu_summary_us()["n"] == stats.summary_us()["n"] == 1


def test_a_computing_cycle_is_cpu_time_up_to_preemption() -> None:
    stats = CycleStats()
    for _ in range(3):
        stats.start()
        _busy(INTERVAL)
        stats.stop()
    wall, cpu = stats.summary_us(), stats.cpu_summary_us()
    assert cpu["max"] <= wall["max"] + 100.0  # [us] one interval, one thread: cpu <= wall
    # On a shared machine another process may take the core for part of an interval; the
    # least preempted of three still ran most of the time.
    assert cpu["max"] >= 0.5 * INTERVAL * 1e6
