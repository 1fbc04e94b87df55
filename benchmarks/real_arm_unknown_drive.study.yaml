# Issue 21: an unknown drive, and a drive in the belief that the arm may not have. The controller believes the
# textbook arm, recommended alone or with a drive in its belief (drive_delay, drive_lag), on arms with and without a
# drive. 250 Hz, the planner on, the 100 seeded pairs of real_arm.study.yaml. RESULTS §4v; the edge brake (the
# Stage-1b brake before the steady one, §4w) beside recommended.
#   underact2r_study run real_arm_unknown_drive.study.yaml --db real_arm_unknown_drive.sqlite --workers 2
study:
  name: real_arm_unknown_drive
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended: {params: [../config/recommended.yaml]}
    recommended, edge brake: {params: [../config/recommended.yaml], overlay: {steady_brake: false}}
    recommended + drive 4/5 ms: {params: [../config/recommended.yaml], overlay: {drive_delay: 0.004, drive_lag: 0.005}}
    recommended + drive 2/2.5 ms: {params: [../config/recommended.yaml], overlay: {drive_delay: 0.002, drive_lag: 0.0025}}
  conditions:
    ideal arm: {}
    14-bit encoders:
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
    14-bit + lag 5 ms + delay 4 ms:
      lag: 0.005
      delay: 0.004
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
    lag 5 ms + delay 4 ms:
      lag: 0.005
      delay: 0.004
    lag 10 ms:
      lag: 0.010
  goals:
    random: {count: 100, seed: 20061}
