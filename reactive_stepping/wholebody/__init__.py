"""Whole-body control: robot model (pinocchio), state estimator, whole-body IK and the
stabilizer.
"""
