"""``reactive-stepping run --transport ros``: the bridge and controllers as processes, recorded.

:func:`run_ros` does, in order:

1. picks the ROS environment: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a
   ``ROS_DOMAIN_ID`` of its own unless one is set (so parallel runs never talk);
2. writes ``DIR/scenario.yaml`` (the scenario as run) and
   ``DIR/sim_bridge_params.yaml`` (bridge parameters of this run);
3. starts the controller's node processes (the ``ros`` entry of
   :data:`sim_bridge.controllers.CONTROLLERS`; ``posture`` has
   none: the bridge holds the half-sitting posture itself; ``posture_node`` is
   the same posture from a controller process answering every tick), then
   ``sim_bridge_node`` with ``autostart: false``; logs go to ``DIR/<node>.log``;
4. records every topic to ``DIR/run.mcap`` with an in-process
   :class:`~reactive_stepping.ros.recorder_node.Recorder` (simulated time as log
   time), waits until the recorder is subscribed to every expected topic and the
   controller is connected, then calls ``/sim/start``;
5. waits for the bridge's ``done`` event, then until the recorder holds every
   message the bridge reports having published (nothing lost), stops the
   controllers and finalizes the MCAP file;
Signals (:class:`~sim_bridge.ros.shutdown.ShutdownSignals`): the first SIGINT or
SIGTERM starts a clean shutdown (the bridge stops the clock and writes summary.json,
the children are stopped, the MCAP finalized; the summary gets ``interrupted:
true``); further ones while shutting down are ignored with one line saying so. A
signal before the bridge ticked raises :class:`RunInterruptedError` ("nothing was
recorded yet"). Every child runs in a session of its own with a parent-death
signal (:func:`~sim_bridge.ros.shutdown.child_preexec`): it is stopped when the
runner exits for any reason, SIGKILL included.

6. returns the bridge's summary (``DIR/summary.json``, plus ``recording``:
   messages in run.mcap and the number lost, 0 unless the recorder fell
   behind, plus the evaluation keys of :mod:`sim_bridge.evaluation` computed
   from run.mcap with the same function as the in-process runner); with
   ``--video`` the bridge rendered ``DIR/run.mp4`` from its recorded frames
   after the loop.

Over ROS a controller is a factory ``(RunContext) -> ControllerPlan``, the ``ros``
entry of :func:`sim_bridge.controllers.register_controller`: the plan lists the node
processes to start (:class:`NodeSpec`), the topics they publish that the run must record, and
bridge parameters (``hold_without_controller: false`` for a real controller,
so the bridge waits for each tick's command). Example::

    def full_plan(ctx: RunContext) -> ControllerPlan:
        args = ("--ros-args", "-p", "use_sim_time:=true")
        return ControllerPlan(
            nodes=(NodeSpec("planner_node", args), NodeSpec("stabilizer_node", args)),
            record_topics=("/reference",),
            hold_without_controller=False,
        )

    register_controller("mine", ros="my_package.plans:full_plan")
"""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from reactive_stepping.errors import ReactiveSteppingError
from reactive_stepping.resources import config_path
from sim_bridge.controllers import resolve_factory
from sim_bridge.evaluation import (
    NO_STEPPER,
    EvaluationLog,
    EvaluationSettings,
    evaluate,
    evaluation_log_from_mcap,
    impact_time_of,
)
from sim_bridge.robot.config import BRIDGE_NODE_NAME, Scenario, load_scenario
from sim_bridge.ros.shutdown import ShutdownSignals, child_preexec

LOG = logging.getLogger(__name__)

