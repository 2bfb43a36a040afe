"""Plots and a markdown summary from a recorded run (``reactive-stepping report``).

Reads an MCAP file written by the recorder (rosbag2 layout, CDR) through
:func:`reactive_stepping.recording.mcap_io.iter_messages`; no rclpy needed. The series
that are plotted are also saved to ``series.npz`` in the output folder, so what
a figure shows can be checked against the recording.

Figures (PNG):

* ``xy_plane.png`` — the x–y plane: executed foot polygons, planned and
  modified footsteps, ZMP and COG paths (the paper's Fig. 2/8 view);
* ``com_zmp_time.png`` — COG and ZMP against time, per axis, reference and
  measured;
* ``trunk_error.png`` — the trunk error (desired − measured) with the
  dead-zone thresholds of eq. (38);
* ``swing_foot.png`` — swing-foot position and velocity (Fig. 6 view);
* ``cycle_time.png`` — histogram of the planner's cycle time.

A recording of the three-process loop (``run --transport ros``) also gives
``loop_stages.json`` and a section of ``summary.md``: where each tick's wall-clock
period goes (:mod:`reactive_stepping.recording.loop_stages`).
"""

from __future__ import annotations

import contextlib
import json
import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.recording.loop_stages import loop_stages, loop_stages_markdown
from reactive_stepping.recording.mcap_io import iter_messages
from reactive_stepping.topic_layout import reference_from_msg, seconds_from_time

# Topic names (contracts of the nodes).
TOPIC_REF_COM = "/reference/com"
TOPIC_REF_ZMP = "/reference/zmp"
TOPIC_FOOTSTEPS = "/reference/footsteps"
TOPIC_SWING = "/reference/swing_foot"
TOPIC_MEAS_COM = "/stabilizer/com"
TOPIC_MEAS_ZMP = "/stabilizer/zmp"
TOPIC_TRUNK_ERROR = "/trunk_error"
TOPIC_DIAGNOSTICS = "/diagnostics"
TOPIC_GROUND_TRUTH = "/sim/ground_truth"
TOPIC_EVENTS = "/sim/events"
TOPIC_REFERENCE = "/reference"
TOPIC_CYCLE_TIME = "/planner/cycle_time"

SOLE_LENGTH = 0.21  # [m] Talos box sole (x)
SOLE_WIDTH = 0.13  # [m] Talos box sole (y)

LOOP_STAGES_FILE = "loop_stages.json"
FIGURES = ("xy_plane.png", "com_zmp_time.png", "trunk_error.png", "swing_foot.png",
           "cycle_time.png")


def _stamp(header: Any) -> float:
    return seconds_from_time(header.stamp)


def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


@dataclass
class RunSeries:
    """Time series extracted from one recording; arrays are (n, k) with t in column 0."""

    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    # (plan time [s], rows [key, x, y, yaw, t_land]): key identifies the step — its index
    # from /reference when recorded, else its landing time from /reference/footsteps.
    footstep_plans: list[tuple[float, np.ndarray]] = field(default_factory=list)
    thresholds: dict[str, float] = field(default_factory=dict)
    fall_time: float | None = None  # [s] first ``fall`` event of /sim/events
    end_time: float | None = None  # [s] time of the last footstep plan message

    def get(self, key: str) -> np.ndarray:
        """Series ``key`` or an empty (0, 4) array."""
        return self.arrays.get(key, np.zeros((0, 4)))


