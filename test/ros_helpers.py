"""The test process's side of a ROS graph: a node in an rclpy context of its own.

Used by the topic-level tests (planner_node, stabilizer_node, sim_bridge_node,
the replay player, the MCAP recorder): they wait for matched publishers and
subscribers and for messages by spinning this node, never by fixed sleeps.
The domain is the test's (``ROS_DOMAIN_ID`` set by the ``ros_env`` fixture, or
``domain_id``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node

SPIN_SLICE = 0.01  # [s] longest single executor wait while waiting for something


class RosProbe:
    """A node of the test process with its own context and executor.

    Args:
        name: Node name.
        executor_class: Executor type (e.g. rclpy's EventsExecutor for high rates).
        domain_id: DDS domain; the environment's ``ROS_DOMAIN_ID`` when None.
        spin_slice: Longest single executor wait [s].
    """

    def __init__(
        self,
        name: str,
        *,
        executor_class: Callable[..., Executor] = SingleThreadedExecutor,
        domain_id: int | None = None,
        spin_slice: float = SPIN_SLICE,
    ) -> None:
        self.context = Context()
        if domain_id is None:
            rclpy.init(context=self.context)
        else:
            rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node(name, context=self.context)
        self.executor = executor_class(context=self.context)
        self.executor.add_node(self.node)
        self.spin_slice = spin_slice

    def wait_for(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``predicate()`` holds or ``timeout`` [s] passed; its last value."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=self.spin_slice)
        return bool(predicate())

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        """Spin until ``predicate()`` holds; AssertionError naming ``what`` past ``timeout``."""
        if not self.wait_for(predicate, timeout):
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")

    def spin_for(self, duration: float) -> None:
        """Serve callbacks for ``duration`` [s] of wall time."""
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=min(self.spin_slice, duration))

    def wait_matched(
        self,
        timeout: float,
        *,
        publishers: Iterable[Any] = (),
        subscriptions: Iterable[Any] = (),
        process: Any = None,
        what: str = "matched publishers and subscribers",
    ) -> None:
        """Until each publisher has a subscriber and each subscription a publisher.

        ``process`` (a ``conftest.NodeProcess``): fail at once, with its log, if it exits.
        """
        pubs, subs = list(publishers), list(subscriptions)

        def matched() -> bool:
            ok = all(p.get_subscription_count() >= 1 for p in pubs) and all(
                s.get_publisher_count() >= 1 for s in subs
            )
            if not ok and process is not None and process.proc.poll() is not None:
                raise AssertionError(f"{process.proc.args[0]} exited:\n{process.log()}")
            return ok

        if not self.wait_for(matched, timeout):
            log = f"; log:\n{process.log()}" if process is not None else ""
            raise AssertionError(f"timed out after {timeout} s waiting for {what}{log}")

    def close(self) -> None:
        """Executor, node, then the context."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
