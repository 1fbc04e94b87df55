"""The node cores without ROS: goal lifecycle, monitors, lockstep gate, argument checks, URDF."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from helpers import PAPER_GOAL, PAPER_START
from underact2r_ros.config.nodes import controller_config, plant_config
from underact2r_ros.control.lifecycle import Stage
from underact2r_ros.control.monitors import EffortMonitor, LockstepGate, SourceMonitor, state_jump
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.urdf import arm_urdf
from underact2r_ros.errors import ConfigError, GoalRefused
from underact2r_ros.node_logic.driver import PlantDriver
from underact2r_ros.node_logic.status import Phase, format_status
from underact2r_ros.node_logic.supervisor import MoveSupervisor
from underact2r_ros.node_logic.vetting import vet
from underact2r_ros.planning.rollout import predict
from underact2r_ros.ros.args import check_ros_args, parse_ros_args

REST = (*PAPER_START, 0.0, 0.0)


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def supervisor(**values):
    clock = Clock()
    logs = []
    sup = MoveSupervisor(controller_config(values), clock=clock, log=lambda lv, text: logs.append((lv, text)))
    return sup, clock, logs


def accept(sup, goal=PAPER_GOAL):
    job = sup.begin("joints", *goal)
    return sup.complete(job, vet(job))


# ---------------------------------------------------------------- lifecycle
def test_goal_lifecycle_vetting_accepted_running_done_against_the_plant():
    from underact2r_ros.core.plant import StickSlipPlant

    sup, clock, logs = supervisor(law="bhat_bernstein")
    plant = StickSlipPlant(ArmParams(), PAPER_START, max_substep=1e-3)
    h = 1e-3
    assert sup.on_state(0.0, plant.x) == 0.0
    job = sup.begin("joints", *PAPER_GOAL)
    assert sup.phase is Phase.VETTING and sup.busy
    with pytest.raises(GoalRefused, match="busy"):
        sup.begin("joints", 0.0, 0.0)  # one goal at a time, refused at once
    acc = sup.complete(job, vet(job))
    assert sup.phase is Phase.ACCEPTED and acc.move_id == 1
    t = h
    tau = sup.on_state(t, plant.x)  # the next state starts it
    while sup.phase is Phase.RUNNING:
        plant.step(tau, h)
        t += h
        tau = sup.on_state(t, plant.x)
    assert sup.phase is Phase.DONE, sup.end_reason
    # The supervised run is the offline prediction, state for state.
    off = predict(PAPER_START, PAPER_GOAL, ArmParams(), sup.cfg.settings, rate_hz=1000.0, max_substep=1e-3)
    assert plant.x[:2] == pytest.approx(tuple(off.trajectory.x[-1, :2]), abs=1e-12)
    assert any("succeeded" in text and lv == "info" for lv, text in logs)
    level, msg, values = format_status(sup.snapshot())
    assert level == 0 and msg == "DONE" and values["phase"] == "DONE"
    # outcome_json's times count from the move's start, as simulate --json's; t_origin is that start's stamp.
    import json

    o, off_doc = json.loads(values["outcome_json"]), off.outcome.to_dict()
    assert o["t_origin"] == h and o["stages"][0]["t_start"] == 0.0 and off_doc["t_origin"] == 0.0
    assert [s["t_end"] for s in o["stages"]] == pytest.approx([s["t_end"] for s in off_doc["stages"]], abs=1e-9)
    assert float(values["elapsed"]) == pytest.approx(sup.ctrl.outcome.maneuver_time, abs=2 * h)
    # elapsed stops at the move's end
    sup.on_state(t + 5.0, plant.x)
    elapsed = float(format_status(sup.snapshot())[2]["elapsed"])
    assert elapsed == pytest.approx(sup.ctrl.outcome.maneuver_time, abs=2 * h)


def test_a_goal_is_refused_on_a_stale_state_and_dropped_if_states_stop_before_it_starts():
    sup, clock, logs = supervisor(state_timeout=0.3)
    with pytest.raises(GoalRefused, match="no joint state"):
        sup.begin("joints", *PAPER_GOAL)
    sup.on_state(0.0, REST)
    clock.now = 0.5
    with pytest.raises(GoalRefused, match="old"):
        sup.begin("joints", *PAPER_GOAL)
    sup.on_state(0.004, REST)
    job = sup.begin("joints", *PAPER_GOAL)
    clock.now = 0.9  # vetting took longer than state_timeout and no state came meanwhile
    with pytest.raises(GoalRefused, match="stopped while vetting"):
        sup.complete(job, vet(job))
    assert sup.phase is Phase.IDLE
    sup.on_state(0.008, REST)
    accept(sup)
    assert sup.phase is Phase.ACCEPTED
    clock.now = 1.5
    assert "no joint state" in sup.check_watchdog()
    assert sup.phase is Phase.DROPPED and sup.run.dropped == 1
    level, msg, values = format_status(sup.snapshot())
    assert level == 2 and "no joint state" in msg and values["dropped"] == "1"
    assert any(lv == "error" and "dropped" in text for lv, text in logs)


def test_a_host_stall_is_not_a_state_timeout_but_silence_after_it_is():
    # The node checks at 20 Hz. A stalled process comes back to an old last state and a queue holding new ones:
    # the late check waits for them; the next on-time check judges.
    sup, clock, _ = supervisor(state_timeout=0.5)
    sup.on_state(0.0, REST)
    accept(sup)
    t = 0.004
    for _ in range(10):
        clock.now += 0.004
        sup.on_state(t, REST)
        t += 0.004
        assert sup.check_watchdog() is None
    clock.now += 0.99  # the host stalled for 0.99 s
    assert sup.check_watchdog() is None and sup.phase is Phase.RUNNING
    sup.on_state(t, REST)  # the state that waited in the queue
    clock.now += 0.05
    assert sup.check_watchdog() is None and sup.phase is Phase.RUNNING
    clock.now += 0.05
    for _ in range(12):  # then silence, checked on time: a fault within state_timeout and a tick
        clock.now += 0.05
        if sup.check_watchdog():
            break
    assert sup.phase is Phase.FAULT and "no joint state" in sup.end_reason


def test_cancel_while_vetting_refuses_the_goal_and_an_arm_that_moved_is_refused():
    sup, clock, _ = supervisor()
    sup.on_state(0.0, REST)
    job = sup.begin("joints", *PAPER_GOAL)
    assert sup.cancel() == (True, "goal cancelled while vetting; it will not start")
    with pytest.raises(GoalRefused, match="cancelled while vetting"):
        sup.complete(job, vet(job))
    job = sup.begin("joints", *PAPER_GOAL)
    sup.on_state(0.004, (PAPER_START[0] + 0.01, PAPER_START[1], 0.0, 0.0))
    with pytest.raises(GoalRefused, match="moved"):
        sup.complete(job, vet(job))


def test_cancel_before_start_and_during_the_move():
    sup, clock, logs = supervisor()
    sup.on_state(0.0, REST)
    accept(sup)
    ok, _ = sup.cancel()
    assert ok and sup.phase is Phase.CANCELLED
    assert sup.on_state(0.004, REST) == 0.0 and not sup.ctrl.busy  # it never starts
    accept(sup)
    sup.on_state(0.008, REST)
    assert sup.phase is Phase.RUNNING
    ok, msg = sup.cancel()
    assert ok and "braking" in msg and sup.ctrl.stage is Stage.STOPPING
    sup.on_state(0.012, REST)  # already at rest: the stop ends at once
    assert sup.phase is Phase.CANCELLED and format_status(sup.snapshot())[0] == 0
    assert any(lv == "info" and "cancelled" in text for lv, text in logs)


def test_goal_requests_out_of_range_wrong_frame_and_bad_tolerance_are_refused():
    sup, _, _ = supervisor()
    sup.on_state(0.0, REST)
    for args, words in [(("joints", 1e300, 0.0), "out of range"), (("joints", math.nan, 0.0), "not finite"),
                        (("point", 1e300, 0.0), "out of range"), (("point", 0.3, 0.3, -1.0), "tolerance"),
                        (("point", 0.3, 0.3, 0.0, "map"), "frame_id 'map'")]:
        with pytest.raises(GoalRefused, match=words):
            sup.begin(*args)
    assert sup.desk.refusals == 5 and sup.phase is Phase.IDLE
    assert sup.begin("point", 0.3, 0.3, 0.0, "base_link").kind == "point"


def test_a_repeated_state_gets_the_same_answer_without_stepping_the_controller():
    sup, _, _ = supervisor(stage2_tracking="feedback")
    sup.on_state(0.0, REST)
    accept(sup)
    tau = sup.on_state(0.004, REST)
    samples = sup.run._samples
    assert sup.on_state(0.004, REST) == tau and sup.run._samples == samples


def test_state_jump_effort_mismatch_and_two_sources_end_a_running_move():
    sup, _, _ = supervisor()
    sup.on_state(0.0, REST)
    accept(sup)
    sup.on_state(0.004, REST)
    sup.on_state(0.008, (PAPER_START[0] + 1.0, PAPER_START[1], 0.0, 0.0))
    assert sup.phase is Phase.FAULT and sup.end_reason.startswith("state jumped")
    assert sup.on_state(0.012, REST) == 0.0

    sup, _, _ = supervisor()
    sup.on_state(0.0, REST, effort=0.0)
    accept(sup)
    sup.on_state(0.004, REST, effort=0.0)
    assert sup.phase is Phase.RUNNING
    t, n = 0.008, 0
    while sup.phase is Phase.RUNNING:
        sup.on_state(t, REST, effort=0.25)  # the drive applies a constant 0.25 N m, whatever we command
        t += 0.004
        n += 1
    assert "applied torque differs" in sup.end_reason and n == 5  # EffortMonitor.periods

    sup, _, _ = supervisor()
    sup.on_state(0.0, REST, seq=1)
    accept(sup)
    seq = [2, 1, 3, 2, 4, 3, 5, 4]  # two publishers interleaved
    for k, s in enumerate(seq):
        sup.on_state(0.004 * (k + 1), REST, seq=s)
    assert sup.phase is Phase.FAULT and "two sources" in sup.end_reason
    with pytest.raises(GoalRefused, match="two sources"):
        sup.begin("joints", *PAPER_GOAL)


def test_state_jump_closed_form():
    # Constant acceleration: the trapezoid rule is exact, so no jump however fast the arm goes.
    a, h = 3.0, 0.004
    x0 = (0.0, 0.0, 5.0, -2.0)
    x1 = (5.0 * h + 0.5 * a * h * h, -2.0 * h - 0.5 * a * h * h, 5.0 + a * h, -2.0 - a * h)
    assert state_jump(0.0, x0, h, x1, 1e-9) is None
    assert "q2 changed" in state_jump(0.0, x0, h, (x1[0], x1[1] + 0.1, x1[2], x1[3]), 0.05)


def test_monitors_do_not_fire_on_a_clean_stream():
    src = SourceMonitor()
    assert all(src.update(0.004 * k, k) is None for k in range(200)) and src.clean
    eff = EffortMonitor(0.01)
    for k in range(100):
        eff.commanded(0.1 * k)
        assert eff.update(0.1 * (k - 3)) is None  # applied three periods late: still a match


def test_a_drive_watchdog_zero_is_ridden_through_for_the_grace_then_named():
    eff = EffortMonitor(0.01, zero_grace=0.5)
    t = 0.0
    for _ in range(20):
        eff.commanded(0.4)
        assert eff.update(0.4, t) is None
        t += 0.004
    for _ in range(75):  # a 0.3 s stall: the drive's watchdog held zero
        assert eff.update(0.0, t) is None
        t += 0.004
    assert eff.update(0.4, t) is None and eff.zero_holds == 1  # commands again: matched
    reason = None
    for _ in range(200):
        t += 0.004
        reason = reason or eff.update(0.0, t)
    assert reason and "held zero torque" in reason and "commands arriving late" in reason
    # Not a zero: a clamped torque is still an effort fault within a few periods.
    eff = EffortMonitor(0.01, zero_grace=0.5)
    eff.commanded(0.4)
    assert [eff.update(0.3, 0.004 * k) for k in range(5)][-1].startswith("applied torque differs")


def test_lockstep_gate_one_answer_per_published_state():
    g = LockstepGate()
    g.published(10)
    assert g.verdict(10) == "answer"
    g.consume()
    assert g.verdict(10) == "stale"  # a second answer to the same state
    g.published(10)  # a re-send of the same state changes nothing
    assert g.verdict(10) == "stale"
    g.published(20)
    assert g.verdict(10) == "stale" and g.verdict(LockstepGate.UNSOLICITED) == "apply"
    assert g.verdict(None) == "answer"  # a foreign controller's unlabelled command answers the latest
    g.consume()
    assert g.verdict(None) == "apply"


def test_driver_lockstep_refused_and_stale_commands_never_advance():
    d = PlantDriver(plant_config({"step_mode": "lockstep"}))
    ns = d.published()
    assert d.on_command([math.nan], ns) == ("command torque must be finite, got nan", False)
    assert d.on_command([0.2], ns - 1) == (None, False) and d.counters.stale == 1
    assert d.on_command([0.2], ns) == (None, True)
    assert d.on_command([0.2], ns) == (None, False) and d.counters.stale == 2


def test_a_frozen_lockstep_plant_reports_the_zero_it_was_given():
    # The controller's last word (unsolicited zero) does not step a lockstep arm; its reported effort is that zero,
    # not the torque of the last step (the plant once kept publishing 0.77 N m after the controller stopped).
    d = PlantDriver(plant_config({"step_mode": "lockstep"}))
    assert d.on_command([0.77], d.published()) == (None, True)
    d.advance(d.cfg.physics_per_publish)
    x = d.plant.x
    assert d.applied == 0.77
    assert d.on_command([0.0], LockstepGate.UNSOLICITED) == (None, False)
    assert d.applied == 0.0 and d.plant.x == x  # the new torque is reported, and nothing moved


# ---------------------------------------------------------------- arguments
def test_parse_ros_args():
    a = parse_ros_args(["--ros-args", "--params-file", "a.yaml", "-p", "F2:=0.5", "-r", "__ns:=/x",
                        "--params-file", "b.yaml", "--", "--help"])
    assert a.params_files == ("a.yaml", "b.yaml") and a.overrides == (("F2", "0.5"),) and a.help
    assert not parse_ros_args(["--ros-args", "-r", "--help:=x"]).help


@pytest.mark.parametrize("text, words", [
    ("underact2r_plant:\n  ros__parameters:\n    efort_limit: 1.0\n", "efort_limit"),
    ("underact2r_controller:\n  ros__parameters:\n    F_2: 1.0\n", "F_2"),
    ("underact2r_controler:\n  ros__parameters:\n    F2: 1.0\n", "underact2r_controler"),
    ("/**:\n  ros__parameters:\n    state_timeot: 1.0\n", "state_timeot"),
    ("underact2r_plant:\n  ros__parameters:\n    joint_names: [a, a]\n", "unique"),
    ("underact2r_plant: [\n", "not valid YAML"),
])
def test_bad_params_files_are_rejected_naming_the_key(tmp_path, text, words):
    f = tmp_path / "p.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError) as exc:
        check_ros_args(["--ros-args", "--params-file", str(f)], ("underact2r_plant", "underact2r_controller"))
    assert words in str(exc.value) and "\n" not in str(exc.value)


def test_namespaced_sections_stacked_files_and_overrides(tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text("/arm1/underact2r_controller:\n  ros__parameters:\n    gain: 2.0\n")
    b.write_text("/**:\n  ros__parameters:\n    effort_limit: 3.0\n")
    args, warnings = check_ros_args(["--ros-args", "--params-file", str(a), "--params-file", str(b),
                                     "-p", "underact2r_plant:publish_rate:=500.0"], ("underact2r_controller",))
    assert not warnings and len(args.params_files) == 2
    with pytest.raises(ConfigError, match="law"):
        check_ros_args(["--ros-args", "-p", "law:=pid"], ("underact2r_plant",))  # not the plant's
    with pytest.raises(ConfigError, match="cannot read"):
        check_ros_args(["--ros-args", "--params-file", str(tmp_path / "missing.yaml")], ("underact2r_plant",))
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    _, warnings = check_ros_args(["--ros-args", "--params-file", str(empty)], ("underact2r_plant",))
    assert "sets no parameter" in warnings[0]


def test_urdf_marks_the_passive_joint():
    arm = ArmParams()
    root = ET.fromstring(arm_urdf(arm, ("joint1", "joint2"), "base_link"))
    joints = {j.get("name"): j for j in root.findall("joint")}
    assert joints["joint2"].find("origin").get("xyz").split()[0] == repr(arm.l1)
    assert float(joints["joint2"].find("dynamics").get("friction")) == arm.F2
    hw = {j.get("name"): j for j in root.find("ros2_control").findall("joint")}
    assert hw["joint1"].find("command_interface").get("name") == "effort"
    assert hw["joint2"].find("command_interface") is None  # passive


def _urdf_inertials(text):
    root = ET.fromstring(text)
    out = {}
    for link in root.findall("link"):
        i = link.find("inertial")
        if i is not None:
            out[link.get("name")] = (float(i.find("mass").get("value")),
                                     float(i.find("origin").get("xyz").split()[0]),
                                     float(i.find("inertia").get("izz")))
    return out


@pytest.mark.parametrize("arm", [ArmParams(), ArmParams(c1=0.2, c2=0.05, c3=0.09, l1=0.4, l2=0.25),
                                 ArmParams(c1=2.0, c2=0.5, c3=0.1, l1=0.5, l2=0.6)])
def test_urdf_inertials_give_the_arms_own_inertia_terms(arm):
    # A physics simulator builds M(q) from the links: c1 = m1 r1^2 + I1 + m2 l1^2, c2 = m2 r2^2 + I2,
    # c3 = m2 l1 r2 must come out as the arm's own.
    got = _urdf_inertials(arm_urdf(arm, ("joint1", "joint2")))
    (m1, r1, i1), (m2, r2, i2) = got["link1"], got["link2"]
    assert min(m1, m2) > 0.0 and min(i1, i2) > 0.0 and 0.0 < r2 <= arm.l2 and 0.0 < r1 <= arm.l1
    assert m2 * arm.l1 * r2 == pytest.approx(arm.c3, rel=1e-12)
    assert m2 * r2 ** 2 + i2 == pytest.approx(arm.c2, rel=1e-12)
    assert m1 * r1 ** 2 + i1 + m2 * arm.l1 ** 2 == pytest.approx(arm.c1, rel=1e-12)
    assert "assumed" in arm_urdf(arm, ("joint1", "joint2"))


def test_urdf_inertials_are_the_physical_ones_when_given():
    from underact2r_ros.config.nodes import plant_config

    phys = {"m1": 1.5, "r1": 0.12, "I1": 0.01, "m2": 0.8, "r2": 0.14, "I2": 0.004}
    cfg = plant_config({"inertia_source": "physical", **phys})
    text = arm_urdf(cfg.arm, cfg.joint_names, physical=cfg.physical)
    got = _urdf_inertials(text)
    assert got["link1"] == (phys["m1"], phys["r1"], phys["I1"]) and got["link2"] == (phys["m2"], phys["r2"], phys["I2"])
    assert "assumed" not in text
    assert phys["m2"] * cfg.arm.l1 * phys["r2"] == pytest.approx(cfg.arm.c3, rel=1e-12)


def test_two_publishers_in_the_graph_fault_a_move_and_block_goals_until_one_is_left():
    sup, _, logs = supervisor()
    sup.on_state(0.0, REST)
    accept(sup)
    sup.on_state(0.004, REST)
    sup.publishers(2, "/joint_states")
    assert sup.phase is Phase.FAULT and sup.end_reason == "joint states from two sources: 2 publishers on /joint_states"
    with pytest.raises(GoalRefused, match="2 publishers"):
        sup.begin("joints", *PAPER_GOAL)
    sup.publishers(1, "/joint_states")
    assert sup.begin("joints", *PAPER_GOAL).kind == "joints"


def test_publisher_streams_tell_a_restart_from_a_second_source():
    from underact2r_ros.control.monitors import PublisherStreams

    # One publisher, then killed and restarted (numbering from 1 again): never two sources.
    ps, now = PublisherStreams(expiry=1.0), 0.0
    for seq in range(1, 200):
        now += 0.004
        assert not ps.update(seq, now)
    now += 0.3  # restarted quicker than the expiry: the old stream is still counted, but never goes on
    for seq in range(1, 200):
        now += 0.004
        assert not ps.update(seq, now)
    assert ps.live() == 1  # the dead one expired
    # Two live publishers, however their numbers interleave, and a slow second one (1 Hz): two sources.
    for offset, every in ((0, 1), (5000, 250)):
        ps, now, seen = PublisherStreams(expiry=1.5), 0.0, False
        for k in range(1, 600):
            now += 0.004
            seen |= ps.update(1000 + k, now)
            if k % every == 0:
                seen |= ps.update(offset + k // every, now)
        assert seen, (offset, every)


def test_a_restarted_plant_still_in_the_graph_is_not_a_second_source():
    sup, clock, logs = supervisor()
    seq = 0
    for k in range(100):
        clock.now += 0.004
        seq += 1
        sup.on_state(k * 0.004, REST, seq=seq)
    clock.now += 1.5  # killed; restarted: states numbered from 1, stamped from 0 again
    for k in range(60):
        clock.now += 0.004
        sup.on_state(k * 0.004, REST, seq=k + 1)
    sup.publishers(2, "/joint_states")  # the dead publisher is still in the graph
    assert not sup.sources_reason
    assert any(lv == "warning" and "not yet expired" in text for lv, text in logs)
    job = sup.begin("joints", *PAPER_GOAL)  # usable at once
    assert sup.complete(job, vet(job)).move_id == 1
    # A stalled host: no state for longer than the streams' expiry while the dead one is still listed. Silence is
    # the state watchdog's to judge, not a second source (this faulted moves beside two CPU hogs).
    clock.now += 1.5
    sup.publishers(2, "/joint_states")
    assert not sup.sources_reason
    # A second live publisher interleaving its own numbers is two sources, graph or not.
    for k in range(60, 70):
        clock.now += 0.004
        sup.on_state(k * 0.004, REST, seq=k + 1)
        sup.on_state(k * 0.004 + 0.001, REST, seq=k + 500)
    assert "two sources" in sup.sources_reason


# ---------------------------------------------------------------- identification (~/identify)
def _excite(sup, clock, plant, h=1.0 / 250.0, until=None, steps=None):
    """Feed plant states at 1/h while the supervisor excites (or for steps states); returns the torques."""
    taus = []
    t = plant.t
    while (until is None or until(sup)) and (steps is None or len(taus) < steps):
        tau = sup.on_state(t, plant.x)
        taus.append(tau)
        plant.step(tau, h)
        t += h
        clock.now = t
    return taus


def test_identify_excites_fits_adopts_and_writes_the_arm(tmp_path):
    from underact2r_ros.core.plant import StickSlipPlant
    from underact2r_ros.identification.fit import NAMES
    from underact2r_ros.node_logic.vetting import identify_fit

    truth = ArmParams(c1=0.8, F1=0.3, b2=0.1)
    out = tmp_path / "identified.yaml"
    sup, clock, logs = supervisor(identify_adopt=True, identify_output=str(out), identify_duration=25.0,
                                  identify_segments=4)
    plant = StickSlipPlant(truth, PAPER_START)
    sup.on_state(0.0, plant.x)
    ok, msg = sup.begin_identify()
    assert ok and sup.phase is Phase.IDENTIFYING and "25 s" in msg
    assert sup.begin_identify()[0] is False  # one at a time
    with pytest.raises(GoalRefused, match="busy"):
        sup.begin("joints", *PAPER_GOAL)
    taus = _excite(sup, clock, plant, until=lambda s: s.phase is Phase.IDENTIFYING)
    assert max(abs(v) for v in taus) > 0.5 and sup.phase is Phase.FITTING
    assert sup.on_state(plant.t, plant.x) == 0.0  # fitting: no torque
    job = sup.take_fit_job()
    assert job is not None and sup.take_fit_job() is None
    sup.complete_identify(job, identify_fit(job))
    assert sup.phase is Phase.DONE and "adopted" in sup.end_reason
    for n in NAMES:  # a shorter excitation than the default, so a looser check than the benchmark's
        assert getattr(sup.cfg.arm, n) == pytest.approx(getattr(truth, n), rel=0.05), n
    assert "c1" in out.read_text()
    assert '"adopted": true' in format_status(sup.snapshot())[2]["identified_json"]
    # A later reconfiguration keeps the adopted arm.
    sup.reconfigure(controller_config({"margin": 0.02}))
    assert sup.cfg.arm == sup.identify.adopted and sup.cfg.settings.margin == 0.02


def test_identify_cancel_watchdog_and_jump_end_the_excitation_with_zero_torque():
    from underact2r_ros.core.plant import StickSlipPlant

    sup, clock, logs = supervisor()
    plant = StickSlipPlant(ArmParams(), PAPER_START)
    sup.on_state(0.0, plant.x)
    assert sup.begin_identify()[0]
    _excite(sup, clock, plant, steps=700)  # into the first segment's motion
    assert format_status(sup.snapshot())[1].startswith("IDENTIFYING segment 1 of 8")
    ok, msg = sup.cancel()
    assert ok and sup.phase is Phase.CANCELLED and "zero torque" in msg
    assert sup.on_state(plant.t + 0.004, plant.x) == 0.0 and sup.take_fit_job() is None
    # The watchdog: states stop.
    assert sup.begin_identify()[0]
    _excite(sup, clock, plant, steps=700)
    clock.now += 1.0
    assert "no joint state" in sup.check_watchdog() and sup.phase is Phase.FAULT
    # A jump in the states.
    sup.on_state(plant.t, plant.x)
    assert sup.begin_identify()[0]
    _excite(sup, clock, plant, steps=700)
    q1, q2, v1, v2 = plant.x
    assert sup.on_state(plant.t + 0.004, (q1 + 0.5, q2, v1, v2)) == 0.0
    assert sup.phase is Phase.FAULT and "state jumped: q1" in sup.end_reason


def test_identify_needs_a_fresh_state_and_a_failed_fit_is_a_fault():
    sup, clock, logs = supervisor()
    assert sup.begin_identify() == (False, "no joint state received yet")
    sup.on_state(0.0, REST)
    clock.now = 5.0
    ok, msg = sup.begin_identify()
    assert not ok and "old" in msg
    clock.now = 0.0
    assert sup.begin_identify()[0]
    h = 1.0 / 250.0
    t = 0.0
    while sup.phase is Phase.IDENTIFYING:  # an arm that never moves (held): the fit must fail
        t += h
        clock.now = t
        sup.on_state(t, REST)
    job = sup.take_fit_job()
    from underact2r_ros.node_logic.vetting import identify_fit
    try:
        result = identify_fit(job)
    except ConfigError as exc:
        result = exc
    sup.complete_identify(job, result)
    assert sup.phase is Phase.FAULT and "slides" in sup.end_reason


def test_identify_with_two_excitations_runs_both_back_to_back_then_fits_them_together():
    from underact2r_ros.core.plant import StickSlipPlant

    sup, clock, logs = supervisor(identify_duration=8.0, identify_segments=2, identify_excitations=2)
    plant = StickSlipPlant(ArmParams(), PAPER_START)
    sup.on_state(0.0, plant.x)
    ok, msg = sup.begin_identify()
    assert ok and "2 excitations of 8 s" in msg
    _excite(sup, clock, plant, until=lambda s: "excitation 1 of 2 done" not in str(logs))
    # The second starts at once, its progress counted after the first's.
    assert sup.phase is Phase.IDENTIFYING
    _excite(sup, clock, plant, steps=10)
    assert format_status(sup.snapshot())[1].startswith("IDENTIFYING segment 3 of 4")
    _excite(sup, clock, plant, until=lambda s: s.phase is Phase.IDENTIFYING)
    job = sup.take_fit_job()
    assert sup.phase is Phase.FITTING and job is not None and len(job.recordings) == 2
    first, second = job.recordings
    for rec in job.recordings:
        assert rec.t[-1] - rec.t[0] == pytest.approx(8.0, abs=0.01) and np.max(np.abs(rec.tau)) > 0.5
    assert 0.0 < second.t[0] - first.t[-1] <= 0.0041  # the next state after the first's last
    assert not np.array_equal(first.tau, second.tau[:len(first.tau)])  # other phases
