# identified by underact2r_ros identify from the simulated plant (c1 0.725, c2 0.3179, c3 0.3147, F1 0.26, F2 0.116, b1 0.6236, b2 0.1223)
# standard errors: c1 0.00069 kg m^2, c2 0.0005 kg m^2, c3 0.00031 kg m^2, F1 0.0023 N m, F2 0.0011 N m, b1 0.0019 N m s/rad, b2 0.00088 N m s/rad
# vet_uncertainty: three standard errors of the least certain parameter, relative, at least 0.01: plans are vetted on arms that far off
# gravity g1 0.171 ± 0.0015 N m, g2 0.08981 ± 0.00079 N m, phase -0.0004 ± 0.0064 rad
# static friction Fs1 0.3144 ± 0.0077 N m from 8 breakaways
# static friction Fs2 0.1168 ± 0.0015 N m from 6 breakaways (left out: not above F2 beyond doubt, or not known to 5%)
# Stribeck velocity 0.009578 ± 0.003 rad/s (left out: not known to 20%; the belief's stands)
# drive delay 4.08 ± 0.30 ms, lag 4.83 ± 0.31 ms
underact2r_controller:
  ros__parameters:
    inertia_source: constants
    c1: 0.7249361878625376
    c2: 0.31780072495490846
    c3: 0.3146264434887346
    F1: 0.25953177656599846
    F2: 0.11573123339553656
    b1: 0.6235059154386211
    b2: 0.12242629484819433
    vet_uncertainty: 0.0296
    g1: 0.1710213393501305
    g2: 0.08980686574049002
    gravity_phase: -0.00036941651068212014
    tilt: 0.0
    Fs1: 0.31436821611247867
    Fs2: 0.0
    stribeck_velocity: 0.01
    drive_delay: 0.0040816491544661
    drive_lag: 0.004830230521786309
