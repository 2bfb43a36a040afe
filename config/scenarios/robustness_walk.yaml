# The robustness grid's "walking" gait: walking forward in 0.2 m steps with
# the step timing of paper_push_front (0.7 s single / 0.1 s double support, first
# lift-off at 0.7 s) and its swing and stabilizer settings. `reactive-stepping robustness`
# moves the strike (--impact-time) and its side (--azimuth) per case.
description: "walking forward, 0.2 m steps, the paper's push (7.5 kg at 4.3 m/s, chest)"
duration: 6.0      # [s] impact at 2 s + 4 s
controller: full
push:
  mass: 7.5          # [kg]
  speed: 4.3         # [m/s]
  azimuth_deg: 0.0   # [deg] side the bob comes from (0 front, 90 left)
  height: 1.3        # [m] chest
  impact_time: 2.0   # [s]
  rod_length: 2.0    # [m]
  bob_radius: 0.08   # [m]
gait:
  n_steps: 6         # landings at 1.5, 2.3, ... 5.5 s; then standing
  step_length: 0.2   # [m] forward
  stepper:
    gait:
      single_support_duration: 0.7   # [s]
      double_support_duration: 0.1   # [s]
      initial_double_support_duration: 0.7  # [s] first lift-off at 0.7 s
    swing:
      touchdown_margin: 0.0
      apex_time_fraction: 0.8
  stabilizer:
    landed_feet: measured
