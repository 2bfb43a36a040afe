# Parameters of planner_node. The `gait:` section is reactive_stepping.gait.GaitConfig
# (the nominal walk of the analytic planner, Talos-like); other components add their
# own sections next to it. `reactive-stepping plan` reads `gait:` (and an optional
# `planner:` section with reactive_stepping.planner.PlannerConfig's other fields,
# e.g. p4_method) and ignores the sections of other components.
planner_node:
  ros__parameters:
    gait:
      single_support_duration: 0.7          # [s]
      double_support_duration: 0.1          # [s]
      initial_double_support_duration: 0.7  # [s] COG shifts over the first stance foot
      final_double_support_duration: 0.1    # [s] after the last landing
      settle_duration: 1.0                  # [s] ZMP held at the final point, COG to rest
      step_length: 0.2                      # [m]
      step_width: 0.17                      # [m] Talos hips are 0.17 m apart
      com_height: 0.87                      # [m] Talos-like COG height (eq. 3)
      n_steps_ahead: 3                      # N; m = 2N+1 sections
      zmp_offset_initial: [-0.02, 0.0, 0.0] # [m] v_i in the sole frame (eq. 25)
      zmp_offset_final: [0.02, 0.0, 0.0]    # [m] v_f in the sole frame (eq. 26)
      first_swing: left
      gravity: 9.81                         # [m/s^2]
