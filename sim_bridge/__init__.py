"""sim_bridge: the MuJoCo Talos robot, its sensors and the disturbance pendulum.

:mod:`sim_bridge.robot.sim` is a plain Python class (no rclpy); ``bridge_node`` is
the thin rclpy node that plays the robot's hardware driver.
"""
