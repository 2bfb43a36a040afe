"""``summary.json`` of a run, built from the simulation's :class:`~sim_bridge.robot.sim.RunLog`.

Keys (controllers add theirs through ``extra``)::

    scenario, transport, controller, fell, fall_time, duration,
    push {mass, speed, azimuth_deg, height, impulse}, max_tilt_deg, real_time_factor

* ``duration`` [s]: simulated time of the run;
* ``fall_time`` [s] or null; ``fall_reason`` (extra key) says which criterion;
* ``push``: null when no pendulum swing happened; else the first swing's
  ``mass`` [kg], ``speed`` [m/s] of the bob measured just before contact (null
  if it never touched), ``azimuth_deg`` [deg] (side it came from), ``height``
  [m] aimed impact height, ``impulse`` [N*s] |integrated contact force on the
  robot| over the strike (first contact to separation: one swing is one strike,
  see :mod:`sim_bridge.robot.sim`), ``com_velocity_change`` {``x``, ``y``,
  ``norm``} [m/s] the true COM velocity change over the strike (null if the
  bob never separated within the run), ``push_velocity_change`` {``x``, ``y``,
  ``norm``} [m/s] the strike's own velocity change, the bob's impulse over the
  robot's mass (horizontal: the push's size, whatever the controller does during
  the strike; the COM change adds the floor's impulse); plus ``impulse_vector`` [N*s] (x, y, z,
  world), ``speed_requested``, ``contact_time`` and ``separation_time`` [s];
* ``real_time_factor``: simulated time / wall-clock time of the loop.

``extra`` entries are merged last and may add keys but not silently replace the
simulator's ones. Both runners add the evaluation keys of the closed loop, computed by
the one function :func:`sim_bridge.evaluation.evaluate` (definitions there):
``com_tracking_rms`` [m], ``distance_travelled`` [m], ``steps_taken``,
``reactive`` (bool), ``footsteps_modified`` {``count``, ``largest_change`` [m]},
``time_to_recover`` [s] or null. The ROS runner also adds ``ticks``,
``commands`` (the bridge's command counters) and ``recording``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from reactive_stepping.errors import InvalidInputError
from sim_bridge.robot.sim import PushRecord, RunLog

SUMMARY_KEYS = (
    "scenario",
    "transport",
    "controller",
    "fell",
    "fall_time",
    "duration",
    "push",
    "max_tilt_deg",
    "real_time_factor",
)


def push_summary(rec: PushRecord | None) -> dict[str, Any] | None:
    """The ``push`` block of one pendulum swing (None: no swing)."""
    if rec is None:
        return None
    return {
        "mass": float(rec.mass),
        "speed": None if rec.contact_speed is None else float(rec.contact_speed),
        "azimuth_deg": float(rec.azimuth_deg),
        "height": float(rec.height),
        "impulse": rec.impulse_norm,
        "impulse_vector": [float(v) for v in rec.impulse],
        "speed_requested": float(rec.speed_requested),
        "contact_time": None if rec.contact_time is None else float(rec.contact_time),
        "separation_time": None if rec.separation_time is None else float(rec.separation_time),
        "com_velocity_change": velocity_change_summary(rec.com_velocity_change),
        "push_velocity_change": velocity_change_summary(rec.push_velocity_change),
    }


def velocity_change_summary(dv: np.ndarray | None) -> dict[str, float] | None:
    """``{"x", "y", "norm"}`` [m/s] of a horizontal velocity change (None: none measured)."""
    if dv is None:
        return None
    return {"x": float(dv[0]), "y": float(dv[1]), "norm": float(math.hypot(dv[0], dv[1]))}


def build_summary(
    log: RunLog,
    *,
    scenario: str,
    transport: str,
    controller: str,
    real_time_factor: float,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The summary dict of a run (see the module docstring for keys and units)."""
    summary: dict[str, Any] = {
        "scenario": scenario,
        "transport": transport,
        "controller": controller,
        "fell": log.fall_time is not None,
        "fall_time": log.fall_time,
        "duration": float(log.sim_time),
        "push": push_summary(log.pushes[0] if log.pushes else None),
        "max_tilt_deg": float(log.max_tilt_deg),
        "real_time_factor": float(real_time_factor),
        "fall_reason": log.fall_reason,
        "pushes": len(log.pushes),
    }
    for key, value in (extra or {}).items():
        if key in SUMMARY_KEYS:
            raise InvalidInputError("extra", key, "would overwrite a simulator summary key")
        summary[key] = value
    return summary


def write_summary(summary: Mapping[str, Any], out_dir: Path) -> Path:
    """Write ``out_dir/summary.json`` (pretty, sorted keys) and return its path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "summary.json"
    path.write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    return path
