"""The controller's belief holds the real-arm effects: gravity in the linearisation, the brake and Stage 2, and a
brake that brings link 1 to rest without letting static friction's rise at the stop drag link 2 (checked against
the model's own equations and the exact plant's breakaway count)."""

import math
from dataclasses import replace

import pytest

from helpers import PAPER_GOAL, PAPER_START
from underact2r_ros.config.files import load_params_file
from underact2r_ros.control import laws
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.gravity_profile import Unholdable, plan_with_gravity, stage2_on_tilt
from underact2r_ros.control.profiles import plan_time_optimal
from underact2r_ros.core.drive import make_arm
from underact2r_ros.core.model import ArmParams, centripetal, gravity, joint1_torque, mass_matrix, mode_dynamics
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.planning.rollout import predict, rollout

ARM = ArmParams()
TILTED = ARM.with_tilt(math.radians(0.5), 0.7, 2.0, 1.05).replace(Fs1=0.3, ripple_amplitude=0.01)


@pytest.mark.parametrize("x", [(0.4, 1.1, 0.8, -0.6), (-2.0, -0.3, -1.5, 0.9), (1.0, 2.7, 0.2, 0.05)])
def test_the_linearisation_with_gravity_gives_the_commanded_elbow_acceleration(x):
    v2 = -0.7
    tau, ddq1 = laws.pfl_torque(TILTED, x[1], x[2], x[3], v2, q1=x[0])
    mode = (1 if x[2] > 0 else -1, 1 if x[3] > 0 else -1)
    a1, a2, _, _ = mode_dynamics(TILTED, x, tau, mode)
    assert (a1, a2) == pytest.approx((ddq1, v2), abs=1e-12)
    # Link 2 held: the inverse dynamics of joint 1 is the exact inverse of the model.
    tau = joint1_torque(TILTED, x[1], x[2], 0.0, 0.9, 0.0, mode[0], q1=x[0])
    assert mode_dynamics(TILTED, (x[0], x[1], x[2], 0.0), tau, (mode[0], 0))[0] == pytest.approx(0.9, abs=1e-12)


@pytest.mark.parametrize("s, q2d, q10", [(1.3, 0.8, 0.2), (-2.0, -1.2, 1.0), (0.4, 2.8, -0.5), (3.0, 0.3, 0.0)])
def test_stage2_against_gravity_keeps_link_2_in_its_cone_and_ends_at_rest_on_the_goal(s, q2d, q10):
    margin = 0.02
    prof = plan_with_gravity(TILTED, s, q2d, margin, q10)
    m12, k, lim = mass_matrix(TILTED, q2d)[1], centripetal(TILTED, q2d), TILTED.F2 - margin
    worst = 0.0
    for i in range(3001):
        q, w, a = prof.state(prof.T * i / 3000)
        worst = max(worst, abs(m12 * a + k * w * w + gravity(TILTED, q10 + q, q2d)[1]))
        assert w * s >= 0.0  # never backwards
    assert worst <= lim * (1 + 1e-3) and worst >= lim * (1 - 1e-3)  # at the bound, not beyond it
    q, w, _ = prof.state(prof.T * (1 - 1e-12))
    assert q == pytest.approx(s, abs=1e-9) and w == pytest.approx(0.0, abs=1e-9)


def test_without_gravity_the_phase_plane_move_is_the_textbook_time_optimal_one():
    arm = ARM.replace(g2=1e-12)
    for s, q2d in ((1.3, 0.8), (-2.0, -1.2), (0.5, 0.0)):
        assert plan_with_gravity(arm, s, q2d, 0.02, 0.3).T == pytest.approx(plan_time_optimal(ARM, s, q2d, 0.02).T,
                                                                             rel=1e-6)


def test_a_stage2_gravity_cannot_allow_is_refused_with_where_and_why():
    steep = ARM.with_tilt(math.radians(1.0), 0.0, 2.0, 1.05)  # g2 = 0.18 N m > F2
    with pytest.raises(Unholdable, match="gravity on link 2 .* leaves no room"):
        stage2_on_tilt(steep, 1.0, 0.0, (0.02,), -0.1, "time_optimal")


@pytest.mark.parametrize("q1, q2", [(0.0, 0.0), (0.4, 0.6), (-1.0, -0.9)])
def test_the_stop_does_not_let_static_friction_rising_at_the_stop_drag_link_2(q1, q2):
    # Joint 1's friction rises from F1 to 1.5 F1 as it stops (Stribeck). Coasting at zero torque inside the dead
    # band then decelerates link 1 by up to 1.5 F1/m11, which at these attitudes pulls link 2 past F2; the stop
    # torque believes only the textbook arm (its stop_friction is the allowance), and link 2 must never let go.
    plant_arm = ARM.replace(Fs1=1.5 * ARM.F1, stribeck_velocity=0.01)
    results = {}
    for name, stop in (("coast", None), ("stop", 1.5 * ARM.F1)):
        plant = StickSlipPlant(plant_arm, (q1, q2), (0.05, 0.0))  # braked into the dead band
        for _ in range(200):
            x = plant.x
            tau = laws.brake_torque(ARM, q2, x[2], 0.02, 0.01, q1=x[0], stop_friction=stop)
            plant.step(tau, 4e-3)
        results[name] = (plant.breakaways[1], plant.x[2], plant.stuck[0])
    assert results["coast"][0] >= 1  # the mechanism is real on this plant
    assert results["stop"][0] == 0 and results["stop"][1] == 0.0 and results["stop"][2]  # held; link 1 at rest