def extract_series(path: str | Path) -> RunSeries:
    """Read the series the report plots from an MCAP recording."""
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError("mcap", str(path), "no such file")
    rows: dict[str, list[list[float]]] = defaultdict(list)
    out = RunSeries()
    point_topics = {
        TOPIC_REF_COM: "ref_com", TOPIC_REF_ZMP: "ref_zmp",
        TOPIC_MEAS_COM: "meas_com", TOPIC_MEAS_ZMP: "meas_zmp",
    }
    indexed_plans: list[tuple[float, np.ndarray]] = []
    for rec in iter_messages(path):
        topic, msg, log_ns = rec.topic, rec.decoded, rec.log_time_ns
        if msg is None:
            continue
        if topic in point_topics:
            p = msg.point
            rows[point_topics[topic]].append([_stamp(msg.header), p.x, p.y, p.z])
        elif topic == TOPIC_TRUNK_ERROR:
            p, v = msg.pose.pose.position, msg.twist.twist.linear
            rows["trunk_error"].append([_stamp(msg.header), p.x, p.y, p.z, v.x, v.y, v.z])
        elif topic == TOPIC_SWING:
            p = msg.pose.position
            rows["swing"].append([_stamp(msg.header), p.x, p.y, p.z, _yaw(msg.pose.orientation)])
        elif topic == TOPIC_GROUND_TRUTH:
            p = msg.pose.pose.position
            rows["base"].append([_stamp(msg.header), p.x, p.y, p.z])
        elif topic == TOPIC_CYCLE_TIME:
            rows["cycle_time"].append([1e-9 * log_ns, float(msg.data)])  # std_msgs/Float64 [us]
        elif topic == TOPIC_REFERENCE:
            ref = reference_from_msg(msg)
            indexed = np.array(
                [[float(f.index), f.position[0], f.position[1], f.yaw, f.t_land]
                 for f in ref.footsteps]
            ).reshape(-1, 5)
            if not indexed_plans or not np.array_equal(indexed_plans[-1][1], indexed):
                indexed_plans.append((ref.t, indexed))
            out.end_time = max(out.end_time or ref.t, ref.t)
        elif topic == TOPIC_FOOTSTEPS:
            poses = np.array(
                [[_stamp(ps.header), ps.pose.position.x, ps.pose.position.y,
                  _yaw(ps.pose.orientation), _stamp(ps.header)] for ps in msg.poses]
            ).reshape(-1, 5)
            t_plan = _stamp(msg.header)
            if not out.footstep_plans or not np.array_equal(out.footstep_plans[-1][1], poses):
                out.footstep_plans.append((t_plan, poses))
            out.end_time = max(out.end_time or t_plan, t_plan)
        elif topic == TOPIC_EVENTS:
            for status in msg.status:
                if status.message == "fall" and out.fall_time is None:
                    out.fall_time = _stamp(msg.header)
        elif topic == TOPIC_DIAGNOSTICS:
            for status in msg.status:
                for kv in status.values:
                    if kv.key.startswith("threshold."):
                        with contextlib.suppress(ValueError):
                            out.thresholds[kv.key] = float(kv.value)
    if indexed_plans:  # step identity by index beats identity by (re-timed) landing time
        out.footstep_plans = indexed_plans
    for key, r in rows.items():
        arr = np.asarray(r, dtype=float)
        out.arrays[key] = arr[np.argsort(arr[:, 0], kind="stable")]  # file order -> time order
    if "swing" in out.arrays:
        s = _last_sample_per_stamp(out.arrays["swing"])
        if len(s) > 2:
            vel = np.gradient(s[:, 1:4], s[:, 0], axis=0)  # [m/s]
            out.arrays["swing_velocity"] = np.column_stack([s[:, 0], vel])
    return out


def _last_sample_per_stamp(rows: np.ndarray) -> np.ndarray:
    """Rows sorted by time (column 0) with repeated stamps dropped, keeping the last one.

    A stamp published twice (a re-plan within one tick) would make a zero time step
    in :func:`numpy.gradient` (division by zero); the later sample is the current one.
    """
    if len(rows) == 0:
        return rows
    t = rows[:, 0]  # [s]
    last_of_stamp = np.append(t[1:] != t[:-1], True)
    return rows[last_of_stamp]


def _foot_polygon(x: float, y: float, yaw: float) -> np.ndarray:
    hx, hy = SOLE_LENGTH / 2.0, SOLE_WIDTH / 2.0
    corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy], [hx, hy]])
    c, s = math.cos(yaw), math.sin(yaw)
    return corners @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def _plans_before_fall(series: RunSeries) -> list[np.ndarray]:
    """Footstep plans made up to the fall (all of them if the robot did not fall)."""
    fall = series.fall_time
    return [poses for t, poses in series.footstep_plans if fall is None or t <= fall]


