# What the combined arm's identified belief lacks, one piece at a time: the arm of real_arm_combined.study.yaml,
# controlled with what identify found (identified/combined_arm.yaml: the drive as a 9 ms delay with no lag, joint-1
# static friction left out), then with the drive split as built (4 ms delay + 5 ms lag), then with joint-1's static
# friction as well, and with identify's own coarse Fs1 estimate (0.30) instead. No vetting. 250 Hz, the planner
# on, the 100 seeded pairs of real_arm.study.yaml.
#   underact2r_study run real_arm_combined_split.study.yaml --db real_arm_combined_split.sqlite --workers 2
study:
  name: real_arm_combined_split
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended + identified, no vetting: {params: [../config/recommended.yaml, identified/combined_arm.yaml],
                                           overlay: {vet_uncertainty: 0.0}}
    identified, drive split as built: {params: [../config/recommended.yaml, identified/combined_arm.yaml],
                                       overlay: {vet_uncertainty: 0.0, drive_delay: 0.004, drive_lag: 0.005}}
    identified, drive split as built, Fs1 known: {params: [../config/recommended.yaml, identified/combined_arm.yaml],
                                                  overlay: {vet_uncertainty: 0.0, drive_delay: 0.004,
                                                            drive_lag: 0.005, Fs1: 0.312}}
    # identify's own Fs1 through the encoders (0.30 ± 0.069 N m from 5 breakaways), which it leaves out as too coarse:
    identified, Fs1 as identify found it: {params: [../config/recommended.yaml, identified/combined_arm.yaml],
                                           overlay: {vet_uncertainty: 0.0, Fs1: 0.30}}
  conditions:
    encoders + static 1.2x + lag 5 ms + delay 4 ms + tilt 0.5 deg:
      effects: {Fs1: 0.312, tilt: 0.0087266, mass_moments: [2.0, 1.05]}
      lag: 0.005
      delay: 0.004
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
  goals:
    random: {count: 100, seed: 20061}
