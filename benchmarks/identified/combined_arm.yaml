# identified by underact2r_ros identify from the simulated plant (c1 0.725, c2 0.3179, c3 0.3147, F1 0.26, F2 0.116, b1 0.6236, b2 0.1223)
# standard errors: c1 0.00089 kg m^2, c2 0.00064 kg m^2, c3 0.00053 kg m^2, F1 0.0028 N m, F2 0.0016 N m, b1 0.0025 N m s/rad, b2 0.0013 N m s/rad
# vet_uncertainty: three standard errors of the least certain parameter, relative, at least 0.01: plans are vetted on arms that far off
# gravity g1 0.1709 ± 0.0021 N m, g2 0.08969 ± 0.0012 N m, phase 0.0016 ± 0.0089 rad
# static friction Fs1 0.311 ± 0.0077 N m from 8 breakaways
# static friction Fs2 0.118 ± 0.0015 N m from 6 breakaways
# Stribeck velocity 0.01106 ± 0.0033 rad/s (left out: not known to 20%; the belief's stands)
# drive delay 4.48 ± 0.23 ms, lag 4.42 ± 0.24 ms
underact2r_controller:
  ros__parameters:
    inertia_source: constants
    c1: 0.7243458194736019
    c2: 0.31759489434915733
    c3: 0.31447335025509554
    F1: 0.2603094837013537
    F2: 0.11455868871619804
    b1: 0.6232383933236886
    b2: 0.1230884350285211
    vet_uncertainty: 0.0418
    g1: 0.17086624659303956
    g2: 0.08969250800005912
    gravity_phase: 0.0016353854040426705
    tilt: 0.0
    Fs1: 0.31095563488773553
    Fs2: 0.11799543562205018
    stribeck_velocity: 0.01
    drive_delay: 0.004478557527734366
    drive_lag: 0.0044247211602178975
