"""MCAP recording (rosbag2 profile, CDR through mcap / mcap-ros2-support) and the report; no
rclpy.
"""
