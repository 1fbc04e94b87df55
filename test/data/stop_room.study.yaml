# Goal 52 of benchmarks/real_arm_combined.study.yaml, controlled with a belief that lacks joint 1's static friction
# (combined_arm_without_fs1.yaml), vetting required: test/test_stop_room.py.
study:
  name: stop_room
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended + identified (vetting, require): {params: [../../config/recommended.yaml, combined_arm_without_fs1.yaml]}
  conditions:
    encoders + static 1.2x + lag 5 ms + delay 4 ms + tilt 0.5 deg:
      effects: {Fs1: 0.312, tilt: 0.0087266, mass_moments: [2.0, 1.05]}
      lag: 0.005
      delay: 0.004
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
  goals:
    random: {count: 100, seed: 20061}
