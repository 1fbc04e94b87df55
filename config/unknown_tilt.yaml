# underact2r_ros: an arm whose base may be tilted and nobody identified it yet. Stack it after the recommended file:
#   simulate --params-file config/params.yaml --params-file config/recommended.yaml --params-file config/unknown_tilt.yaml
# With exact sensors (simulation, lockstep) the controller estimates the torque its belief misses as a tilt's gravity
# while the joints slide, adopts it, and faults early with "unmodelled torque ... identify the arm" beyond the limit
# (docs/real_arm.md). Not for encoders (it is then off), nor for a realtime loop on a busy host, nor for an arm whose
# drive delay or lag is not in the belief: timing errors there read as a torque (measured: a false 0.2 N m in a
# realtime run beside other jobs). For a real arm, identify it instead (identify, or ~/identify) and adopt the result.
underact2r_controller:
  ros__parameters:
    disturbance_adapt: true
    disturbance_limit: 0.12        # N m on link 2 (~F2: the elbow then cannot be held everywhere); 0.27 on link 1
    disturbance_replan: true       # a planned move: once the tilt is known in Stage 1, stop and plan the rest again
