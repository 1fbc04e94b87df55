# identified by underact2r_ros identify from the simulated plant (c1 0.725, c2 0.3179, c3 0.3147, F1 0.26, F2 0.116, b1 0.6236, b2 0.1223)
# standard errors: c1 0.00075 kg m^2, c2 0.00051 kg m^2, c3 0.00031 kg m^2, F1 0.0025 N m, F2 0.0012 N m, b1 0.0019 N m s/rad, b2 0.00093 N m s/rad
# vet_uncertainty: three standard errors of the least certain parameter, relative, at least 0.01: plans are vetted on arms that far off
# gravity g1 0.1711 ± 0.0016 N m, g2 0.08969 ± 0.00081 N m, phase -0.0018 ± 0.0069 rad
# static friction Fs1 0.3153 ± 0.008 N m from 7 breakaways
# static friction Fs2 0.1163 ± 0.0015 N m from 5 breakaways (left out: not above F2 beyond doubt, or not known to 5%)
# Stribeck velocity 0.009257 ± 0.003 rad/s (left out: not known to 20%; the belief's stands)
# drive delay 4.04 ± 0.24 ms, lag 4.89 ± 0.26 ms
underact2r_controller:
  ros__parameters:
    inertia_source: constants
    c1: 0.7246641155275952
    c2: 0.31782997369899046
    c3: 0.3146243095551662
    F1: 0.2594887628045651
    F2: 0.11584303056993721
    b1: 0.6236862032166701
    b2: 0.12232542895725104
    vet_uncertainty: 0.0316
    g1: 0.17111435506665712
    g2: 0.08968817697590947
    gravity_phase: -0.001832203747425665
    tilt: 0.0
    Fs1: 0.31531246717320344
    Fs2: 0.0
    stribeck_velocity: 0.01
    drive_delay: 0.004039914990874047
    drive_lag: 0.004886389353913723