def final_footsteps(series: RunSeries) -> dict[float, np.ndarray]:
    """Step key -> last planned (x, y, yaw) of the steps that landed (before any fall)."""
    last: dict[float, np.ndarray] = {}
    t_land: dict[float, float] = {}
    for poses in _plans_before_fall(series):
        for row in poses:
            key = round(float(row[0]), 3)
            last[key], t_land[key] = row[1:4], float(row[4])
    end = series.fall_time if series.fall_time is not None else series.end_time
    return {k: v for k, v in last.items() if end is None or t_land[k] <= end}


def first_footsteps(series: RunSeries) -> dict[float, np.ndarray]:
    """Landing time [s] -> first planned (x, y, yaw) of that step."""
    first: dict[float, np.ndarray] = {}
    for poses in _plans_before_fall(series):
        for row in poses:
            first.setdefault(round(float(row[0]), 3), row[1:4])
    return first


def run_label(path: str | Path) -> str:
    """A legend label: the file name, or its folder for the recorder's ``run.mcap``."""
    p = Path(path)
    return p.parent.name if p.stem == "run" and p.parent.name else p.stem


def write_report(
    path: str | Path, out_dir: str | Path, compare: str | Path | None = None
) -> dict[str, Any]:
    """Write the PNG figures, ``series.npz`` and ``summary.md``; returns what was written.

    Args:
        path: The run's MCAP file.
        out_dir: Output folder (created).
        compare: Optional second recording (e.g. reactive off) overlaid on the plots.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    series = extract_series(path)
    other = extract_series(compare) if compare is not None else None
    label = run_label(path)
    other_label = run_label(compare) if compare is not None else ""

    # x–y plane.
    fig, ax = plt.subplots(figsize=(7, 6))
    planned, executed = first_footsteps(series), final_footsteps(series)
    for t_land, (x, y, yaw) in executed.items():
        poly = _foot_polygon(x, y, yaw)
        ax.plot(poly[:, 0], poly[:, 1], "k-", lw=1.2)
        first = planned.get(t_land)
        if first is not None and np.linalg.norm(first[:2] - executed[t_land][:2]) > 1e-3:
            pp = _foot_polygon(*first)
            ax.plot(pp[:, 0], pp[:, 1], "k:", lw=1.0)
            ax.annotate("", xy=(x, y), xytext=(first[0], first[1]),
                        arrowprops={"arrowstyle": "->", "color": "tab:red"})
    for key, style, name in (("ref_zmp", "tab:red", "ZMP ref"), ("meas_zmp", "tab:orange", "ZMP"),
                             ("ref_com", "tab:blue", "COG ref"), ("meas_com", "tab:cyan", "COG")):
        a = series.get(key)
        if len(a):
            ax.plot(a[:, 1], a[:, 2], color=style, lw=1.0, label=f"{name} ({label})")
    if other is not None:
        for key, name in (("ref_com", "COG ref"), ("meas_com", "COG")):
            a = other.get(key)
            if len(a):
                ax.plot(a[:, 1], a[:, 2], "--", lw=1.0, label=f"{name} ({other_label})")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7)
    ax.set_title("x–y plane: footsteps (dotted: as first planned), ZMP and COG")
    fig.tight_layout()
    fig.savefig(out / "xy_plane.png", dpi=110)
    plt.close(fig)

    # COG and ZMP against time.
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, axis in enumerate("xy"):
        ax = axes[i]
        for key, name in (("ref_com", "COG ref"), ("meas_com", "COG"), ("ref_zmp", "ZMP ref"),
                          ("meas_zmp", "ZMP")):
            a = series.get(key)
            if len(a):
                ax.plot(a[:, 0], a[:, 1 + i], lw=1.0, label=name)
        if other is not None:
            a = other.get("meas_com")
            if len(a):
                ax.plot(a[:, 0], a[:, 1 + i], "--", lw=1.0, label=f"COG ({other_label})")
        ax.set_ylabel(f"{axis} [m]")
        ax.legend(fontsize=7, ncol=3)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out / "com_zmp_time.png", dpi=110)
    plt.close(fig)

    # Trunk error with thresholds.
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    te = series.get("trunk_error")
    for row, (name, unit, offset) in enumerate((("position", "m", 1), ("velocity", "m/s", 4))):
        ax = axes[row]
        if len(te):
            for i, axis in enumerate("xy"):
                ax.plot(te[:, 0], te[:, offset + i], lw=1.0, label=f"e_{axis}")
        thr = series.thresholds.get(f"threshold.{name}")
        if thr is not None:
            ax.axhline(thr, color="k", ls="--", lw=0.8)
            ax.axhline(-thr, color="k", ls="--", lw=0.8, label="dead zone")
        ax.set_ylabel(f"{name} error [{unit}]")
        ax.legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out / "trunk_error.png", dpi=110)
    plt.close(fig)

    # Swing foot.
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    sw, swv = series.get("swing"), series.get("swing_velocity")
    for i, axis in enumerate("xyz"):
        if len(sw):
            axes[0].plot(sw[:, 0], sw[:, 1 + i], lw=1.0, label=axis)
        if len(swv):
            axes[1].plot(swv[:, 0], swv[:, 1 + i], lw=1.0, label=axis)
    axes[0].set_ylabel("swing foot position [m]")
    axes[1].set_ylabel("swing foot velocity [m/s]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "swing_foot.png", dpi=110)
    plt.close(fig)

    # Planner cycle time.
    fig, ax = plt.subplots(figsize=(7, 4))
    ct = series.get("cycle_time")
    if len(ct):
        ax.hist(ct[:, 1], bins=50)
    ax.set_xlabel("planner cycle time [us]")
    ax.set_ylabel("cycles")
    fig.tight_layout()
    fig.savefig(out / "cycle_time.png", dpi=110)
    plt.close(fig)

    np.savez(out / "series.npz", **series.arrays)  # type: ignore[arg-type]
    written: dict[str, Any] = {"figures": [str(out / f) for f in FIGURES],
                               "series": str(out / "series.npz")}
    summary = _summary_markdown(series, label, other, other_label)
    stages = loop_stages(path)
    if stages is not None:
        (out / LOOP_STAGES_FILE).write_text(json.dumps(stages, indent=2) + "\n")
        written["loop_stages"] = str(out / LOOP_STAGES_FILE)
        summary += "\n" + "\n".join(loop_stages_markdown(stages))
    (out / "summary.md").write_text(summary)
    written["summary"] = str(out / "summary.md")
    return written


def _summary_markdown(series: RunSeries, label: str, other: RunSeries | None,
                      other_label: str) -> str:
    lines = [f"# Run report: {label}", ""]

    def stats(s: RunSeries, name: str) -> list[str]:
        rc, mc = s.get("ref_com"), s.get("meas_com")
        out = [f"## {name}", ""]
        if len(rc):
            out.append(f"- duration of reference: {rc[-1, 0] - rc[0, 0]:.3f} s ({len(rc)} samples)")
        if len(rc) and len(mc):
            n = min(len(rc), len(mc))
            err = np.linalg.norm(rc[:n, 1:3] - mc[:n, 1:3], axis=1)
            rms = math.sqrt(float(np.mean(err**2)))
            out.append(f"- COG tracking error RMS (x, y): {rms:.4f} m")
        if s.fall_time is not None:
            out.append(f"- **fell at {s.fall_time:.3f} s** (footstep figures up to the fall)")
        planned, executed = first_footsteps(s), final_footsteps(s)
        changes = [float(np.linalg.norm(executed[k][:2] - planned[k][:2]))
                   for k in executed if k in planned]
        moved = [c for c in changes if c > 1e-3]
        out.append(f"- footsteps: {len(executed)}, modified: {len(moved)}"
                   + (f", largest change {max(moved):.3f} m" if moved else ""))
        ct = s.get("cycle_time")
        if len(ct):
            out.append(f"- planner cycle time p50 {np.percentile(ct[:, 1], 50):.1f} us, "
                       f"p99 {np.percentile(ct[:, 1], 99):.1f} us")
        base = s.get("base")
        if len(base):
            out.append(f"- base height min {base[:, 3].min():.3f} m")
        return [*out, ""]

    lines += stats(series, label)
    if other is not None:
        lines += stats(other, other_label)
    lines += ["Figures: " + ", ".join(f"`{f}`" for f in FIGURES), ""]
    return "\n".join(lines)
