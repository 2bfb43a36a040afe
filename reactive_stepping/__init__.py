"""reactive_stepping: reactive stepping to prevent falling for humanoids.

Implements Morisawa et al., "Reactive Stepping to Prevent Falling for
Humanoids" (analytical COG/ZMP planning, footstep QP, 4-1-4 swing
trajectories), with the corrections of ``docs/equations.md``.

The core modules import only numpy, scipy, proxsuite and pinocchio; the
``*_node`` modules and :mod:`reactive_stepping.ros.parameters` are the thin rclpy
layer.
"""

__version__ = "0.1.0"
