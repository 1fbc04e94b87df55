# Robust vetting (issue 21, planning/robust.py): the recommended strategy with and without vet_uncertainty 0.05 on
# the real-arm conditions the controller does not know (its belief is the textbook arm); a tilt it knows is in
# real_arm_tilt_known.study.yaml.
# 250 Hz, the planner on, the same 100 seeded pairs as real_arm.study.yaml. Run from benchmarks/:
#   underact2r_study run real_arm_vetted.study.yaml --db real_arm_vetted.sqlite --workers 2
study:
  name: real_arm_vetted
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended: {params: [../config/recommended.yaml], overlay: {vet_uncertainty: 0.0}}
    recommended + vetting: {params: [../config/recommended.yaml], overlay: {vet_uncertainty: 0.05}}
    recommended + vetting (prefer): {params: [../config/recommended.yaml],
                                     overlay: {vet_uncertainty: 0.05, vet_policy: prefer}}
  conditions:
    none: {}
    lag 5 ms + one period delay: {lag: 0.005, delay: 0.004}
    lag 10 ms: {lag: 0.010}
    ripple 0.02 N m: {effects: {ripple_amplitude: 0.02, ripple_periods: 12}}
    J2 viscous -20%: {param: {b2: 0.8}}
    J2 viscous +20%: {param: {b2: 1.2}}
    both static 1.5x: {effects: {Fs1: 0.39, Fs2: 0.174}}
  goals:
    random: {count: 100, seed: 20061}
