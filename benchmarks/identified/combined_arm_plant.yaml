# The arm of issue 21's last row (RESULTS 4i): 14-bit encoders, joint-1 static friction 1.2x, a 5 ms lag, one period
# (4 ms) of delay and a 0.5 deg tilt. `identify --params-file ../../config/params.yaml --params-file combined_arm_plant.yaml
# --out combined_arm.yaml` (from this folder) identified it.
underact2r_plant:
  ros__parameters:
    Fs1: 0.312
    tilt: 0.0087266
    mass_moments: [2.0, 1.05]
    drive_delay: 0.004
    drive_lag: 0.005
    encoder_counts: [16384, 16384]
    velocity_source: difference
