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

from sim_bridge.controllers import Controller, make_controller
from sim_bridge.evaluation import NO_STEPPER, EvaluationLog, evaluate
from sim_bridge.robot.config import Scenario, SimConfig
from sim_bridge.robot.sim import RunLog, TalosSim
from sim_bridge.summary import build_summary, write_summary

LOG = logging.getLogger(__name__)

TRANSPORT_INPROC = "inproc"


def evaluation_extra(ctrl: Controller, log: RunLog) -> dict[str, Any]:
    """The evaluation keys (:mod:`sim_bridge.evaluation`) of an in-process run."""
    evaluation = getattr(ctrl, "evaluation", None)
    settings = getattr(ctrl, "evaluation_settings", NO_STEPPER)
    if not isinstance(evaluation, EvaluationLog):
        evaluation = EvaluationLog()
    push = log.pushes[0] if log.pushes else None
    extra = evaluate(
        evaluation,
        settings,
        impact_time=None if push is None else push.contact_time,
        fall_time=log.fall_time,
    )
    summary_extra = getattr(ctrl, "summary_extra", None)
    if callable(summary_extra):
        extra.update(summary_extra())
    return extra


def reusable(sim: TalosSim, scenario: Scenario, base: SimConfig | None = None) -> bool:
    """``sim`` can run ``scenario`` after a reset: same SimConfig and the same bob."""
    return sim.cfg == scenario.sim_config(base) and sim.same_bob(scenario.push)


@dataclass
class InprocResult:
    """The summary, the simulation and the controller (for video, inspection in tests)."""

    summary: dict[str, Any]
    sim: TalosSim
    controller: Controller | None = None


def simulate(
    scenario: Scenario,
    controller: str | None = None,
    *,
    base: SimConfig | None = None,
    stop_after_fall: float | None = None,
    sim: TalosSim | None = None,
) -> InprocResult:
    """Run ``scenario`` with ``controller`` (default: the scenario's); no files written.

    ``stop_after_fall`` [s]: end the run this long after a fall (None: run the full
    duration, as the ROS transport does, so both summaries compare key by key).
    ``sim``: a compiled simulation to reuse (reset with the scenario's push) when it
    has the scenario's physics and bob (:func:`reusable`); else a new one is built.
    """
    name = controller if controller is not None else scenario.controller
    if sim is not None and reusable(sim, scenario, base):
        sim.configure_push(scenario.push)
    else:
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
        extra=evaluation_extra(ctrl, sim.log),
    )
    LOG.info(
        "%s / %s: fell=%s, %.2f s simulated at %.1fx real time",
        scenario.name,
        name,
        summary["fell"],
        sim.log.sim_time,
        rtf,
    )
    return InprocResult(summary=summary, sim=sim, controller=ctrl)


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
        from sim_bridge.robot.video import render_video

        render_video(
            result.sim.model, result.sim.log.frames, out_dir / "run.mp4", result.sim.cfg.video
        )
    result.sim.close()
    return result.summary