MCAP_NAME = "run.mcap"
SUMMARY_NAME = "summary.json"
VIDEO_NAME = "run.mp4"
STARTUP_TIMEOUT = 60.0  # [s] wall: processes up, discovery complete
DRAIN_TIMEOUT = 15.0  # [s] wall: recorder catching up after the bridge's last tick
STOP_TIMEOUT = 10.0  # [s] wall: a node process exits after SIGTERM, else SIGKILL
MIN_REAL_TIME_FACTOR = 0.02  # bounds the wall-time budget of a run: duration / this
VIDEO_BUDGET = 600.0  # [s] wall: extra time allowed for rendering the video
POLL = 0.02  # [s]
LOCKSTEP_COMMAND_TIMEOUT = 5.0  # [s] wall, per tick, in runs with controller nodes
DONE_EVENT = "done"
BRIDGE_TOPICS = (
    "/clock",
    "/joint_states",
    "/imu",
    "/left_foot/wrench",
    "/right_foot/wrench",
    "/sim/ground_truth",
    "/sim/ground_truth/com",
    "/sim/events",
    "/diagnostics",
)


class RunInterruptedError(ReactiveSteppingError):
    """A SIGINT/SIGTERM stopped the run (raised out of :func:`run_ros` only before the
    bridge simulated anything: then nothing was recorded)."""


@dataclass(frozen=True)
class NodeSpec:
    """One node process of a controller: a console script of the venv and its arguments."""

    executable: str
    args: tuple[str, ...] = ()
    name: str = ""  # log file stem (default: the executable)


@dataclass(frozen=True)
class RunContext:
    """What a controller factory gets to build its plan."""

    scenario: Scenario
    scenario_file: Path  # the scenario as run (DIR/scenario.yaml)
    out_dir: Path
    options: Mapping[str, Any] = field(default_factory=dict)  # extra run options (e.g. reactive)


@dataclass(frozen=True)
class ControllerPlan:
    """The processes and settings of one controller in a ROS run."""

    nodes: tuple[NodeSpec, ...] = ()
    record_topics: tuple[str, ...] = ()  # published by the nodes; recorded before tick 0
    subscribes: tuple[str, ...] = ("/joint_states",)  # the nodes listen here before tick 0
    hold_without_controller: bool = True  # bridge: don't wait for commands nobody sends
    bridge_params: Mapping[str, Any] = field(default_factory=dict)
    # Latched std_msgs/Bool topics that must read true before tick 0 (the nodes'
    # ~/lockstep_ready: each sees the publishers of what it waits on every tick).
    ready_topics: tuple[str, ...] = ()
    # Thresholds of the evaluation figures (None: no stepper, nothing to evaluate).
    evaluation: EvaluationSettings | None = None


ControllerPlanFactory = Callable[[RunContext], ControllerPlan]


def posture_plan(ctx: RunContext) -> ControllerPlan:
    """``posture``: no controller process; the bridge holds half-sitting."""
    return ControllerPlan()


def posture_node_plan(ctx: RunContext) -> ControllerPlan:
    """``posture_node``: the same posture from a controller process, answering every tick."""
    return ControllerPlan(
        nodes=(
            NodeSpec(sys.executable, ("-m", "sim_bridge.ros.posture_node"), name="posture_node"),
        ),
        hold_without_controller=False,
    )


CONTROLLER_SETTLE = 0.5  # [s] wall: after discovery, before tick 0, when controller nodes run


def controller_plan_factory(name: str) -> ControllerPlanFactory:
    """The ROS plan factory of controller ``name`` (:data:`sim_bridge.controllers.CONTROLLERS`)."""
    factory: ControllerPlanFactory = resolve_factory(name, "ros")
    return factory


# --------------------------------------------------------------------------- environment


