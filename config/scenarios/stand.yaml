# Stand in half-sitting, nothing happens.
description: "stand still in half-sitting"
duration: 5.0      # [s]
controller: posture
