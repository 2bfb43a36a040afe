# Parameters of sim_bridge_node (MuJoCo Talos). The `sim.` section is
# sim_bridge.robot.config.SimConfig (loaded by sim_bridge.robot.config.load_sim_config);
# the bridge node's own parameters sit next to it.
sim_bridge_node:
  ros__parameters:
    mode: lockstep                 # lockstep | realtime
    command_timeout: 0.5           # [s] lockstep: wall time waited per tick; realtime: command age
    hold_without_controller: true  # lockstep: no wait while nobody publishes /joint_commands
    real_time_factor: 1.0          # realtime mode: simulated seconds per wall second
    duration: 0.0                  # [s] simulated; 0: the scenario's, or run forever
    scenario: ""                   # scenario name or YAML file
    autostart: true                # false: wait for /sim/start
    exit_when_done: true
    diagnostics_period: 1.0        # [s] simulated
    warn_throttle: 1.0             # [s] wall, per kind of warning
    executor: events               # events (C++ events executor) | single_threaded
    qos_depth: 1000                # history of the sensor publishers
    joint_speed_limit: 25.0        # [rad/s] driver limit: a command moves a joint at most this fast
    joint_limit_tolerance: 0.05    # [rad] driver limit: a command beyond a joint limit by more is refused
    lockstep_reference_topic: ""   # lockstep: between /clock and the sensors, wait for a PointStamped stamped t_k here (e.g. /reference/com; empty: no)
    lockstep_feedback_topic: ""    # lockstep: with the command of t_k, also wait for an Odometry stamped t_k here (e.g. /trunk_error; empty: no)
    controller: posture            # controller name written to the summary
    transport: ros                 # transport name written to the summary
    summary_path: ""               # summary.json written at the end (empty: none)
    video_path: ""                 # run.mp4 rendered from the recorded frames after the run (empty: none)
    sim:
      timestep: 0.001            # [s] physics step
      control_period: 0.005      # [s] one step() = 5 physics steps (HRP-2's 200 Hz)
      integrator: implicitfast
      armature: 0.1              # [kg*m^2] rotor inertia on every actuated joint
      joint_damping: 0.0         # [N*m*s/rad]
      effort_limits: false       # clamp servo torques to the URDF effort limits
      sole_friction: 1.0
      contact_threshold: 1.0     # [N] sole contact flag
      record_frames: true        # keep qpos frames for --video
      gains:                     # position servos: tau = kp (q_des - q) - kv dq
        legs: {kp: 30000.0, kv: 300.0}      # [N*m/rad], [N*m*s/rad]
        torso: {kp: 3000.0, kv: 30.0}
        arms: {kp: 3000.0, kv: 30.0}
        head: {kp: 3000.0, kv: 30.0}
        grippers: {kp: 3000.0, kv: 30.0}
      fall:
        tilt_deg: 45.0           # [deg]
        height_ratio: 0.6        # of the nominal base height
      video:
        fps: 30.0                # [Hz]
        width: 640               # [px]
        height: 480              # [px]
        distance: 3.5            # [m]
        azimuth_deg: 135.0       # [deg]
        elevation_deg: -15.0     # [deg]
