# A light push from the front: must not topple Talos even with fixed posture.
description: "2 kg bob at 4.3 m/s into the chest, from the front"
duration: 4.0      # [s]
controller: posture
push:
  mass: 2.0          # [kg]
  speed: 4.3         # [m/s]
  azimuth_deg: 0.0   # [deg] from the front
  height: 1.3        # [m]
  impact_time: 2.0   # [s]
  rod_length: 2.0    # [m]
  bob_radius: 0.08   # [m]
