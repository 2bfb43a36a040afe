# The robustness grid's "standing" gait: the paper's push and the swing and stabilizer
# settings of paper_push_front, on a robot standing still (no commanded steps; the
# reactive stepper still steps on demand after a push). `reactive-stepping robustness`
# moves the strike (--impact-time) and its side (--azimuth) per case.
description: "standing still, the paper's push (7.5 kg at 4.3 m/s, chest)"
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
  n_steps: 0         # stand
  step_length: 0.0   # [m]
  stepper:
    gait:
      single_support_duration: 0.7   # [s] of the on-demand steps
      double_support_duration: 0.1   # [s]
      initial_double_support_duration: 0.7  # [s]
    swing:
      touchdown_margin: 0.0
      apex_time_fraction: 0.8
  stabilizer:
    landed_feet: measured
