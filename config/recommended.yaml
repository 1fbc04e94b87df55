# underact2r_ros RECOMMENDED controller strategy: only what it changes from config/params.yaml (the paper's
# method), stacked on it as ROS stacks repeated --params-file, later files winning:
#   simulate --params-file config/params.yaml --params-file config/recommended.yaml
#   ros2 run underact2r_ros controller --ros-args --params-file $PARAMS --params-file $RECOMMENDED
# Alone it stacks on the built-in defaults, which are params.yaml's values. benchmarks/RESULTS.md has the numbers.
underact2r_controller:
  ros__parameters:
    law: bhat_bernstein            # exact finite-time law: settles in finite time, predictable duration
    gain: 2.0                      # faster Stage 1a: less link-1 speed to brake, more goals accepted
    margin: 0.02                   # c, N m: tolerates F2 over-estimated by 10%
    settle_timeout: 5.0            # s: time for the feedback to beat stiction at the goal
    max_recoveries: 2
    max_releases: 2                # an infeasible Stage-1b brake: let link 2 go, stop link 1, place it again
    stage2_profile: time_optimal
    feedforward: sampled_exact
    stage2_tracking: feedback
    tracking_reserve: 0.3          # feedback only: 30% of the coupling bound kept for corrections
    stop_stiction: 1.5             # brake to rest, not coast: link 2 stays held if joint 1's friction rises 1.5x
    steady_brake: true             # a brake whose torque does not fall as link 1 slows: a drive not known can follow
