# The robust branch of the Stage-2 tracker through 14-bit encoders (velocity by difference): the ideal arm, and
# the arm with joint-1 static friction above Coulomb or a tilt the controller knows, with the recommended strategy.
# 250 Hz, the planner on, the 100 seeded pairs of real_arm.study.yaml. Run from benchmarks/:
#   underact2r_study run real_arm_encoders.study.yaml --db real_arm_encoders.sqlite --workers 2
study:
  name: real_arm_encoders
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended: {params: [../config/recommended.yaml]}
  conditions:
    14-bit encoders:
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
    14-bit + J1 static 1.2x:
      effects: {Fs1: 0.312}
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
    14-bit + tilt 0.5 deg known:
      effects: {tilt: 0.0087266, mass_moments: [2.0, 1.05]}
      controller_knows_effects: true
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
  goals:
    random: {count: 100, seed: 20061}