@pytest.mark.parametrize("q1, q2", [(0.0, 0.0), (0.3, 0.5), (-1.0, -0.6)])
def test_the_brake_hands_over_to_the_stop_before_the_stribeck_rise(q1, q2):
    # From 0.2 rad/s the full brake puts the coupling on the cone's edge for Coulomb friction. Joint 1's friction
    # rises over the Stribeck range (vs = 0.01 rad/s), so a full brake kept down to the dead band (0.01 rad/s) drags
    # link 2 there; the brake hands over to the stop torque below STOP_BAND dead bands and link 2 never lets go.
    plant_arm = ARM.replace(Fs1=1.5 * ARM.F1, stribeck_velocity=0.01)
    margin, deadband, stop = 0.02, 0.01, 1.5 * ARM.F1

    def full_to_the_dead_band(x):
        if abs(x[2]) > deadband:
            return laws.brake_torque(ARM, q2, x[2], margin, deadband, q1=x[0])
        return laws.stop_torque(ARM, q2, x[2], ARM.F2 - margin, stop, q1=x[0])

    def brake(x):
        return laws.brake_torque(ARM, q2, x[2], margin, deadband, q1=x[0], stop_friction=stop)

    # Where the last sample above the dead band falls decides whether the full brake drags link 2: start speeds
    # 0.15-0.25 rad/s put it anywhere in a period.
    dragged = 0
    for dq1 in [0.15 + 0.005 * k for k in range(21)]:
        for name, law in (("full", full_to_the_dead_band), ("brake", brake)):
            plant = StickSlipPlant(plant_arm, (q1, q2), (dq1, 0.0))
            for _ in range(500):
                plant.step(law(plant.x), 4e-3)
            if name == "full":
                dragged += plant.breakaways[1]
            else:  # held throughout; link 1 at rest and stuck
                assert plant.breakaways[1] == 0 and plant.x[2] == 0.0 and plant.stuck[0], dq1
    assert dragged >= 1  # the mechanism is real on this plant


def test_the_stop_holds_a_tilted_link_1_still():
    arm = ARM.with_tilt(math.radians(0.5), 0.7, 2.0, 1.05)
    plant = StickSlipPlant(arm, (0.3, 0.5), (-0.006, 0.0))
    for _ in range(300):
        x = plant.x
        plant.step(laws.brake_torque(arm, 0.5, x[2], 0.02, 0.01, q1=x[0], stop_friction=0.39), 4e-3)
    assert plant.stuck == (True, True) and plant.breakaways[1] == 0


def test_a_controller_that_knows_the_tilt_or_learns_it_reaches_a_goal_the_textbook_belief_loses():
    from dataclasses import replace

    from underact2r_ros.config.files import load_params_file
    from underact2r_ros.planning.rollout import predict

    _, cfg = load_params_file(["config/params.yaml", "config/recommended.yaml", "config/unknown_tilt.yaml"])
    tilted = cfg.arm.with_tilt(math.radians(0.5), 0.0, 2.0, 1.05)
    start, goal = (0.2491, 1.6360), (1.6124, 1.4743)
    fixed = replace(cfg.settings, disturbance_adapt=False, disturbance_limit=0.0)
    outcomes = {}
    for name, belief, settings in (("textbook", cfg.arm, fixed), ("knows", tilted, fixed),
                                   ("learns", cfg.arm, cfg.settings)):
        p = predict(start, goal, belief, settings, 250.0, plant_arm=tilted)
        x = p.trajectory.x[-1]
        outcomes[name] = (p.outcome.outcome, max(abs(x[0] - goal[0]), abs(x[1] - goal[1])),
                          p.outcome.plant_link2_slipped, p.outcome.link2_slipped)
    for name in ("knows", "learns"):
        assert outcomes[name][0] == "success" and outcomes[name][1] <= 1e-2 and outcomes[name][2] is False, name
        assert not outcomes[name][3], name
    # The textbook belief loses it by the truth: a fault, the goal missed, or link 2 slipping while held (with the
    # recommended releases it ends on the goal only after a slip it recovered from).
    o, err, held, seen = outcomes["textbook"]
    assert o != "success" or err > 1e-2 or held or seen


