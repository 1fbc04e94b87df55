# A known 1° and 2° tilt with goal_margin_share 0.5: a goal whose gravity on link 2 leaves less room than the margin
# c below its static friction keeps half that room as the whole move's margin instead of being refused (RESULTS
# §4ae). The conditions and the 100 seeded pairs of real_arm_tilt_known.study.yaml; without vetting, and with robust
# vetting (prefer). Run from benchmarks/:
#   underact2r_study run real_arm_goal_margin.study.yaml --db real_arm_goal_margin.sqlite --workers 2
study:
  name: real_arm_goal_margin
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended + goal margin: {params: [../config/recommended.yaml], overlay: {vet_uncertainty: 0.0,
                                                                              goal_margin_share: 0.5}}
    recommended + robust + goal margin: {params: [../config/recommended.yaml, ../config/robust.yaml],
                                         overlay: {goal_margin_share: 0.5}}
  conditions:
    tilt 1 deg known: {effects: {tilt: 0.0174533, mass_moments: [2.0, 1.05]}, controller_knows_effects: true}
    tilt 2 deg known: {effects: {tilt: 0.0349066, mass_moments: [2.0, 1.05]}, controller_knows_effects: true}
  goals:
    random: {count: 100, seed: 20061}
