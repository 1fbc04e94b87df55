# underact2r_ros on REAL SENSORS: 2^14-count encoders on both joints, velocity by backward difference, states
# at 250 Hz. Only what it changes, stacked on params.yaml and recommended.yaml (later files win):
#   simulate --params-file config/params.yaml --params-file config/recommended.yaml --params-file config/real_arm.yaml
#   ros2 run underact2r_ros plant_sim --ros-args --params-file $PARAMS --params-file $REAL_ARM
#   ros2 run underact2r_ros controller --ros-args --params-file $PARAMS --params-file $RECOMMENDED --params-file $REAL_ARM
# The plant section makes the simulated arm measure like this; on hardware, leave it out and set the
# controller's section to your drive's encoders. benchmarks/RESULTS.md has the numbers.
underact2r_plant:
  ros__parameters:
    encoder_counts: [16384, 16384]
    velocity_source: difference
    publish_rate: 250.0
underact2r_controller:
  ros__parameters:
    encoder_counts: [16384, 16384]
    velocity_source: difference    # differenced counts are too coarse to use: the estimator supplies velocity
    estimator: model
    sampled_law: true              # no chatter near the Stage-1a target
    expected_rate: 250.0
    # Identification through these counts: two 60 s excitations back to back, fitted together, put joint 2's
    # static level within 5% and the drive's delay within 1 ms on all of issue 20's 20 random arms (one: 19 each).
    identify_duration: 60.0
    identify_excitations: 2
