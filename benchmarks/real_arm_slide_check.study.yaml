# Issue 21: link 2's own equation over each Stage-1a slide, through 14-bit encoders (control/slide_check.py,
# config/unidentified_encoders.yaml: disturbance_limit 0.02 N m), against the recommended strategy alone. The
# controller believes the textbook arm in every row but the known tilt. 250 Hz, the planner on, the 100 seeded pairs
# of real_arm.study.yaml. RESULTS §4p.
#   underact2r_study run real_arm_slide_check.study.yaml --db real_arm_slide_check.sqlite --workers 2
study:
  name: real_arm_slide_check
  rate: 250.0
  plan: true
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended: {params: [../config/recommended.yaml]}
    recommended + unidentified_encoders: {params: [../config/recommended.yaml, ../config/unidentified_encoders.yaml]}
  conditions:
    14-bit encoders:
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
    14-bit + J1 static 1.2x:
      effects: {Fs1: 0.312}
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
    14-bit + lag 5 ms + delay 4 ms:
      lag: 0.005
      delay: 0.004
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
    14-bit + J2 viscous -20%:
      param: {b2: 0.8}
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
    14-bit + J2 viscous +20%:
      param: {b2: 1.2}
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
    14-bit + tilt 0.5 deg known:
      effects: {tilt: 0.0087266, mass_moments: [2.0, 1.05]}
      controller_knows_effects: true
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
    encoders + static 1.2x + lag 5 ms + delay 4 ms + tilt 0.5 deg:
      effects: {Fs1: 0.312, tilt: 0.0087266, mass_moments: [2.0, 1.05]}
      lag: 0.005
      delay: 0.004
      sensors: {encoder_counts: [16384, 16384], velocity_source: difference}
  goals:
    random: {count: 100, seed: 20061}
