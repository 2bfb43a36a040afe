# Walk 2 m forward in 0.2 m steps; the last step closes the feet.
description: "walk 2 m forward, 0.2 m steps, full controller"
duration: 14.0     # [s] 11 steps x 0.8 s + initial double support + settle
controller: full
gait:
  distance: 2.0      # [m]
  step_length: 0.2   # [m]
  stepper:
    gait:
      single_support_duration: 0.7   # [s]
      double_support_duration: 0.1   # [s]
