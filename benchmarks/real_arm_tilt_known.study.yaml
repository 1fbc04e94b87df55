# A tilted base: known to the controller (as after identify) and not, after the planner searched a tilted belief's
# legs with the settings' own margin; without and with config/robust.yaml (robust vetting, vet_policy prefer). 250 Hz, the planner on, the 100 seeded pairs of
# real_arm.study.yaml. Run from benchmarks/:
#   underact2r_study run real_arm_tilt_known.study.yaml --db real_arm_tilt_known.sqlite --workers 2
study:
  name: real_arm_tilt_known
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended: {params: [../config/recommended.yaml], overlay: {vet_uncertainty: 0.0}}
    recommended + robust: {params: [../config/recommended.yaml, ../config/robust.yaml]}
  conditions:
    tilt 0.25 deg: {effects: {tilt: 0.0043633, mass_moments: [2.0, 1.05]}}
    tilt 0.5 deg: {effects: {tilt: 0.0087266, mass_moments: [2.0, 1.05]}}
    tilt 0.25 deg known: {effects: {tilt: 0.0043633, mass_moments: [2.0, 1.05]}, controller_knows_effects: true}
    tilt 0.5 deg known: {effects: {tilt: 0.0087266, mass_moments: [2.0, 1.05]}, controller_knows_effects: true}
    tilt 1 deg known: {effects: {tilt: 0.0174533, mass_moments: [2.0, 1.05]}, controller_knows_effects: true}
    tilt 2 deg known: {effects: {tilt: 0.0349066, mass_moments: [2.0, 1.05]}, controller_knows_effects: true}
  goals:
    random: {count: 100, seed: 20061}
