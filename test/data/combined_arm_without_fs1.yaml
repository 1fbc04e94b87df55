# Pinned for test/test_stop_room.py: what `identify` found on the combined arm before it could date a breakaway
# through 14-bit encoders (Fs1 left out, the drive as a 9 ms delay). benchmarks/identified/combined_arm.yaml is
# today's fit.
# identified by underact2r_ros identify from the simulated plant (c1 0.725, c2 0.3179, c3 0.3147, F1 0.26, F2 0.116, b1 0.6236, b2 0.1223)
# standard errors: c1 0.00067 kg m^2, c2 0.0004 kg m^2, c3 0.00031 kg m^2, F1 0.0021 N m, F2 0.00085 N m, b1 0.0017 N m s/rad, b2 0.00073 N m s/rad
# vet_uncertainty: three standard errors of the least certain parameter, relative, at least 0.01: plans are vetted on arms that far off
# gravity g1 0.1711 ± 0.0014 N m, g2 0.08971 ± 0.00064 N m, phase 0.0014 ± 0.0064 rad
# static friction Fs1 0.3 ± 0.069 N m from 5 breakaways (left out: the encoders are too coarse to date a breakaway)
# drive delay 9.00 ± 0.48 ms, lag 0.00 ± 1.00 ms
underact2r_controller:
  ros__parameters:
    inertia_source: constants
    c1: 0.7255705187266129
    c2: 0.31765653614282946
    c3: 0.3145169637453869
    F1: 0.25947817536723855
    F2: 0.11574157128583848
    b1: 0.6240662130033856
    b2: 0.12222998541429067
    vet_uncertainty: 0.0246
    g1: 0.1711277527071271
    g2: 0.08971174949837084
    gravity_phase: 0.001419584677556368
    tilt: 0.0
    Fs1: 0.0
    drive_delay: 0.009001592719134777
    drive_lag: 0.0
