"""``CaseRunner``: runs cases one after the other on one compiled simulation.

Importing MuJoCo, pinocchio and the controller costs seconds and compiling the
model a fraction of one; a runner keeps its :class:`~sim_bridge.robot.sim.TalosSim`
and resets it between cases (rebuilt only when a case needs other physics or
another bob). Each case gets a fresh controller. The same case gives the same
result on any runner (the simulation is single-threaded and deterministic).
The Ray engine wraps one runner per actor (:mod:`sim_bridge.grid.engine`).
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Mapping
from typing import Any

os.environ.setdefault("MUJOCO_GL", "osmesa")  # before anything imports MuJoCo
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

from sim_bridge.grid.cases import CONTROLLER, STOP_AFTER_FALL, Case

ERROR_KEY = "__error__"  # run_safe: the case raised (the text of the exception)
# Keys of a result row that depend on the machine, not on the case.
TIMING_KEYS = ("wall_time", "real_time_factor", "worker", "sim_reused", "attempts")
# Keys of a result row that robustness.json leaves out (kept in results.jsonl).
PRIVATE_KEYS = (*TIMING_KEYS, "key", "summary")


def footsteps_modified_of(modified: Mapping[str, Any]) -> dict[str, Any]:
    """``footsteps_modified`` of a summary or row as a row holds it: count and largest change
    [m], 0 when absent."""
    return {
        "count": int(modified.get("count", 0)),
        "largest_change": float(modified.get("largest_change", 0.0)),
    }


def row_of(case: Case, summary: Mapping[str, Any]) -> dict[str, Any]:
    """The result row of one case (robustness.json keys, see reactive_stepping.cli.robustness)."""
    push = summary.get("push") or {}
    modified = summary.get("footsteps_modified") or {}
    row: dict[str, Any] = {
        "key": case.key,
        "scenario": case.scenario,
        **dict(case.labels),
        "azimuth_deg": case.azimuth_deg,
        "impact_time": case.impact_time,
        "reactive": case.reactive,
        "mass": push.get("mass"),
        "speed": push.get("speed"),
        "speed_requested": push.get("speed_requested"),
        "fell": bool(summary["fell"]),
        "fall_time": summary.get("fall_time"),
        "fall_reason": summary.get("fall_reason"),
        "time_to_recover": summary.get("time_to_recover"),
        "contact_time": push.get("contact_time"),
        "separation_time": push.get("separation_time"),
        "com_velocity_change": push.get("com_velocity_change"),
        "push_velocity_change": push.get("push_velocity_change"),
        "impulse": push.get("impulse"),
        "footsteps_modified": footsteps_modified_of(modified),
        "max_tilt_deg": float(summary["max_tilt_deg"]),
        "com_tracking_rms": summary.get("com_tracking_rms"),
        "sim_time": float(summary["duration"]),
        "command": case.command(),
    }
    return row


class RunnerBase:
    """What the engine calls on every runner: ``run`` (a subclass's), :meth:`run_safe`,
    :meth:`ping`; the runner's identity and case count."""

    def __init__(self) -> None:
        self.cases_run = 0
        self.worker = f"{socket.gethostname()}:{os.getpid()}"

    def run(self, case_doc: Mapping[str, Any]) -> dict[str, Any]:
        """One case; its row."""
        raise NotImplementedError

    def run_safe(self, case_doc: Mapping[str, Any]) -> dict[str, Any]:
        """:meth:`run`, an exception returned as ``{ERROR_KEY: "Type: message"}``.

        (Exceptions cross Ray as text: a project exception need not be picklable.)
        """
        try:
            return self.run(case_doc)
        except Exception as exc:  # reported by the engine, never dropped
            return {ERROR_KEY: f"{type(exc).__name__}: {exc}"}

    def ping(self) -> str:
        """The worker's identity (the engine waits for every actor before timing)."""
        return self.worker


class CaseRunner(RunnerBase):
    """Runs :class:`Case` objects (as dicts) on one reusable simulation."""

    def __init__(self) -> None:
        from sim_bridge.robot.sim import TalosSim

        super().__init__()
        self._sim: TalosSim | None = None

    def run(self, case_doc: Mapping[str, Any]) -> dict[str, Any]:
        """Simulate one case; the row of :func:`row_of` plus timing keys."""
        row, _ = self.run_with_result(case_doc)
        return row

    def run_with_result(self, case_doc: Mapping[str, Any]) -> tuple[dict[str, Any], Any]:
        """:meth:`run`, and the :class:`~sim_bridge.runner.InprocResult` (its controller)."""
        from sim_bridge.runner import reusable, simulate

        case = Case.from_dict(case_doc)
        scenario = case.build()
        reused = self._sim is not None and reusable(self._sim, scenario)
        wall0 = time.perf_counter()
        stop = None if case.full_duration else STOP_AFTER_FALL
        result = simulate(scenario, CONTROLLER, stop_after_fall=stop, sim=self._sim)
        wall = time.perf_counter() - wall0
        self._sim = result.sim
        self._sim.log.frames.clear()
        self.cases_run += 1
        row = row_of(case, result.summary)
        row.update(
            wall_time=wall,
            real_time_factor=float(result.summary["real_time_factor"]),
            worker=self.worker,
            sim_reused=reused,
        )
        if case.keep_summary:
            row["summary"] = json.loads(json.dumps(result.summary))  # as summary.json holds it
        return row, result

