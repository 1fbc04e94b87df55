# underact2r_ros parameters: the paper's arm (Mahindrakar, Rao & Banavar 2006, Section 3).
# A ROS 2 params file, read by the nodes (--ros-args --params-file) and by the offline simulator.
# Floats are written with a decimal point: ROS rejects 1 for a float parameter.
underact2r_plant:
  ros__parameters:
    # the true arm
    inertia_source: constants      # or "physical": then give m1 m2 r1 r2 I1 I2 (and l1)
    c1: 0.725                      # kg m^2
    c2: 0.3179
    c3: 0.3147
    F1: 0.26                       # Coulomb friction, N m
    F2: 0.116
    b1: 0.6236                     # viscous friction, N m s/rad
    b2: 0.1223
    l1: 0.3                        # link lengths, m (kinematics only; the paper gives none)
    l2: 0.3
    # real-arm effects, all off here (the textbook arm): see docs/DESIGN.md section 1
    Fs1: 0.0                       # static (breakaway) friction, N m, >= F1; 0 = equal to F1
    Fs2: 0.0
    stribeck_velocity: 0.01        # rad/s, how fast sliding friction falls from Fs to F
    g1: 0.0                        # tilted base: gravity on joint 1 and link 2, N m (or give tilt + mass_moments)
    g2: 0.0
    gravity_phase: 0.0             # rad, the downhill direction in the arm's plane
    tilt: 0.0                      # rad; with mass_moments [m1 r1 + m2 l1, m2 r2] (kg m) it sets g1, g2
    mass_moments: [0.0, 0.0]
    ripple_amplitude: 0.0          # N m, torque ripple / cogging on joint 1: A sin(n q1 + phase)
    ripple_periods: 12
    ripple_phase: 0.0
    joint_names: [joint1, joint2]
    initial_positions: [0.6283185307179586, 0.7853981633974483]   # (pi/5, pi/4) rad
    physics_rate: 1000.0           # Hz, torque held (ZOH) per physics period
    publish_rate: 250.0            # Hz, joint states
    step_mode: realtime            # or lockstep
    publish_clock: false           # lockstep always stamps simulation time and publishes /clock;
                                   # realtime stamps the ROS clock unless this is true
    effort_limit: 10.0             # N m
    command_timeout: 0.5           # s; 0 disables the watchdog (outlasts a busy host's 100-300 ms stalls)
    drive_delay: 0.0               # s, the drive's transport delay (a real-arm effect; 0 = none)
    drive_lag: 0.0                 # s, the drive's first-order torque lag (a real-arm effect; 0 = none)
    max_substep: 0.0005            # s, RK4 substep
    frame_id: base_link
    nice: -10                      # CPU priority asked for at start (needs root or CAP_SYS_NICE; else a warning)
    # simulated sensors (ideal here; config/real_arm.yaml has a real arm's)
    encoder_counts: [0, 0]         # counts/rev per joint, 0 = ideal
    position_noise: [0.0, 0.0]     # Gaussian sigma on positions, rad
    velocity_source: exact         # exact, difference (of measured positions) or none (no velocity)
    sample_jitter: 0.0             # s, uniform +- on each state's sample time
    sensor_seed: 0

