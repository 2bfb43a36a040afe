"""Time stamps and cycle-time statistics for diagnostics and benchmarks.

Every time that crosses a topic is an integer number of nanoseconds
(builtin_interfaces/Time). :func:`seconds_from_ns` is the one conversion back to
seconds, used by the nodes and, through :func:`on_ns_grid`, by the in-process
loop, so that both transports give the core bit-identical times.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np

NS_PER_S = 1_000_000_000  # [ns/s]
# [ns] a stamp compared with a time that went through float seconds may be 1 ns off
STAMP_SLACK_NS = 500


def ns_from_seconds(t: float) -> int:
    """``t`` [s] as the nearest integer number of nanoseconds."""
    return round(t * NS_PER_S)


def seconds_from_ns(ns: int) -> float:
    """``ns`` [ns] in seconds (correctly rounded: the same float on every path)."""
    return ns / NS_PER_S


def on_ns_grid(t: float) -> float:
    """``t`` [s] rounded to the nanosecond, as a stamp carries it."""
    return seconds_from_ns(ns_from_seconds(t))


def percentiles_us(samples_s: np.ndarray | list[float]) -> dict[str, float]:
    """p50/p99/max of durations given in seconds, returned in microseconds."""
    arr = np.asarray(samples_s, dtype=float) * 1e6  # [s] -> [us]
    if arr.size == 0:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan"), "n": 0}
    return {
        "p50": float(np.percentile(arr, 50)),
        "p99": float(np.percentile(arr, 99)),
        "max": float(arr.max()),
        "n": int(arr.size),
    }


class CycleStats:
    """Rolling window of cycle durations [s]: wall time and the thread's CPU time.

    The wall time is what the control period sees; the CPU time of the same interval
    (``time.thread_time``) is the computation alone. Their difference is the time the
    thread was not running (preempted by other processes on a shared machine).
    """

    def __init__(self, window: int = 2000) -> None:
        self._samples: deque[float] = deque(maxlen=window)
        self._cpu_samples: deque[float] = deque(maxlen=window)
        self._start: float | None = None
        self._cpu_start = 0.0
        self.last_cpu = 0.0  # [s] CPU time of the last cycle

    def start(self) -> None:
        """Mark the beginning of a cycle."""
        self._cpu_start = time.thread_time()
        self._start = time.perf_counter()

    def stop(self) -> float:
        """Mark the end of a cycle; returns its (wall) duration [s]."""
        if self._start is None:
            return 0.0
        dt = time.perf_counter() - self._start
        self.last_cpu = time.thread_time() - self._cpu_start
        self._samples.append(dt)
        self._cpu_samples.append(self.last_cpu)
        self._start = None
        return dt

    def add(self, duration_s: float) -> None:
        """Record a duration measured elsewhere [s]."""
        self._samples.append(duration_s)

    def summary_us(self) -> dict[str, float]:
        """p50/p99/max over the window [us] (wall time)."""
        return percentiles_us(list(self._samples))

    def cpu_summary_us(self) -> dict[str, float]:
        """p50/p99/max of the thread CPU time over the window [us]."""
        return percentiles_us(list(self._cpu_samples))
