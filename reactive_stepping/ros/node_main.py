"""The rclpy layer shared by the package's node processes (``*_node`` console scripts).

What every node's ``main()`` does the same way lives here:

* :func:`ros_args_files_and_overrides`: the ``--params-file`` files and
  ``-p name:=value`` overrides of a command line, read before rclpy starts so
  that the configuration is validated first;
* :func:`gather_node_params`: a node's section of those files, then the
  overrides, as one dotted-key mapping (ROS's own ``use_sim_time`` left to rcl);
* :func:`parameter_overrides`: validated, typed values handed to rcl;
* :class:`RosLogHandler`: the core's :mod:`logging` records on the node's logger;
* :func:`spin_until_shutdown`: the bounded ``spin_once`` loop — with a paused
  sim clock nothing else wakes the executor, and a SIGINT must still stop it;
* :func:`run_node`: ``rclpy.init`` without rclpy's signal handlers, the node,
  the loop, then ``destroy_node`` / ``try_shutdown``; SIGINT and SIGTERM only
  set an event (:func:`stop_on_signals`, installed before the node is built),
  so a signal never raises inside a callback (no ``Exception in 'timers'
  callback``, no stack) and the tick in hand finishes; exit status 0, or
  :data:`EXIT_CONFIG_ERROR` with a message naming the key when the
  configuration is refused;
* :func:`stop_on_signals`: SIGINT/SIGTERM set an event (every node, the
  recorder, which finalizes its file);
* :class:`LockstepReady`: ``~/lockstep_ready`` (std_msgs/Bool, latched), true
  once every input a lockstep node waits on has a matched publisher, so that a
  runner starts the clock only when the nodes see each other;
* :class:`DeferredTick`: a lockstep node's tick held back until the input it
  waits on arrives, at most a given wall time.
"""

from __future__ import annotations

import logging
import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from types import FrameType
from typing import Any, Generic, TypeVar

import rclpy
import yaml
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Bool

from reactive_stepping.errors import ConfigError
from reactive_stepping.params import load_node_params
from reactive_stepping.ros.messages import LATCHED_QOS

EXIT_CONFIG_ERROR = 2  # process exit status when the configuration is refused
SPIN_TIMEOUT = 0.1  # [s] longest executor wait, so that SIGINT is handled promptly
IGNORED_KEYS = ("use_sim_time",)  # ROS's own parameters that may sit in a node's file
LOCKSTEP_READY_TOPIC = "~/lockstep_ready"  # e.g. /planner_node/lockstep_ready
LOCKSTEP_READY_POLL = 0.02  # [s] wall: how often the matches are checked until ready
DEFERRED_POLL = 0.01  # [s] wall: how often a deferred tick checks its deadline

EXECUTORS = ("events", "single_threaded")  # values of the nodes' `executor` parameter
EXECUTOR_DESCRIPTION = (
    "rclpy executor: the C++ events executor (about half the CPU per callback) or the "
    "classic single-threaded one"
)

C = TypeVar("C")
N = TypeVar("N", bound=Node)
T = TypeVar("T")


def ros_args_files_and_overrides(
    argv: Sequence[str], node_name: str
) -> tuple[list[Path], dict[str, Any]]:
    """``--params-file`` paths and ``-p name:=value`` overrides of a command line.

    Only what follows ``--ros-args`` (up to ``--``) is read, as rcl does; a
    ``node_name:`` prefix of a ``-p`` name is dropped; values are parsed as
    YAML, like rcl parses them.

    Raises:
        ConfigError: ``-p`` without ``:=``, or a malformed value (names the key).
    """
    files: list[Path] = []
    overrides: dict[str, Any] = {}
    in_ros_args = False
    it: Iterator[str] = iter(argv)
    for token in it:
        if token == "--ros-args":
            in_ros_args = True
        elif token == "--":
            in_ros_args = False
        elif in_ros_args and token == "--params-file":
            files.append(Path(next(it, "")))
        elif in_ros_args and token in ("-p", "--param"):
            assignment = next(it, "")
            name, sep, raw = assignment.partition(":=")
            if not sep:
                raise ConfigError(assignment, None, "expected -p name:=value")
            if name.startswith(node_name + ":"):
                name = name.split(":", 1)[1]
            try:
                overrides[name] = yaml.safe_load(raw)
            except yaml.YAMLError as exc:
                raise ConfigError(name, raw, f"malformed value: {exc}") from exc
    return files, overrides


