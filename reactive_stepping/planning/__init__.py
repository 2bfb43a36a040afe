"""Analytic COG/ZMP planning: LIPM sections, gait schedule and pass points, the horizon plan,
compensation (dead zone) and swing trajectories (paper eqs. 1-29, 37-42).
"""
