"""Where the period of the three-process loop goes, read from a ROS recording.

A recording of ``run --transport ros`` keeps, for every message, the time its writer
published it (``publish_time``: the DDS source timestamp, wall clock [ns]). In the
lockstep loop each tick k goes through five milestones, in this order, each stamped t_k:

1. ``/clock`` (the bridge starts tick k),
2. ``/reference/com`` (the planner's reference of t_k is out; the bridge waits for it),
3. the last of the four sensor messages (``/joint_states``, ``/imu``, the two foot
   wrenches: the bridge's sensors of t_k; the stabilizer runs once it has all four),
4. ``/joint_commands`` (the stabilizer's answer),
5. ``/trunk_error`` (its feedback for the planner; the bridge waits for it too),

and tick k+1 starts with the next ``/clock``. The wall time between two consecutive
milestones is one stage of the loop: the work of the process that publishes the later
one plus the delivery of the earlier one to it. The five stages of a tick add up to its
period exactly (they telescope), so their means say which process the period waits on.
An in-process recording (publish time = log time, simulated) has no such clock: None.
"""

from __future__ import annotations

import itertools
import struct
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from reactive_stepping.recording.mcap_io import RecordedMessage, iter_messages
from reactive_stepping.timing import NS_PER_S, percentiles_us

SENSOR_TOPICS = ("/joint_states", "/imu", "/left_foot/wrench", "/right_foot/wrench")
SENSORS = "sensors"  # milestone: the last of SENSOR_TOPICS
MILESTONES = ("/clock", "/reference/com", SENSORS, "/joint_commands", "/trunk_error")
TOPICS = ("/clock", "/reference/com", *SENSOR_TOPICS, "/joint_commands", "/trunk_error")
STAGES = (  # (name, from milestone, to milestone; "next /clock": the following tick's)
    ("planner", "/clock", "/reference/com"),
    ("bridge_sensors", "/reference/com", SENSORS),
    ("stabilizer", SENSORS, "/joint_commands"),
    ("feedback", "/joint_commands", "/trunk_error"),
    ("bridge_step", "/trunk_error", "next /clock"),
)
_CDR_LITTLE_ENDIAN = 0x01  # [-] second byte of the CDR encapsulation header
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_STAMP_BE = struct.Struct(">iI")
S_PER_NS = 1.0 / NS_PER_S  # [s/ns]


def cdr_stamp_ns(data: bytes) -> int:
    """The first ``builtin_interfaces/Time`` of a CDR message [ns].

    It is the header stamp of a message that starts with a ``std_msgs/Header`` and the
    ``clock`` of a ``rosgraph_msgs/Clock``: the first 8 bytes after the 4-byte
    encapsulation header, aligned on 4.
    """
    if len(data) < 4 + _STAMP.size:
        raise ValueError(f"{len(data)} bytes: too short for a stamped CDR message")
    layout = _STAMP if data[1] == _CDR_LITTLE_ENDIAN else _STAMP_BE
    sec, nanosec = layout.unpack_from(data, 4)
    return sec * NS_PER_S + nanosec


def _percentiles(seconds: np.ndarray) -> dict[str, float]:
    """:func:`~reactive_stepping.timing.percentiles_us` plus the mean [us]."""
    return {**percentiles_us(seconds), "mean": float(seconds.mean()) * 1e6}


def _milestone_ns(first: dict[str, dict[int, int]], milestone: str, stamp: int) -> int | None:
    """Publish time [ns] of ``milestone`` of the tick stamped ``stamp`` (None: missing)."""
    if milestone != SENSORS:
        return first[milestone].get(stamp)
    times = [first[topic].get(stamp) for topic in SENSOR_TOPICS]
    return None if any(t is None for t in times) else max(t for t in times if t is not None)


def loop_stages_of(messages: Iterable[RecordedMessage]) -> dict[str, Any] | None:
    """The loop's stages from the milestone messages (module docstring), or None.

    Returns ``{"ticks", "period_us": {p50, p99, max, n, mean}, "stages": {name: {p50, p99,
    max, n, mean, share}}, "real_time_factor", "out_of_order_ticks"}`` [us] over the ticks
    with every milestone and a next ``/clock``; ``share`` is the stage's mean over the
    mean period, ``real_time_factor`` the control period over the mean period,
    ``out_of_order_ticks`` the ticks where a stage is not positive (not the lockstep
    order). None when no tick is complete or the publish times are simulated time.
    """
    first: dict[str, dict[int, int]] = {topic: {} for topic in TOPICS}
    wall_clock = False
    for msg in messages:
        times = first.get(msg.topic)
        if times is None:
            continue
        stamp = cdr_stamp_ns(msg.data)
        times.setdefault(stamp, msg.publish_time_ns)  # the first of a stamp
        wall_clock = wall_clock or msg.publish_time_ns != msg.log_time_ns
    clocks = sorted(first["/clock"])
    if not wall_clock or len(clocks) < 2:
        return None
    rows = []
    for stamp, following in itertools.pairwise(clocks):
        points = [_milestone_ns(first, m, stamp) for m in MILESTONES]
        if any(p is None for p in points):
            continue
        points.append(first["/clock"][following])
        rows.append((following - stamp, np.diff(np.asarray(points, dtype=np.int64))))
    if not rows:
        return None
    control_period = float(np.median([r[0] for r in rows])) * S_PER_NS  # [s] simulated
    stages = np.array([r[1] for r in rows], dtype=float) * S_PER_NS  # (ticks, 5) [s] wall
    period = stages.sum(axis=1)
    mean_period = float(period.mean())
    out: dict[str, Any] = {
        "ticks": len(rows),
        "period_us": _percentiles(period),
        "stages": {},
        "real_time_factor": control_period / mean_period,
        "out_of_order_ticks": int(np.count_nonzero((stages <= 0.0).any(axis=1))),
    }
    for i, (name, _, _) in enumerate(STAGES):
        stats = _percentiles(stages[:, i])
        stats["share"] = float(stages[:, i].mean()) / mean_period
        out["stages"][name] = stats
    return out


def loop_stages(path: str | Path) -> dict[str, Any] | None:
    """:func:`loop_stages_of` the milestone topics of the MCAP file ``path``."""
    return loop_stages_of(iter_messages(path, TOPICS, decode=False))


def loop_stages_markdown(stages: dict[str, Any] | None) -> list[str]:
    """Lines of the report's section on the loop's stages (empty without them)."""
    if stages is None:
        return []
    p = stages["period_us"]
    lines = [
        "## Loop stages (wall time between the publishes of each tick)",
        "",
        f"- {stages['ticks']} ticks, period p50 {p['p50'] / 1e3:.2f} ms, p99 "
        f"{p['p99'] / 1e3:.2f} ms, max {p['max'] / 1e3:.2f} ms; real-time factor "
        f"{stages['real_time_factor']:.2f}; ticks out of the lockstep order: "
        f"{stages['out_of_order_ticks']}",
        "",
        "| stage | from | to | p50 [ms] | p99 [ms] | max [ms] | share of the period |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, start, end in STAGES:
        s = stages["stages"][name]
        lines.append(
            f"| {name} | {_label(start)} | {_label(end)} | {s['p50'] / 1e3:.2f} | "
            f"{s['p99'] / 1e3:.2f} | "
            f"{s['max'] / 1e3:.2f} | {100.0 * s['share']:.0f} % |"
        )
    return [*lines, ""]


def _label(milestone: str) -> str:
    return "the last sensor" if milestone == SENSORS else f"`{milestone}`"
