"""A minimal lockstep controller process: holds the first measured posture.

``python -m sim_bridge.ros.posture_node`` subscribes ``/joint_states`` and answers
every message on ``/joint_commands`` with the joint positions of the first
``/joint_states`` it received (half-sitting, right after the bridge's reset),
echoing the header stamp as the lockstep protocol of
:mod:`sim_bridge.ros.bridge_node` requires. It is the ROS twin of the in-process
``posture`` controller, and the template of a controller node in a
``run --transport ros`` run (controller ``posture_node`` of
:mod:`sim_bridge.ros.runner`).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from reactive_stepping.ros.node_main import (
    init_without_signal_handlers,
    spin_until_shutdown,
    stop_on_signals,
)

NODE_NAME = "posture_node"
QUEUE_DEPTH = 100
SPIN_TIMEOUT = 0.05  # [s]


class PostureNode(Node):
    """Answers each /joint_states with the held posture, stamp echoed."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=QUEUE_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE,
        )
        self._held: JointState | None = None
        self.answered = 0
        self._pub = self.create_publisher(JointState, "/joint_commands", qos)
        self.create_subscription(JointState, "/joint_states", self._on_state, qos)

    def _on_state(self, msg: JointState) -> None:
        if self._held is None:
            self._held = JointState(name=list(msg.name), position=list(msg.position))
            stamp = msg.header.stamp
            self.get_logger().info(f"holding the posture of t = {stamp.sec}.{stamp.nanosec:09d} s")
        cmd = JointState(name=self._held.name, position=self._held.position)
        cmd.header.stamp = msg.header.stamp  # answers tick k (lockstep protocol)
        self._pub.publish(cmd)
        self.answered += 1


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point (``python -m sim_bridge.ros.posture_node``)."""
    init_without_signal_handlers(list(sys.argv if argv is None else argv))
    node = PostureNode()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop = stop_on_signals()
    try:
        spin_until_shutdown(executor, stop, timeout=SPIN_TIMEOUT)
    finally:
        node.get_logger().info(f"answered {node.answered} ticks")
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
