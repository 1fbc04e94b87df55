# The real-arm physics sweep (issue 20's table on this project's own plant): the recommended strategy with the
# planner, 250 Hz, 100 seeded pairs; every condition puts one real-arm effect on the plant while the controller
# believes the textbook arm (the "before" column of the robust-control work). Run from benchmarks/:
#   underact2r_study run real_arm.study.yaml --db real_arm.sqlite && underact2r_study report --db real_arm.sqlite --out .
# Tilts use mass moments [m1 r1 + m2 l1, m2 r2] = [2.0, 1.05] kg m: at 1 degree, gravity on link 2 is 0.18 N m
# (1.55 F2), as on the independent plant the issue was measured on.
study:
  name: real_arm
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended: {params: [../config/recommended.yaml]}
  conditions:
    none: {}
    J1 static 1.2x: {effects: {Fs1: 0.312}}
    J1 static 1.5x: {effects: {Fs1: 0.39}}
    J2 static 1.5x: {effects: {Fs2: 0.174}}
    tilt 0.1 deg: {effects: {tilt: 0.0017453, mass_moments: [2.0, 1.05]}}
    tilt 0.25 deg: {effects: {tilt: 0.0043633, mass_moments: [2.0, 1.05]}}
    tilt 0.5 deg: {effects: {tilt: 0.0087266, mass_moments: [2.0, 1.05]}}
    tilt 1 deg: {effects: {tilt: 0.0174533, mass_moments: [2.0, 1.05]}}
    one period delay: {delay: 0.004}
    ripple 0.02 N m: {effects: {ripple_amplitude: 0.02, ripple_periods: 12}}
  goals:
    random: {count: 100, seed: 20061}
