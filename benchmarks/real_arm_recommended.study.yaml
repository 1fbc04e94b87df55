# The recommended strategy alone (no disturbance observer) on the real-arm conditions where the observer's false
# readings would cloud the picture: static friction above Coulomb (the stop that does not coast) and a tilt the
# controller knows. 250 Hz, the planner on, the same 100 seeded pairs as real_arm.study.yaml. Run from benchmarks/:
#   underact2r_study run real_arm_recommended.study.yaml --db real_arm_recommended.sqlite --workers 2
study:
  name: real_arm_recommended
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended: {params: [../config/recommended.yaml]}
  conditions:
    none: {}
    J1 static 1.5x: {effects: {Fs1: 0.39}}
    J2 static 1.5x: {effects: {Fs2: 0.174}}
    both static 1.5x: {effects: {Fs1: 0.39, Fs2: 0.174}}
    tilt 0.5 deg known: {effects: {tilt: 0.0087266, mass_moments: [2.0, 1.05]}, controller_knows_effects: true}
  goals:
    random: {count: 100, seed: 20061}
