# Morisawa et al., Sec. V: a pendulum strikes the robot (HRP-2: 7.5 kg at 4.3 m/s).
description: "the paper's push mass-scaled to Talos (7.5 kg x 90.3/58), from the left"
duration: 5.0      # [s]
controller: posture
push:
  mass: 11.676724   # [kg] 7.5 * 90.3 / 58
  speed: 4.3         # [m/s]
  azimuth_deg: 90.0   # [deg] side the bob comes from (0 front, 90 left)
  height: 1.3        # [m] chest
  impact_time: 2.0   # [s]
  rod_length: 2.0    # [m]
  bob_radius: 0.08   # [m]