def gather_node_params(
    paths: Sequence[Path],
    node_name: str,
    overrides: Mapping[str, Any] | None = None,
    *,
    ignore: Sequence[str] = IGNORED_KEYS,
) -> dict[str, Any]:
    """``node_name``'s parameters of the files in order, then ``overrides`` (dotted keys).

    Keys in ``ignore`` (ROS's own) are dropped; nothing is validated yet
    (:func:`reactive_stepping.params.config_from_mapping` does that).

    Raises:
        ConfigError: a missing file, malformed YAML, or no section for the node.
    """
    raw: dict[str, Any] = {}
    for path in paths:
        if not Path(path).is_file():
            raise ConfigError(str(path), None, "parameter file not found")
        raw.update(load_node_params(path, node_name))
    raw.update(overrides or {})
    for key in ignore:
        raw.pop(key, None)
    return raw


def ros_value(value: Any) -> Any:
    """A config value as rcl takes it (tuples of floats become lists)."""
    return list(value) if isinstance(value, tuple) else value


def parameter_overrides(typed: Mapping[str, Any] | None) -> list[Parameter]:
    """rclpy parameter overrides of validated, typed values.

    They replace rcl's raw copies of the files' values, so that e.g. ``q1: 1``
    in YAML is accepted for a double parameter.
    """
    return [Parameter(k, value=ros_value(v)) for k, v in (typed or {}).items()]


class RosLogHandler(logging.Handler):
    """Forwards the core's :mod:`logging` records (already rate-limited there) to rclpy's logger."""

    def __init__(self, node: Node) -> None:
        super().__init__()
        self._logger = node.get_logger()

    def emit(self, record: logging.LogRecord) -> None:
        text = f"{record.name}: {record.getMessage()}"
        if record.levelno >= logging.ERROR:
            self._logger.error(text)
        elif record.levelno >= logging.WARNING:
            self._logger.warning(text)
        elif record.levelno >= logging.INFO:
            self._logger.info(text)
        else:
            self._logger.debug(text)


