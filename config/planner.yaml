# Parameters of planner_node. The `gait:` section is reactive_stepping.planning.gait.GaitConfig
# (the nominal walk of the analytic planner, Talos-like); other components add their
# own sections next to it. `reactive-stepping plan` reads `gait:` (and an optional
# `planner:` section with reactive_stepping.planning.planner.PlannerConfig's other fields,
# e.g. p4_method) and ignores the sections of other components.
planner_node:
  ros__parameters:
    # planner_node's own parameters (reactive_stepping.ros.planner_node)
    control_rate: 200.0          # [Hz] re-planning and /reference rate
    trunk_error_timeout: 0.05    # [s] trunk errors older than this (by stamp) are dropped
    diagnostics_period: 1.0      # [s] period of /diagnostics
    markers_period: 0.05         # [s] period of /planner/markers (0: every tick)
    executor: events             # events | single_threaded
    trigger: timer               # timer | clock (lockstep simulation: one tick per /clock)
    feedback_wait: 0.5           # [s] wall, trigger clock: longest wait for the previous tick's trunk error
    log_throttle: 1.0            # [s] minimum interval between repeated warnings
    trunk_error_max_position: 1.0  # [m] plausibility limit: beyond it a trunk error is dropped
    trunk_error_max_velocity: 5.0  # [m/s] plausibility limit: beyond it a trunk error is dropped
    collect_between_ticks: true  # Python's garbage collection after each published tick, not inside it
    initial:                     # initial stance (Talos half-sitting soles)
      com_xy: [0.0, 0.0]                      # [m]
      left_foot_position: [0.0, 0.085, 0.0]   # [m]
      left_foot_yaw: 0.0                      # [rad]
      right_foot_position: [0.0, -0.085, 0.0] # [m]
      right_foot_yaw: 0.0                     # [rad]
    walk:                        # a walk started at the first tick (n_steps 0: stand)
      n_steps: 0
      step_length: 0.2           # [m]
      first_side: default        # default | left | right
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
    swing:
      apex_height: 0.05    # [m] foot clearance: apex z above the higher of lift-off and landing heights
      apex_time_fraction: 0.5    # fraction of the swing at which the foot reaches its apex (z up, then down)
      accel_fraction: 0.25    # acceleration period [T1,T2] as a fraction of each 4-1-4 profile
      decel_fraction: 0.25    # deceleration period [T3,T4] as a fraction of each 4-1-4 profile
      liftoff_margin: 0.05    # fraction of the swing at its start with vertical motion only (x, y, yaw held)
      touchdown_margin: 0.1    # fraction of the swing at its end with vertical motion only (x, y, yaw landed)
      v_max: 2.0    # [m/s] swing-foot cruise speed limit per horizontal axis (eq. 42 feasibility)
      yaw_rate_max: 4.0    # [rad/s] swing-foot cruise yaw-rate limit (eq. 42 applied to yaw)
      min_modification_time: 0.03    # [s] below this remaining time of an axis' motion its landing target is frozen
      retarget_tolerance: 1.0e-6    # [m] target changes up to this size (m; rad for yaw) keep the current profile
    footstep:
      q1: 1.0                               # [1/m^2] Q1: weight on moving a footstep away from its reference (eq. 31)
      q2: 20.0                              # [1/m^2] Q2: weight on the ZMP fluctuation amplitude of each section (eq. 31)
      reach_forward: 0.4                    # [m] largest forward step, in the previous foothold's frame
      reach_backward: 0.3                   # [m] largest backward step, in the previous foothold's frame
      reach_outward: 0.3                    # [m] largest lateral distance added to the nominal foot separation
      reach_inward: 0.1                     # [m] largest lateral distance removed from the nominal foot separation
      min_foot_separation: 0.14             # [m] no leg crossing: smallest lateral distance between the feet (stance frame)
      max_fluctuation_x: 0.085              # [m] admissible ZMP fluctuation amplitude in x, single-support sections
      max_fluctuation_y: 0.05               # [m] admissible ZMP fluctuation amplitude in y, single-support sections
      max_fluctuation_double_x: 0.1         # [m] admissible ZMP fluctuation amplitude in x, double-support sections
      max_fluctuation_double_y: 0.1         # [m] admissible ZMP fluctuation amplitude in y, double-support sections
      eps_abs: 1.0e-9                       # proxsuite absolute tolerance
      max_iter: 100                         # proxsuite iteration limit of the analysis solver
      elastic_max_iter: 25                  # proxsuite outer iterations of the per-tick QP (then: failed)
      warm_start_new_horizon: true          # a new phase's QP starts from the last solution mapped by keys
      soft_bound_weight: 1.0e+5             # [1/m^2] analysis solver (solve_footstep_qp): infeasible QP solved again with soft ZMP bounds, this weight on the squared violation (0: off)
      slack_weight: 1.0e+3                  # [1/m] per-tick elastic QP: linear weight on the slack widening a section's ZMP bounds
      elastic_eps_abs: 1.0e-7               # proxsuite absolute tolerance of the per-tick elastic footstep QP
      screened_rows: 48                     # elastic rows a solve carries (nearest their bounds; violated ones brought in); 0: all
      q3: 20.0                              # [1/m^2] weight on shifting a single-support ZMP pass point inside its sole
      shift_pass_point: true                # let the single-support ZMP pass points (v_i, v_f of eqs. 25-26) move inside their sole
      footstep_cost: relative               # Q1 on each foothold's deviation (absolute) or on each step's displacement deviation from the previous foothold (relative)
      terminal: capture_point               # terminal condition of a moved plan before the end of the walk: COG at rest over the last pass point, or only its capture point there
    compensation:
      position_threshold: 0.03              # [m] dead zone of the trunk position error before it moves the plan (eq. 38)
      velocity_threshold: 0.15              # [m/s] dead zone of the trunk velocity error before it moves the plan (eq. 38)
      enabled: true                         # reflect trunk errors into the plan at all
    stepping:
      fixed_footsteps: false                # keep foot placements, use only eq. (24) fluctuation (paper Fig. 7)
      on_demand: true                       # while standing, a compensation beyond the dead zone starts stepping
      quiet_steps: 2                        # landings without compensation before returning to standing
      min_section_duration: 0.001           # [s] a remainder of the current phase shorter than this merges into the next
      foot_length: 0.21                     # [m] sole length (ZMP support region)
      foot_width: 0.13                      # [m] sole width (ZMP support region)
      zmp_margin: 0.005                     # [m] the planned single-support ZMP is kept this far inside the sole edges
      on_demand_double_support: 0.1         # [s] double support before the first on-demand step
    timing:                                 # online step timing (reactive arm only)
      enabled: true                         # choose the current swing's landing time online after a push (reactive arm only; fixed_footsteps keeps the paper's timing)
      while_recovering: true                # also decide on the ticks without compensation after a push, until stepping.quiet_steps quiet landings (the re-planned state still carries the push; on-demand first swings)
      min_single_support: 0.25              # [s] shortest single support the timing decision may choose (T6)
      max_single_support: 0.7               # [s] longest single support the timing decision may choose, at least the nominal (T6; the stepper only lands earlier than planned)
      swing_acc_max: 100.0                  # [m/s^2] swing-foot acceleration limit per horizontal axis: the cruise speed of a shorter swing is also bounded by swing_acc_max * (T2 - T1) / 1.5 (T5)
      weight_step: 1.0                      # [1/m^2] w_step: weight on the footstep's deviation from its nominal (T4)
      weight_dcm: 1000.0                    # [1/m^2] w_dcm: weight on the DCM offset at landing's deviation from the nominal gait's (T4); w_dcm / w_step > e^(2 omega T_nom) - 1 makes the recovery contract (T9)
      weight_time: 0.1                      # w_time: weight on (tau / tau_nom - 1)^2, tau = e^(omega T) (T4)
      time_resolution: 0.005                # [s] candidate landing times are this far apart (the control period)
      weight_zmp: 1.0                       # [1/m^2] w_zmp: weight on holding the ZMP away from the stance point until landing (T4)
      next_supports: true                   # also choose the following single supports online (T10): the longest up to the nominal from which the next step catches the DCM predicted at the current landing
      reach_fraction: 0.3                   # part of the reach box around the nominal step the next step may use when the following single supports are chosen (T10)
      min_double_support: 0.05              # [s] double supports before the single supports the online decision shortens (T11; 0: unchanged)
      retime_tolerance: 0.01                # [s] a chosen landing earlier than the planned one by less than this keeps the current swing
      capture_margin: 0.08                  # [m] (T15) DCM beyond the stance foot's centre and the planned landing's box-LIPM capture region holding it by less than this: land at the candidate time with the largest margin (0: off; only with next_supports)
