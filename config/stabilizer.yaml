# Parameters of stabilizer_node (reactive_stepping.wholebody.stabilizer.StabilizerConfig).
# Method and equations: reactive_stepping/wholebody/stabilizer.py (DCM feedback, Englsberger 2015;
# COM admittance, Caron 2019; foot damping, Kajita 2010; whole-body IK).
# The in-process `full` controller reads the same section.
stabilizer_node:
  ros__parameters:
    control_period: 0.005  # period of update() calls [s]
    reference_timeout: 0.1  # reference older than this is stale: hold the last command [s]
    dcm_gain: 3.0  # k_xi of the DCM feedback p_d = p_ref + (1 + k_xi/omega) dxi [1/s] (2.0: the lateral sway lagged 4-5 cm after a push)
    zmp_margin: 0.02  # support polygon shrink for the commanded ZMP [m]
    com_admittance: 0.0  # A_c: COM acceleration per metre of ZMP error (0: off; in the MuJoCo runs any A_c > 0 raised the COM tracking error) [1/s^2]
    com_offset_time_constant: 0.5  # T_c: return time of the COM offset [s]
    com_offset_max: 0.04  # largest horizontal COM offset [m]
    foot_damping_gain: 0.001  # A_f: sole rotation rate per N m of ankle torque error [rad/(N*m*s)]
    foot_damping_time_constant: 0.3  # T_f: return time of the sole rotation [s]
    foot_rotation_max: 0.1  # largest sole roll/pitch correction [rad]
    force_difference_gain: 1.0e-4  # A_z: feet height-difference rate per N of vertical-force-difference error (Kajita 2010; 0: off; without it the walk's lateral sway grew step by step to the 3 cm dead zone) [m/(N*s)]
    force_difference_time_constant: 0.1  # T_z: return time of the height difference [s]
    force_difference_max: 0.02  # largest height difference of the feet [m]
    torso_gain: 0.3  # k_t: trunk attitude correction per rad of measured tilt
    torso_correction_max: 0.15  # largest trunk attitude correction [rad]
    landed_feet: reference  # where a landed foot is for the ZMP clamp, foot damping and IK: reference | measured (estimated sole xy latched at touchdown)
    trunk_error_cutoff: 0.0  # low-pass cutoff of the trunk error sent to the planner (0: unfiltered) [Hz]
    liftoff_hold_max: 0.03  # a foot the reference lifts stays on the ground, for at most this long, while the other foot carries less than liftoff_load_fraction of the weight (a late landing; 0: off) [s]
    liftoff_load_fraction: 0.25  # part of the robot's weight the other foot must carry before a lift-off
    liftoff_release_time: 0.02  # a held foot joins its swing reference over this time (no IK target jump) [s]
    estimator:
      contact_force_on: 80.0  # vertical force above which a foot becomes a contact [N]
      contact_force_off: 40.0  # vertical force below which a contact is released [N]
      com_velocity_cutoff: 20.0  # cutoff of the COM velocity low-pass filter [Hz]
      imu_frame: base_link  # frame whose attitude the IMU reports
      wrench_frame: sole  # frame of the foot F/T wrenches (sole or ankle link)
      zmp_min_force: 20.0  # total vertical force below which the ZMP is undefined [N]
      rolling_contact: true  # a tilting contact foot rolls about its centre of pressure (odometry)
      odometry_min_load_fraction: 0.2  # a contact carrying less than this part of the total normal force is not an odometry anchor (it may slip)
      odometry_gate: 0.5  # an odometry COM velocity this far from the force-based prediction is not used (0: off) [m/s]
      odometry_gate_time: 0.02  # after this long of gated odometry it is used again [s]
      odometry_settle_time: 0.03  # after a touchdown the foot is not an odometry anchor for this long; the COM follows the measured ground forces meanwhile [s]
    ik:
      com_weight: 100.0  # weight of the COM task [1/m^2]
      foot_position_weight: 1000.0  # weight of each sole's position task [1/m^2]
      foot_orientation_weight: 100.0  # weight of each sole's orientation task [1/rad^2]
      torso_weight: 10.0  # weight of the torso attitude task [1/rad^2]
      posture_weight: 0.01  # weight of the half-sitting regularizer [1/rad^2]
      damping: 1.0e-06  # Levenberg-Marquardt damping lambda on dv
      iterations: 1  # IK iterations per control tick (warm start: the previous tick's solution)
      joint_step_max: 0.1  # largest joint change of one iteration [rad]
      limit_margin: 0.001  # distance kept from the joint limits [rad]
