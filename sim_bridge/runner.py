"""In-process runs: the simulation core and a controller in one Python loop, fast.

``run_inproc`` is what ``reactive-stepping run --transport inproc`` calls. The
loop is the lockstep of the ROS transport without the transport: observation
of tick k -> controller -> joint command of tick k -> advance one control period.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sim_bridge.config import Scenario, SimConfig
from sim_bridge.controllers import make_controller
from sim_bridge.sim import TalosSim
from sim_bridge.summary import build_summary, write_summary

LOG = logging.getLogger(__name__)

TRANSPORT_INPROC = "inproc"


@dataclass
class InprocResult:
    """The summary and the simulation (for video, inspection in tests)."""

    summary: dict[str, Any]
    sim: TalosSim


def simulate(
    scenario: Scenario,
    controller: str | None = None,
    *,
    base: SimConfig | None = None,
    stop_after_fall: float | None = None,
) -> InprocResult:
    """Run ``scenario`` with ``controller`` (default: the scenario's); no files written.

    ``stop_after_fall`` [s]: end the run this long after a fall (None: run the full
    duration, as the ROS transport does, so both summaries compare key by key).
    """
    name = controller if controller is not None else scenario.controller
    sim = TalosSim.from_scenario(scenario, base)
    ctrl = make_controller(name, scenario=scenario)
    obs = sim.reset()
    ctrl.reset(obs, sim.info)
    n_steps = round(scenario.duration / sim.cfg.control_period)
    wall_start = time.perf_counter()
    for _ in range(n_steps):
        obs = sim.step(ctrl.step(obs))
        if (
            stop_after_fall is not None
            and obs.fall_time is not None
            and obs.t >= obs.fall_time + stop_after_fall
        ):
            break
    wall = time.perf_counter() - wall_start
    rtf = sim.log.sim_time / wall if wall > 0.0 else float("inf")
    summary = build_summary(
        sim.log,
        scenario=scenario.name,
        transport=TRANSPORT_INPROC,
        controller=name,
        real_time_factor=rtf,
    )
    LOG.info(
        "%s / %s: fell=%s, %.2f s simulated at %.1fx real time",
        scenario.name,
        name,
        summary["fell"],
        sim.log.sim_time,
        rtf,
    )
    return InprocResult(summary=summary, sim=sim)


def run_inproc(
    scenario: Scenario,
    controller: str | None,
    out_dir: Path,
    video: bool,
    duration: float | None = None,
) -> dict[str, Any]:
    """Simulate, write ``out_dir/summary.json`` (and ``run.mp4`` with ``video``)."""
    result = simulate(scenario.with_duration(duration), controller)
    write_summary(result.summary, out_dir)
    if video:
        from sim_bridge.video import render_video

        render_video(
            result.sim.model, result.sim.log.frames, out_dir / "run.mp4", result.sim.cfg.video
        )
    result.sim.close()
    return result.summary
