# Parameters of sim_bridge_node (MuJoCo Talos). The `sim.` section is
# sim_bridge.config.SimConfig (loaded by sim_bridge.config.load_sim_config);
# the bridge node's own parameters sit next to it.
sim_bridge_node:
  ros__parameters:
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
