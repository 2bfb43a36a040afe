"""The footstep QP (paper eqs. 25-36): the problem, its constraint rows and its solver state."""
