# Issue 21's last row: 14-bit encoders + joint-1 static friction 1.2x + a 5 ms lag + one period (4 ms) of delay + a
# 0.5 deg tilt, controlled with what `identify` found on that arm through its encoders (identified/combined_arm.yaml:
# the seven, gravity, static friction and the drive; it writes a vet_uncertainty, so robust vetting is on), and
# with the textbook belief for comparison. 250 Hz, the planner on, the 100 seeded pairs of real_arm.study.yaml.
#   underact2r_study run real_arm_combined.study.yaml --db real_arm_combined.sqlite --workers 2
study:
  name: real_arm_combined
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended, textbook belief: {params: [../config/recommended.yaml]}
    recommended + identified (vetting, require): {params: [../config/recommended.yaml, identified/combined_arm.yaml]}
    recommended + robust + identified (prefer): {params: [../config/recommended.yaml, ../config/robust.yaml,
                                                          identified/combined_arm.yaml]}
    recommended + identified, no vetting: {params: [../config/recommended.yaml, identified/combined_arm.yaml],
                                           overlay: {vet_uncertainty: 0.0}}
  conditions:
    encoders + static 1.2x + lag 5 ms + delay 4 ms + tilt 0.5 deg:
      effects: {Fs1: 0.312, tilt: 0.0087266, mass_moments: [2.0, 1.05]}
      lag: 0.005
      delay: 0.004
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
  goals:
    random: {count: 100, seed: 20061}
