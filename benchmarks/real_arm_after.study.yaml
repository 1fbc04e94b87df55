# The real-arm physics sweep after the robust-control work (issue 21's targets table, on this project's plant):
# the recommended strategy with config/unknown_tilt.yaml stacked on it (the disturbance observer) and the planner,
# 250 Hz, 100 seeded pairs (the same as real_arm.study.yaml). Each
# condition puts real-arm effects on the plant; "known" rows give the controller the same effects in its belief (as
# after identify), the others leave it believing the level, textbook arm. Run from benchmarks/:
#   underact2r_study run real_arm_after.study.yaml --db real_arm_after.sqlite --workers 2
#   underact2r_study report --db real_arm_after.sqlite --out .
# Tilts use mass moments [m1 r1 + m2 l1, m2 r2] = [2.0, 1.05] kg m: at 1 degree, gravity on link 2 is 0.18 N m.
study:
  name: real_arm_after
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended + unknown tilt: {params: [../config/recommended.yaml, ../config/unknown_tilt.yaml]}
  conditions:
    none: {}
    J1 static 1.5x: {effects: {Fs1: 0.39}}
    J2 static 1.5x: {effects: {Fs2: 0.174}}
    both static 1.5x: {effects: {Fs1: 0.39, Fs2: 0.174}}
    tilt 0.25 deg: {effects: {tilt: 0.0043633, mass_moments: [2.0, 1.05]}}
    tilt 0.25 deg known: {effects: {tilt: 0.0043633, mass_moments: [2.0, 1.05]}, controller_knows_effects: true}
    tilt 0.5 deg: {effects: {tilt: 0.0087266, mass_moments: [2.0, 1.05]}}
    tilt 0.5 deg known: {effects: {tilt: 0.0087266, mass_moments: [2.0, 1.05]}, controller_knows_effects: true}
    tilt 1 deg: {effects: {tilt: 0.0174533, mass_moments: [2.0, 1.05]}}
    tilt 1 deg known: {effects: {tilt: 0.0174533, mass_moments: [2.0, 1.05]}, controller_knows_effects: true}
    tilt 2 deg: {effects: {tilt: 0.0349066, mass_moments: [2.0, 1.05]}}
    tilt 2 deg known: {effects: {tilt: 0.0349066, mass_moments: [2.0, 1.05]}, controller_knows_effects: true}
    lag 5 ms + one period delay: {lag: 0.005, delay: 0.004}
    lag 10 ms: {lag: 0.010}
    ripple 0.02 N m: {effects: {ripple_amplitude: 0.02, ripple_periods: 12}}
    J2 viscous -20%: {param: {b2: 0.8}}
    J2 viscous +20%: {param: {b2: 1.2}}
  goals:
    random: {count: 100, seed: 20061}
