"""The simulated Talos: MuJoCo model, simulation, pendulum, observation, scenario config and
video; no rclpy.
"""
