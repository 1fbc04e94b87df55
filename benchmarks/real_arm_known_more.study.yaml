# The rest of issue 21's "controller knows it" column: a 10 ms drive lag in the belief, and torque ripple in the
# belief (with the textbook belief beside each, for comparison). 250 Hz, the planner on, the 100 seeded pairs of
# real_arm.study.yaml. Run from benchmarks/:
#   underact2r_study run real_arm_known_more.study.yaml --db real_arm_known_more.sqlite --workers 2
study:
  name: real_arm_known_more
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended: {params: [../config/recommended.yaml], overlay: {vet_uncertainty: 0.0}}
    recommended, lag 10 ms known: {params: [../config/recommended.yaml], overlay: {drive_lag: 0.010}}
  conditions:
    lag 10 ms: {lag: 0.010}
    ripple 0.02 N m known: {effects: {ripple_amplitude: 0.02, ripple_periods: 12}, controller_knows_effects: true}
  goals:
    random: {count: 100, seed: 20061}