class LockstepReady:
    """Publishes ``~/lockstep_ready`` = true once each given subscription has a publisher.

    A lockstep node waits on some inputs at every tick (the planner on the trunk
    error, the stabilizer on its reference); a message published before its
    subscription matched is lost. A runner waits for this flag of every node
    before starting the clock. Latched (:data:`~reactive_stepping.ros.messages.LATCHED_QOS`);
    checked on a wall-clock timer, which stops once ready.
    """

    def __init__(self, node: Node, subscriptions: Sequence[Any]) -> None:
        self._subscriptions = list(subscriptions)
        self._pub = node.create_publisher(Bool, LOCKSTEP_READY_TOPIC, LATCHED_QOS)
        self.ready = False
        self._pub.publish(Bool(data=False))
        self._timer = node.create_timer(
            LOCKSTEP_READY_POLL, self._check, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def _check(self) -> None:
        if all(s.get_publisher_count() > 0 for s in self._subscriptions):
            self.ready = True
            self._pub.publish(Bool(data=True))
            self._timer.cancel()


class DeferredTick(Generic[T]):
    """One tick of a lockstep node held back until its awaited input arrives.

    :meth:`hold` keeps the tick's data; :meth:`release` runs ``run(data)`` now (the
    input came, or a newer tick supersedes it); past ``wait`` seconds of wall time
    a steady-clock timer calls ``on_timeout(data)`` and releases it.
    """

    def __init__(
        self, node: Node, run: Callable[[T], None], on_timeout: Callable[[T], None]
    ) -> None:
        self._run = run
        self._on_timeout = on_timeout
        self.held: T | None = None
        self._deadline = math.inf  # [s] monotonic
        node.create_timer(DEFERRED_POLL, self._poll, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def hold(self, data: T, wait: float) -> None:
        """Keep ``data`` until :meth:`release`, at most ``wait`` [s] of wall time."""
        self.held = data
        self._deadline = time.monotonic() + wait

    def release(self) -> None:
        """Run the held tick now (nothing when none is held)."""
        data, self.held = self.held, None
        if data is not None:
            self._run(data)

    def release_if(self, ready: Callable[[T], bool]) -> None:
        """Run the held tick now if ``ready(data)`` (the awaited input is in)."""
        if self.held is not None and ready(self.held):
            self.release()

    def _poll(self) -> None:
        if self.held is not None and time.monotonic() >= self._deadline:
            self._on_timeout(self.held)
            self.release()


def init_without_signal_handlers(argv: Sequence[str]) -> None:
    """``rclpy.init`` leaving SIGINT/SIGTERM to Python (rclpy installs none)."""
    rclpy.init(args=list(argv), signal_handler_options=SignalHandlerOptions.NO)


def stop_on_signals() -> threading.Event:
    """An event set by SIGINT or SIGTERM (for loops that must end between callbacks)."""
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop


def spin_until_shutdown(
    executor: Executor,
    stop: threading.Event | None = None,
    timeout: float = SPIN_TIMEOUT,
) -> None:
    """Serve callbacks until rclpy shuts down or ``stop`` is set.

    Bounded waits (``timeout`` [s]): with a paused sim clock nothing else would
    wake the executor, and the KeyboardInterrupt of a SIGINT (or ``stop``)
    would wait forever.
    """
    while rclpy.ok() and not (stop is not None and stop.is_set()):
        executor.spin_once(timeout_sec=timeout)


def make_executor(kind: str, context: Context | None = None) -> Executor:
    """The executor named by a node's ``executor`` parameter (one of :data:`EXECUTORS`)."""
    if kind == "events":
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def _single_threaded(node: Node) -> Executor:
    return SingleThreadedExecutor()


def run_node(
    node_name: str,
    argv: Sequence[str] | None,
    load: Callable[[list[Path], dict[str, Any]], C],
    make_node: Callable[[C], N],
    make_executor: Callable[[N], Executor] = _single_threaded,
) -> int:
    """The ``main()`` of a node: validated config, then the node until SIGINT.

    Args:
        node_name: For the log messages and the ``-p node_name:key:=v`` prefix.
        argv: The command line (``sys.argv`` when None).
        load: Validated config of the ``--params-file`` files and ``-p`` overrides;
            raises :class:`ConfigError` naming the key.
        make_node: The node of that config (may raise ConfigError too).
        make_executor: The executor that spins it.

    Returns:
        0 after SIGINT or an external shutdown; :data:`EXIT_CONFIG_ERROR` when
        the configuration is refused (logged with the key).
    """
    args = list(sys.argv if argv is None else argv)
    logger = rclpy.logging.get_logger(node_name)
    # SIGINT/SIGTERM set `stop` (installed even if SIGINT was inherited as ignored): a
    # signal never raises inside a callback, where the C++ events executor would log it
    # as FATAL with a partial stack; the tick in hand finishes publishing, then the loop
    # ends, the node is destroyed and the context shut down.
    stop = stop_on_signals()
    try:
        files, overrides = ros_args_files_and_overrides(args, node_name)
        config = load(files, overrides)
    except ConfigError as exc:
        logger.fatal(f"invalid configuration, not starting: {exc}")
        return EXIT_CONFIG_ERROR
    init_without_signal_handlers(args)
    node: N | None = None
    try:
        node = make_node(config)
        if stop.is_set():
            logger.info("signal received while starting: exiting")
            return 0
        executor = make_executor(node)
        executor.add_node(node)
        spin_until_shutdown(executor, stop)
    except ConfigError as exc:
        logger.fatal(f"invalid configuration, not starting: {exc}")
        return EXIT_CONFIG_ERROR
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # a KeyboardInterrupt only from code that raises it itself
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