underact2r_controller:
  ros__parameters:
    # the controller's model of the arm (set it apart from the plant's to study mismatch)
    inertia_source: constants
    c1: 0.725
    c2: 0.3179
    c3: 0.3147
    F1: 0.26
    F2: 0.116
    b1: 0.6236
    b2: 0.1223
    l1: 0.3
    l2: 0.3
    # what the controller believes of the real-arm effects (identify finds them); all off here
    Fs1: 0.0
    Fs2: 0.0
    stribeck_velocity: 0.01
    g1: 0.0
    g2: 0.0
    gravity_phase: 0.0
    tilt: 0.0
    mass_moments: [0.0, 0.0]
    ripple_amplitude: 0.0
    ripple_periods: 12
    ripple_phase: 0.0
    joint_names: [joint1, joint2]
    law: paper                     # paper (as printed; matches Fig. 3) or bhat_bernstein
    a: 0.3333333333333333          # Bhat-Bernstein exponent
    gain: 1.0                      # time scale of the Stage-1a law
    margin: 0.01                   # c, N m
    goal_margin_share: 0.0         # > 0: a goal nearer its static friction than c keeps this share of its room instead
    deadband: 0.01                 # epsilon, rad/s
    drive_delay: 0.0               # s, the drive's delay as believed: torques decided on the predicted state
    drive_lag: 0.0                 # s, the drive's lag as believed: commands shaped for the lagged mean
    disturbance_adapt: false       # true: estimate the unmodelled torque (a tilt's gravity) and adopt it
    disturbance_limit: 0.0         # N m on link 2: fault "unmodelled torque ... identify the arm" above it; 0 = never
    disturbance_replan: false      # true: a planned move stops once a tilt is adopted in Stage 1 and plans again
    stop_stiction: 0.0             # 0: coast inside the dead band (the paper); >= 1: brake to rest, stiction-proof
    steady_brake: false            # true: a brake whose torque does not fall as link 1 slows (a drive not identified)
    settle_start: true             # a start where link 2 cannot rest (tilted belief): let it swing to rest first
    effort_limit: 10.0             # N m
    q2_tolerance: 0.0001           # Stage-1a exit, rad
    dq2_tolerance: 0.001           # Stage-1a exit, rad/s
    rest_velocity: 0.0001          # rad/s
    slip_tolerance: 0.001          # rad
    slip_velocity: 0.02            # rad/s
    final_tolerance: 0.01          # rad
    goal_tolerance: 0.01           # m, default for /move_to_point
    stage1a_timeout: 30.0          # s
    stage1b_timeout: 10.0          # s
    stop_grace: 2.0                # a stop still slowing steadily may go on to rest within this x stage1b_timeout
    settle_timeout: 2.0            # s
    wrap_joint1: true
    max_recoveries: 0
    max_releases: 0                # an infeasible Stage-1b brake: let link 2 go, stop link 1, place it again (0 = FAULT)
    recovery_factor: 0.8
    stage2_profile: paper          # or time_optimal
    feedforward: zoh               # or sampled_exact
    stage2_tracking: open_loop     # or feedback
    tracking_bandwidth: 3.0        # rad/s
    settle_tolerance: 0.0001       # rad (feedback only)
    tracking_reserve: 0.0          # feedback only: share of the coupling bound kept for corrections
    state_timeout: 0.5             # s; 0 disables
    effort_tolerance: 0.01         # N m: reported joint-1 effort vs commands; 0 disables
    jump_tolerance: 0.05           # rad: position change the velocities cannot explain
    expected_rate: 250.0           # Hz of incoming joint states (for the move rollout)
    frame_id: base_link
    nice: -10                      # CPU priority asked for at start (needs root or CAP_SYS_NICE; else a warning)
    sampled_law: false             # true: the Stage-1a law designed for the sample period (no chatter)
    # the sensors as the controller believes them: its thresholds widen to them
    encoder_counts: [0, 0]
    position_noise: [0.0, 0.0]
    velocity_source: exact         # JointState velocity: exact, difference or none
    estimator: auto                # none for ideal sensors, else model (Kalman filter around the stick-slip model)
    estimator_accel_noise: 2.0     # rad/s^2, the model estimator's allowance for model error
    plan_max_legs: 24              # legs of a planned move (1 = the single two-stage maneuver, the paper's)
    plan_poses: 100                # poses of the path a move service returns (a 1 kHz plan has ~20,000 states)
    plan_rollouts: 300             # the planning budget, in rollouts: the same plan or refusal under any load
    plan_budget: 30.0              # s: an outer wall-time safety limit on a goal's planning only
    vet_uncertainty: 0.0           # robust vetting: plans must also hold on arms this fraction off (0 = off)
    vet_policy: require            # no plan holds on every perturbed arm: require refuses, prefer keeps it
    # Identification (~/identify, and the identify command): the excitation on joint 1, then the fit.
    identify_duration: 50.0        # s
    identify_segments: 8           # each starts with a dwell at rest, so both joints stick and break away
    identify_dwell: 1.5            # s
    identify_rest_wait: 2.0        # s, most a dwell waits beyond that for both joints to rest
    identify_speed_limit: 4.0      # rad/s, either joint; beyond it zero torque and FAULT
    identify_seed: 0               # multisine phases
    identify_excitations: 1        # excitations run back to back and fitted together (2: RESULTS 4aj)
    identify_dither: 5.0           # N m, peak of the 8-34 Hz torque that tells the drive's delay from its lag
    identify_cutoff: 6.0           # Hz, zero-phase low-pass of the fit
    identify_adopt: false          # control with the identified arm after ~/identify
    identify_output: ""            # write the identified controller section to this file ("" = no)
