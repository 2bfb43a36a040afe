# Morisawa et al., Sec. V: a pendulum strikes the robot (HRP-2: 7.5 kg at 4.3 m/s).
# The robot steps in place (0.7 s single / 0.1 s double support from t = 0.7 s): the
# bob strikes at 2.0 s, 0.5 s into the single support of the 2nd step (left foot stance).
# `--controller posture` on the same file is the physical baseline (Fig. 7, no control).
description: "the paper's push: 7.5 kg at 4.3 m/s, from the front"
duration: 8.0      # [s] impact at 2 s + 5 s to recover + 1 s of steady stepping/standing
controller: full
push:
  mass: 7.5   # [kg]
  speed: 4.3         # [m/s]
  azimuth_deg: 0.0   # [deg] side the bob comes from (0 front, 90 left)
  height: 1.3        # [m] chest
  impact_time: 2.0   # [s]
  rod_length: 2.0    # [m]
  bob_radius: 0.08   # [m]
gait:                # stepping in place when the bob strikes
  n_steps: 6         # landings at 1.5, 2.3, ... 5.5 s; then standing
  step_length: 0.0   # [m] in place
  stepper:
    gait:
      single_support_duration: 0.7   # [s]
      double_support_duration: 0.1   # [s]
      initial_double_support_duration: 0.7  # [s] first lift-off at 0.7 s
    swing:             # same for on and off: horizontal motion over the whole swing, apex
      touchdown_margin: 0.0      # late, so a step retargeted after the push can reach its
      apex_time_fraction: 0.8    # target (with 0.1 / 0.5 it landed ~10 cm short on Talos)
  stabilizer:        # landed feet where the estimator saw them touch down (short landings)
    landed_feet: measured
# reactive: true     # default; `--reactive off` = stepping.fixed_footsteps (paper Fig. 7)
