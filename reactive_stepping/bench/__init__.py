"""Benchmarks behind ``reactive-stepping bench``.

Each module here exposes ``run(n: int) -> dict[str, dict[str, float]]``
mapping a JSON key (e.g. ``"planner_update_us"``) to percentiles from
:func:`reactive_stepping.timing.percentiles_us`. ``BENCHMARKS`` lists them in
the order they run; all run in the same process so baselines share the
machine state of the figures they are compared with.

Every timed tick is followed by :func:`between_ticks`: with ``bench --gc between-ticks``
(the default, what planner_node and stabilizer_node do) Python's garbage collection runs
there, outside the timed region, as in the nodes (:mod:`reactive_stepping.realtime`);
with ``--gc automatic`` CPython collects wherever its thresholds fall, inside ticks.
"""

from reactive_stepping.realtime import TickCollector

COLLECTOR = TickCollector()  # started by `reactive-stepping bench` (--gc between-ticks)


def between_ticks() -> None:
    """After a timed tick: the collection the nodes run at that point, if any is due."""
    COLLECTOR.after_tick()


BENCHMARKS: tuple[str, ...] = (
    "reactive_stepping.bench.planner",
    "reactive_stepping.bench.footstep",
    "reactive_stepping.bench.mpc_baseline",
    "reactive_stepping.bench.stabilizer",
)
