# Issue 21's "controller knows it" cell for static friction: 1.5x Coulomb on joint 1, on joint 2 and on both, with
# the breakaway levels (and the plant's Stribeck velocity) in the controller's belief. 250 Hz, the planner on, the
# 100 seeded pairs of real_arm.study.yaml. Run from benchmarks/:
#   underact2r_study run real_arm_static_known.study.yaml --db real_arm_static_known.sqlite --workers 2
study:
  name: real_arm_static_known
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended: {params: [../config/recommended.yaml]}
  conditions:
    J1 static 1.5x known: {effects: {Fs1: 0.39}, controller_knows_effects: true}
    J2 static 1.5x known: {effects: {Fs2: 0.174}, controller_knows_effects: true}
    both static 1.5x known: {effects: {Fs1: 0.39, Fs2: 0.174}, controller_knows_effects: true}
  goals:
    random: {count: 100, seed: 20061}
