# A tilt nobody identified (RESULTS §4n): recommended.yaml + unknown_tilt.yaml (the disturbance observer, which
# adopts the tilt, and disturbance_replan, which plans the rest of a move again on it), the planner on, 250 Hz, the
# 100 seeded pairs of real_arm.study.yaml. The controller believes the level, textbook arm. Run from benchmarks/:
#   underact2r_study run real_arm_unknown_tilt.study.yaml --db real_arm_unknown_tilt.sqlite --workers 2
#   underact2r_study report --db real_arm_unknown_tilt.sqlite --out .
# "before": stack a file with `disturbance_replan: false` after unknown_tilt.yaml.
study:
  name: real_arm_unknown_tilt
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended + unknown tilt: {params: [../config/recommended.yaml, ../config/unknown_tilt.yaml]}
  conditions:
    none: {}
    tilt 0.1 deg: {effects: {tilt: 0.00174533, mass_moments: [2.0, 1.05]}}
    tilt 0.25 deg: {effects: {tilt: 0.0043633, mass_moments: [2.0, 1.05]}}
    tilt 0.5 deg: {effects: {tilt: 0.0087266, mass_moments: [2.0, 1.05]}}
    tilt 1 deg: {effects: {tilt: 0.0174533, mass_moments: [2.0, 1.05]}}
    J2 viscous -20%: {param: {b2: 0.8}}
    J1 static 1.5x: {effects: {Fs1: 0.39}}
    J2 static 1.5x: {effects: {Fs2: 0.174}}
    lag 5 ms + one period delay: {lag: 0.005, delay: 0.004}
    ripple 0.02 N m: {effects: {ripple_amplitude: 0.02, ripple_periods: 12}}
  goals:
    random: {count: 100, seed: 20061}
