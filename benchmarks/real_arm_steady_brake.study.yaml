# Issue 21: the steady brake (steady_brake, recommended since RESULTS §4w) against the brake at the cone's edge it
# replaces, on the real-arm rows of issue 21's table and behind drives the belief does not know. The controller
# believes the textbook arm unless a row says "known". 250 Hz, the planner on, the 100 seeded pairs of
# real_arm.study.yaml.
#   underact2r_study run real_arm_steady_brake.study.yaml --db real_arm_steady_brake.sqlite --workers 2
study:
  name: real_arm_steady_brake
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended: {params: [../config/recommended.yaml]}
    recommended, edge brake: {params: [../config/recommended.yaml], overlay: {steady_brake: false}}
  conditions:
    ideal arm: {}
    lag 5 ms + delay 4 ms: {lag: 0.005, delay: 0.004}
    lag 10 ms: {lag: 0.010}
    14-bit encoders:
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
    14-bit + lag 5 ms + delay 4 ms:
      lag: 0.005
      delay: 0.004
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
    J1 static 1.5x: {effects: {Fs1: 0.39}}
    J2 static 1.5x: {effects: {Fs2: 0.174}}
    both static 1.5x: {effects: {Fs1: 0.39, Fs2: 0.174}}
    both static 1.5x known: {effects: {Fs1: 0.39, Fs2: 0.174}, controller_knows_effects: true}
    tilt 0.25 deg known: {effects: {tilt: 0.0043633, mass_moments: [2.0, 1.05]}, controller_knows_effects: true}
    tilt 0.5 deg known: {effects: {tilt: 0.0087266, mass_moments: [2.0, 1.05]}, controller_knows_effects: true}
    tilt 1 deg known: {effects: {tilt: 0.0174533, mass_moments: [2.0, 1.05]}, controller_knows_effects: true}
    one period delay: {delay: 0.004}
    ripple 0.02 N m: {effects: {ripple_amplitude: 0.02, ripple_periods: 12}}
    J2 viscous -20%: {param: {b2: 0.8}}
    J2 viscous +20%: {param: {b2: 1.2}}
  goals:
    random: {count: 100, seed: 20061}