def test_the_disturbance_observer_sees_nothing_on_the_believed_arm_and_a_tilts_gravity_on_a_tilted_one():
    from underact2r_ros.config.files import load_params_file
    from underact2r_ros.control.disturbance import DisturbanceObserver
    from underact2r_ros.planning.rollout import predict

    _, cfg = load_params_file(["config/params.yaml", "config/recommended.yaml", "config/unknown_tilt.yaml"])
    start, goal = (0.2491, 1.6360), (1.6124, 1.4743)
    for tilt in (0.0, 0.25):
        arm = cfg.arm.with_tilt(math.radians(tilt), 0.3, 2.0, 1.05)
        traj = predict(start, goal, cfg.arm, cfg.settings, 250.0, plant_arm=arm).trajectory
        ob = DisturbanceObserver(cfg.arm)
        for k in range(len(traj.t)):  # through Stage 1a, where link 2 slides: what Stage 2 is planned with
            ob.update(traj.t[k], traj.x[k], traj.tau[k - 1] if k else 0.0)
            if traj.stage[k] != "STAGE1A":
                break
        g1, g2, phi = ob.gravity()
        if tilt == 0.0:
            assert max(abs(v) for v in ob.d) < 1e-9 and max(g1, g2) < 1e-9  # the exact model explains it all
        else:
            assert (g1, g2) == pytest.approx((arm.g1, arm.g2), rel=0.03) and abs(phi - 0.3) < 0.05


def test_a_tilt_beyond_what_the_method_absorbs_faults_early_with_the_reason():
    from underact2r_ros.config.files import load_params_file
    from underact2r_ros.core.outcome import FaultKind
    from underact2r_ros.planning.rollout import predict

    _, cfg = load_params_file(["config/params.yaml", "config/recommended.yaml", "config/unknown_tilt.yaml"])
    steep = cfg.arm.with_tilt(math.radians(1.5), 0.3, 2.0, 1.05)  # g2 = 0.27 N m: 2.3 F2
    o = predict((0.2491, 1.6360), (1.6124, 1.4743), cfg.arm, cfg.settings, 250.0, plant_arm=steep).outcome
    assert o.fault_kind is FaultKind.UNMODELLED_TORQUE and "identify the arm" in o.reason
    assert o.maneuver_time < 3.0  # early: not after a timeout


@pytest.mark.parametrize("delay, lag", [(0.004, 0.005), (0.006, 0.0), (0.0, 0.005)])
def test_a_prediction_runs_the_believed_drive_so_it_is_the_move_on_an_arm_behind_that_drive(delay, lag):
    # The planner accepts what predict says; a controller that predicts over its drive, run on a prediction with
    # no drive, acts a delay early and the accepted move is another one.
    arm = ArmParams()
    s = replace(load_params_file("config/recommended.yaml")[1].settings, drive_delay=delay, drive_lag=lag)
    pred = predict(PAPER_START, PAPER_GOAL, arm, s, 250.0)
    plant = make_arm(arm, PAPER_START, lag=lag, max_substep=1.0 / 250.0)
    real = rollout(plant, TwoStageController(arm, s), PAPER_GOAL, 250.0, delay=delay).outcome
    assert pred.outcome.outcome == real.outcome == "success"
    assert [st.t_end for st in pred.outcome.stages] == [st.t_end for st in real.stages]
    assert tuple(pred.trajectory.x[-1]) == plant.x
    # Nothing reaches the joint before the delay: the arm is exactly where it started until then.
    tr = pred.trajectory
    for t, x in zip(tr.t, tr.x, strict=True):
        if t <= delay + 1e-12:
            assert tuple(x) == (PAPER_START[0], PAPER_START[1], 0.0, 0.0)
    # And once the first command has arrived, a lag only lets the torque rise: it moves less in its first period.
    if lag > 0.0:
        quick = predict(PAPER_START, PAPER_GOAL, arm, replace(s, drive_lag=0.0), 250.0).trajectory
        k = next(i for i, t in enumerate(tr.t) if t > delay + 1e-9)
        assert 0.0 < abs(tr.x[k][2]) < abs(quick.x[k][2])


@pytest.mark.parametrize("q1, q2, creep", [(0.0, 0.0, 0.012), (0.4, 0.6, -0.015), (-1.0, -0.9, 0.02)])
def test_an_estimated_rest_on_a_creeping_link_1_is_still_braked_as_that_motion(q1, q2, creep):
    # Through encoders the estimate reads link 1 at rest (dq1 = 0) while it still creeps inside a count: its model
    # sticks first when the arm's static friction is above what the belief holds. Holding against gravity alone
    # there is a coast: the friction rising to 1.5 F1 as link 1 stops then drags link 2. Braked as the motion last
    # seen (direction), link 2 stays held and link 1 stops and stays stopped.
    plant_arm = ARM.replace(Fs1=1.5 * ARM.F1, stribeck_velocity=0.01)
    results = {}
    for name, direction in (("hold", 0.0), ("braked", math.copysign(1.0, creep))):
        plant = StickSlipPlant(plant_arm, (q1, q2), (creep, 0.0))
        for _ in range(200):
            x = plant.x
            plant.step(laws.brake_torque(ARM, q2, 0.0, 0.02, 0.01, q1=x[0], stop_friction=1.5 * ARM.F1,
                                         direction=direction), 4e-3)
        results[name] = (plant.breakaways[1], plant.x[2], plant.stuck[0])
    assert results["hold"][0] >= 1  # the mechanism is real on this plant
    assert results["braked"] == (0, 0.0, True)
