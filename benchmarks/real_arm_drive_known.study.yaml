# A drive the controller knows (drive_delay, drive_lag, as identify writes them), with and without robust vetting.
# 250 Hz, the planner on, the 100 seeded pairs of real_arm.study.yaml. Run from benchmarks/:
#   underact2r_study run real_arm_drive_known.study.yaml --db real_arm_drive_known.sqlite --workers 2
study:
  name: real_arm_drive_known
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended, drive known: {params: [../config/recommended.yaml],
                               overlay: {drive_delay: 0.004, drive_lag: 0.005, vet_uncertainty: 0.0}}
    recommended + vetting, drive known: {params: [../config/recommended.yaml],
                                         overlay: {drive_delay: 0.004, drive_lag: 0.005, vet_uncertainty: 0.05}}
    # What identify through 14-bit encoders found for a 4 ms delay and a 5 ms lag (RESULTS 4g): the sum right, the
    # split not.
    recommended, drive split 6 + 3 ms: {params: [../config/recommended.yaml],
                                        overlay: {drive_delay: 0.006, drive_lag: 0.003, vet_uncertainty: 0.0}}
  conditions:
    lag 5 ms + one period delay: {lag: 0.005, delay: 0.004}
  goals:
    random: {count: 100, seed: 20061}
