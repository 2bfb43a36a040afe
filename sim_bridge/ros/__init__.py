"""The ROS side of the simulated robot: the bridge node, the posture node and the ROS runner."""
