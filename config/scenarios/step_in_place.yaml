# Step in place: 20 steps, 0.7 s single / 0.1 s double support.
description: "20 steps in place with the full controller (reactive stepper + stabilizer)"
duration: 20.0     # [s] 0.7 s initial double support + 20 x 0.8 s + settle
controller: full
gait:
  n_steps: 20
  step_length: 0.0   # [m]
  stepper:
    gait:
      single_support_duration: 0.7   # [s]
      double_support_duration: 0.1   # [s]
