"""Benchmarks behind ``reactive-stepping bench``.

Each module here exposes ``run(n: int) -> dict[str, dict[str, float]]``
mapping a JSON key (e.g. ``"planner_update_us"``) to percentiles from
:func:`reactive_stepping.timing.percentiles_us`. ``BENCHMARKS`` lists them in
the order they run; all run in the same process so baselines share the
machine state of the figures they are compared with.
"""

BENCHMARKS: tuple[str, ...] = (
    "reactive_stepping.bench.planner",
    "reactive_stepping.bench.footstep",
    "reactive_stepping.bench.mpc_baseline",
    "reactive_stepping.bench.stabilizer",
)
