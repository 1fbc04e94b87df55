# The combined arm with the truth in the controller's belief (its tilt, joint-1 static friction and drive as built),
# to separate what identification leaves out from what the controller cannot do: the whole arm through 14-bit
# encoders, the same with exact sensing, and exact sensing without the static friction. No vetting. 250 Hz, the
# planner on, the 100 seeded pairs of real_arm.study.yaml.
#   underact2r_study run real_arm_combined_oracle.study.yaml --db real_arm_combined_oracle.sqlite --workers 2
study:
  name: real_arm_combined_oracle
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    truth in the belief: {params: [../config/recommended.yaml],
                          overlay: {drive_delay: 0.004, drive_lag: 0.005, vet_uncertainty: 0.0}}
  conditions:
    combined, 14-bit encoders:
      effects: {Fs1: 0.312, tilt: 0.0087266, mass_moments: [2.0, 1.05]}
      lag: 0.005
      delay: 0.004
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
      controller_knows_effects: true
    combined, exact sensing:
      effects: {Fs1: 0.312, tilt: 0.0087266, mass_moments: [2.0, 1.05]}
      lag: 0.005
      delay: 0.004
      controller_knows_effects: true
    drive + tilt, exact sensing:
      effects: {tilt: 0.0087266, mass_moments: [2.0, 1.05]}
      lag: 0.005
      delay: 0.004
      controller_knows_effects: true
  goals:
    random: {count: 100, seed: 20061}
