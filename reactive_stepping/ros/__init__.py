"""The ROS 2 layer: the only subpackage of reactive_stepping that imports rclpy or ROS message
packages (nodes, message conversions, ROS parameters, the shared node main, replay).
"""