def ros_environment(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment of the run's processes: loopback DDS, a domain of its own."""
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if not env.get("ROS_DOMAIN_ID"):
        env["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 100)  # 1..100
    venv = str(Path(sys.prefix))
    prefixes = [p for p in env.get("AMENT_PREFIX_PATH", "").split(":") if p]
    if venv not in prefixes:
        env["AMENT_PREFIX_PATH"] = ":".join([venv, *prefixes])
    env.setdefault("MUJOCO_GL", "osmesa")
    env.setdefault("PYOPENGL_PLATFORM", env["MUJOCO_GL"])
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _executable(name: str) -> str:
    candidate = Path(sys.prefix) / "bin" / name
    return str(candidate) if candidate.exists() else name


def scenario_document(scenario: Scenario) -> dict[str, Any]:
    """The YAML document of a scenario (inverse of ``scenario_from_mapping``)."""
    doc: dict[str, Any] = {
        "name": scenario.name,
        "duration": scenario.duration,
        "controller": scenario.controller,
    }
    if scenario.description:
        doc["description"] = scenario.description
    if scenario.push is not None:
        doc["push"] = asdict(scenario.push)
    if scenario.sim_overrides:
        doc["sim"] = dict(scenario.sim_overrides)
    if scenario.gait is not None:
        doc["gait"] = dict(scenario.gait)
    doc.update(dict(scenario.sections))
    return doc


class _Process:
    """A node process with its log file, in a session of its own, dying with the runner."""

    def __init__(self, cmd: Sequence[str], env: Mapping[str, str], log_path: Path) -> None:
        self.cmd = list(cmd)
        self.log_path = log_path
        self._log = log_path.open("wb")
        self.proc = subprocess.Popen(
            self.cmd,
            env=dict(env),
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,  # a terminal's Ctrl-C reaches the runner only
            preexec_fn=child_preexec(),  # prctl + SIGINT ignored, no Python state
        )

    def alive(self) -> bool:
        return self.proc.poll() is None

    def interrupt(self) -> None:
        """Send SIGTERM (non-blocking; :meth:`stop` waits).

        Every node handles it as SIGINT (a clean stop); a child still importing
        (SIGINT ignored there, see :func:`child_preexec`) just ends.
        """
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)

    def stop(self, timeout: float = STOP_TIMEOUT) -> int:
        """SIGTERM, then SIGKILL after ``timeout``; returns the exit code."""
        self.interrupt()
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            LOG.warning("%s did not stop; sending SIGKILL", Path(self.cmd[0]).name)
            self.proc.kill()
            self.proc.wait(timeout)
        self._log.close()
        return int(self.proc.returncode)

    def tail(self, n: int = 20) -> str:
        self._log.flush()
        lines = self.log_path.read_text(errors="replace").splitlines()
        return "\n".join(lines[-n:])


def _wait_until(
    predicate: Callable[[], bool],
    timeout: float,
    alive: Sequence[_Process] = (),
    stop: threading.Event | None = None,
) -> bool:
    """Poll ``predicate`` until true or ``timeout`` [s]; RunInterruptedError if ``stop`` set."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if stop is not None and stop.is_set():
            raise RunInterruptedError("interrupted")
        if predicate():
            return True
        for p in alive:
            if not p.alive():
                raise ReactiveSteppingError(
                    f"{Path(p.cmd[0]).name} exited with code {p.proc.returncode}:\n{p.tail()}"
                )
        if stop is not None:
            stop.wait(POLL)
        else:
            time.sleep(POLL)
    return predicate()


# --------------------------------------------------------------------------- the run


def run_ros(
    scenario: Scenario | str | Path,
    controller: str,
    out_dir: Path,
    video: bool = False,
    duration: float | None = None,
    *,
    options: Mapping[str, Any] | None = None,
    bridge_params: Mapping[str, Any] | None = None,
    env: Mapping[str, str] | None = None,
    signals: ShutdownSignals | None = None,
) -> dict[str, Any]:
    """Run a scenario over ROS (bridge process + controller processes), recorded to MCAP.

    Args:
        scenario: A :class:`Scenario`, or its name / YAML file.
        controller: A name in :data:`sim_bridge.controllers.CONTROLLERS` with a ``ros`` entry.
        out_dir: Output folder: run.mcap, summary.json, run.mp4, logs.
        video: Render ``run.mp4`` at the end.
        duration: Simulated time [s]; None keeps the scenario's.
        options: Extra run options handed to the controller factory (``reactive``...).
        bridge_params: Extra ``sim_bridge_node`` parameters (e.g. ``mode``).
        env: Base environment (default: this process's).
        signals: SIGINT/SIGTERM handling already installed by the caller (the CLI
            installs it first thing); None: installed here for the run, then restored,
            and after a signal (once the run is shut down cleanly, summary written)
            KeyboardInterrupt is raised, so a loop of runs stops as on any Ctrl-C.

    Returns:
        The summary dict (also written to ``out_dir/summary.json``), with
        ``transport: "ros"`` (and ``interrupted: true`` after a signal).

    Raises:
        RunInterruptedError: a signal came before the bridge simulated anything.
    """
    own_signals = signals is None
    shutdown = signals if signals is not None else ShutdownSignals(_STOPPING).install()
    try:
        summary = _run_ros(
            scenario, controller, out_dir, video, duration, options, bridge_params, env,
            shutdown.requested,
        )
    except RunInterruptedError:
        if own_signals:
            raise KeyboardInterrupt from None  # nothing recorded: as any Ctrl-C for the caller
        raise
    finally:
        if own_signals:
            shutdown.restore()
    if own_signals and shutdown.requested.is_set():
        # The run was shut down cleanly; a caller that did not take the signals over (a
        # sweep) stops on Ctrl-C as it always did.
        raise KeyboardInterrupt
    return summary


_STOPPING = "stopping the run: clock, nodes, then the recording (further Ctrl-C are ignored)"


def _run_ros(
    scenario: Scenario | str | Path,
    controller: str,
    out_dir: Path,
    video: bool,
    duration: float | None,
    options: Mapping[str, Any] | None,
    bridge_params: Mapping[str, Any] | None,
    env: Mapping[str, str] | None,
    stop: threading.Event,
) -> dict[str, Any]:
    if stop.is_set():
        raise RunInterruptedError("interrupted before the run started: nothing was recorded yet")
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    sc = sc.with_duration(duration)
    factory = controller_plan_factory(controller)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scenario_file = out_dir / "scenario.yaml"
    scenario_file.write_text(yaml.safe_dump(scenario_document(sc), sort_keys=False))
    plan = factory(RunContext(sc, scenario_file, out_dir, dict(options or {})))
    run_env = ros_environment(env)

    params: dict[str, Any] = {
        "scenario": str(scenario_file),
        "duration": float(sc.duration),
        "controller": controller,
        "transport": "ros",
        "summary_path": str(out_dir / SUMMARY_NAME),
        "video_path": str(out_dir / VIDEO_NAME) if video else "",
        "autostart": False,
        "exit_when_done": True,
        "hold_without_controller": plan.hold_without_controller,
        # Lockstep waits for the controller: a generous timeout keeps a loaded machine's
        # hiccup from turning into a held command (a crashed node is detected separately).
        "command_timeout": LOCKSTEP_COMMAND_TIMEOUT,
        **dict(plan.bridge_params),
        **dict(bridge_params or {}),
    }
    params_file = out_dir / "sim_bridge_params.yaml"
    params_file.write_text(
        yaml.safe_dump({BRIDGE_NODE_NAME: {"ros__parameters": params}}, sort_keys=False)
    )
    summary_path = out_dir / SUMMARY_NAME
    if summary_path.exists():
        summary_path.unlink()

    # Everything ROS in this process happens after the environment is chosen.
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = run_env["ROS_AUTOMATIC_DISCOVERY_RANGE"]
    os.environ["ROS_DOMAIN_ID"] = run_env["ROS_DOMAIN_ID"]
    os.environ["AMENT_PREFIX_PATH"] = run_env["AMENT_PREFIX_PATH"]
    LOG.info("ros run of %s in domain %s -> %s", sc.name, run_env["ROS_DOMAIN_ID"], out_dir)

    processes: list[_Process] = []
    recorded: dict[str, int] = {}
    lost: int | None = 0  # None: unknown (interrupted run)
    interrupted = False
    session = _RecorderSession(
        out_dir / MCAP_NAME, int(run_env["ROS_DOMAIN_ID"]), sc.name, controller
    )
    session.watch_ready_flags(plan.ready_topics)
    try:
        if stop.is_set():
            raise RunInterruptedError("interrupted")
        for spec in plan.nodes:
            name = spec.name or spec.executable
            processes.append(
                _Process(
                    [_executable(spec.executable), *spec.args], run_env, out_dir / f"{name}.log"
                )
            )
        bridge = _Process(
            [
                _executable("sim_bridge_node"),
                "--ros-args",
                "--params-file",
                str(config_path("sim_bridge.yaml")),
                "--params-file",
                str(params_file),
            ],
            run_env,
            out_dir / "sim_bridge_node.log",
        )
        processes.append(bridge)
        expected = (*BRIDGE_TOPICS, *plan.record_topics)
        listens = plan.subscribes if plan.nodes else ()
        needs_controller = bool(plan.nodes) and not params["hold_without_controller"]
        ready = _wait_until(
            lambda: (
                session.ready(expected, listens, needs_controller) and session.start_service_ready()
            ),
            STARTUP_TIMEOUT,
            processes,
            stop,
        )
        if not ready:
            raise ReactiveSteppingError(
                f"ROS run not ready after {STARTUP_TIMEOUT:.0f} s: recording "
                f"{session.recorder.subscribed_topics}, expected {list(expected)}; "
                f"lockstep ready flags {session.ready_flags}"
            )
        if plan.nodes and stop.wait(CONTROLLER_SETTLE):  # the bridge's matching may trail ours
            raise RunInterruptedError("interrupted")
        session.start(stop)
        budget = sc.duration / MIN_REAL_TIME_FACTOR + (VIDEO_BUDGET if video else 0.0)
        if not _wait_until(lambda: session.done is not None, budget, processes, stop):
            raise ReactiveSteppingError(
                f"the bridge did not finish {sc.duration} s within {budget:.0f} s"
            )
        assert session.done is not None
        published = {
            k[len("published.") :]: int(v)
            for k, v in session.done.items()
            if k.startswith("published.")
        }
        if not _wait_until(lambda: session.has_all(published), DRAIN_TIMEOUT, (), stop):
            LOG.warning(
                "recorder missed messages: published %s, recorded %s",
                published,
                session.recorder.counts(),
            )
        recorded = session.recorder.counts()
        lost = sum(max(0, n - recorded.get(topic, 0)) for topic, n in published.items())
        _wait_until(lambda: not bridge.alive(), budget, (), stop)
        if bridge.proc.returncode != 0:
            raise ReactiveSteppingError(
                f"sim_bridge_node exited with {bridge.proc.returncode}:\n{bridge.tail()}"
            )
    except RunInterruptedError:
        interrupted = True
        LOG.warning("interrupted: stopping the nodes, finalizing %s", out_dir / MCAP_NAME)
    finally:
        for p in reversed(processes):
            p.interrupt()  # all at once: the waits below overlap
        for p in reversed(processes):
            p.stop()  # the bridge writes the summary of what it simulated
        if interrupted or stop.is_set():
            interrupted = True
            recorded, lost = session.recorder.counts(), None
        session.close()
    if not summary_path.exists():
        if interrupted:
            raise RunInterruptedError(
                f"interrupted before the run started: nothing was recorded yet (no {SUMMARY_NAME})"
            )
        raise ReactiveSteppingError(f"the bridge wrote no {summary_path}")
    summary: dict[str, Any] = json.loads(summary_path.read_text())
    # What the recording holds: every tick message the bridge published, or the count lost.
    summary["recording"] = {"mcap": MCAP_NAME, "messages": sum(recorded.values()), "lost": lost}
    summary.update(
        _evaluation(plan, out_dir / MCAP_NAME, summary, sc.sim_config().control_period)
    )
    if interrupted:
        summary["interrupted"] = True
    summary_path.write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    return summary


def _evaluation(
    plan: ControllerPlan, mcap: Path, summary: Mapping[str, Any], control_period: float
) -> dict[str, Any]:
    """The evaluation keys from the recording (same function as the in-process runner)."""
    settings = plan.evaluation if plan.evaluation is not None else NO_STEPPER
    log = EvaluationLog()
    if plan.evaluation is not None and mcap.exists():
        log = evaluation_log_from_mcap(mcap, control_period)
    return evaluate(
        log, settings, impact_time=impact_time_of(summary), fall_time=summary.get("fall_time")
    )


class _RecorderSession:
    """The runner's in-process rclpy context: recorder, /sim/events listener, /sim/start client."""

    def __init__(self, mcap_path: Path, domain_id: int, scenario: str, controller: str) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from std_srvs.srv import Trigger

        from reactive_stepping.recording.mcap_io import Ros2McapWriter
        from reactive_stepping.ros.recorder_node import Recorder

        self._rclpy = rclpy
        self.context = Context()
        # No rclpy signal handlers: Ctrl-C must reach run_ros as KeyboardInterrupt.
        rclpy.init(
            context=self.context,
            domain_id=domain_id,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        self.node = Node(
            "run_recorder",
            context=self.context,
            parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)],
        )
        writer = Ros2McapWriter(
            mcap_path,
            custom_data={"scenario": scenario, "controller": controller, "transport": "ros"},
        )
        self.recorder = Recorder(self.node, writer)
        self.done: dict[str, str] | None = None
        self.events: list[tuple[str, dict[str, str]]] = []
        latched = QoSProfile(
            depth=100,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.node.create_subscription(DiagnosticArray, "/sim/events", self._on_events, latched)
        self._latched = latched
        self.ready_flags: dict[str, bool] = {}
        self._start_client = self.node.create_client(Trigger, "/sim/start")
        self._trigger = Trigger
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name="run_recorder", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while self.context.ok():
                self._executor.spin_once(timeout_sec=0.05)
        except Exception as exc:
            if self.context.ok():
                LOG.error("recorder thread stopped: %s", exc)

    def _on_events(self, msg: Any) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self.events.append((status.message, values))
            if status.message == DONE_EVENT:
                self.done = values

    def watch_ready_flags(self, topics: Sequence[str]) -> None:
        """Subscribe the latched std_msgs/Bool ``topics`` (the nodes' ~/lockstep_ready)."""
        from std_msgs.msg import Bool

        for topic in topics:
            self.ready_flags[topic] = False

            def on_flag(msg: Any, topic: str = topic) -> None:
                self.ready_flags[topic] = bool(msg.data)

            self.node.create_subscription(Bool, topic, on_flag, self._latched)

    def ready(self, topics: Sequence[str], listens: Sequence[str], needs_controller: bool) -> bool:
        """Every expected topic recorded with a matched publisher, the controller connected.

        ``listens``: topics the controller nodes subscribe (one subscriber more
        than the recorder); ``needs_controller``: a /joint_commands publisher.
        """
        if any(self.recorder.matched_publishers(t) == 0 for t in topics):
            return False
        if any(self.node.count_subscribers(t) < 2 for t in listens):
            return False
        if not all(self.ready_flags.values()):
            return False
        return not needs_controller or self.node.count_publishers("/joint_commands") > 0

    def start_service_ready(self) -> bool:
        return bool(self._start_client.service_is_ready())

    def start(self, stop: threading.Event | None = None) -> None:
        """Call /sim/start and wait for the answer (RunInterruptedError once ``stop`` is set)."""
        future = self._start_client.call_async(self._trigger.Request())
        if not _wait_until(future.done, STARTUP_TIMEOUT, (), stop):
            raise ReactiveSteppingError("/sim/start did not answer")
        result = future.result()
        if result is None or not result.success:
            raise ReactiveSteppingError(f"/sim/start refused: {getattr(result, 'message', None)}")

    def has_all(self, published: Mapping[str, int]) -> bool:
        counts = self.recorder.counts()
        return all(counts.get(topic, 0) >= n for topic, n in published.items())

    def close(self) -> None:
        """Finalize the MCAP file and leave the ROS graph."""
        self.recorder.close()
        self._rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)
        self._executor.shutdown()
        self.node.destroy_node()
