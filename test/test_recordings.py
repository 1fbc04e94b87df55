"""rosbag2 recordings in and out (ROS-free: rosbags writes and reads them; mcap + mcap-ros2-support, an independent
reader, checks what simulate --bag writes)."""

import glob
import json
import math

import numpy as np
import pytest

from underact2r_ros.cli.bag_read import choose_topics, read_bag
from underact2r_ros.cli.bag_write import MARKER_PERIOD, _Messages
from underact2r_ros.cli.identify import main as identify_main
from underact2r_ros.cli.simulate import main as simulate_main
from underact2r_ros.config.files import read_sections
from underact2r_ros.control.monitors import LockstepGate
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.core.sensors import Sensor, SensorModel
from underact2r_ros.identification.excitation import Excitation, ExcitationSettings, experiment
from underact2r_ros.identification.recording import Recording

NAMES = ("joint1", "joint2")


def read_mcap(folder):
    """Every message of the bag through the mcap library's own ROS 2 decoder: (topic, type, log ns, message)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (path,) = glob.glob(f"{folder}/*.mcap")
    with open(path, "rb") as f:
        return [(ch.topic, sc.name, m.log_time, msg) for sc, ch, m, msg in
                make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]


def test_simulate_bag_holds_the_run_with_the_nodes_message_types(tmp_path, capsys):
    bag, js, csv = tmp_path / "run", tmp_path / "run.json", tmp_path / "run.csv"
    assert simulate_main(["--rate", "250", "--bag", str(bag), "--json", str(js), "--csv", str(csv)]) == 0
    doc = json.loads(js.read_text())
    rows = np.genfromtxt(csv, delimiter=",", names=True, dtype=None, encoding="utf-8")
    msgs = read_mcap(bag)
    by = {}
    for topic, kind, log, msg in msgs:
        by.setdefault((topic, kind), []).append((log, msg))
    assert set(by) == {("/joint_states", "sensor_msgs/msg/JointState"),
                       ("/effort_controller/commands", "std_msgs/msg/Float64MultiArray"),
                       ("/underact2r_controller/status", "diagnostic_msgs/msg/DiagnosticStatus"),
                       ("/robot_description", "std_msgs/msg/String"),
                       ("/underact2r_plant/markers", "visualization_msgs/msg/MarkerArray"),
                       ("/underact2r_plant/end_effector", "geometry_msgs/msg/PointStamped")}
    states = by[("/joint_states", "sensor_msgs/msg/JointState")]
    commands = by[("/effort_controller/commands", "std_msgs/msg/Float64MultiArray")]
    # One state and one command per control period, stamped in simulation time from 0.
    assert len(states) == len(commands) == len(rows)
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in states])
    assert stamps[0] == 0.0 and np.allclose(stamps, rows["t"] - rows["t"][0], atol=1e-9)
    assert all(log == round(s * 1e9) for (log, _), s in zip(states, stamps, strict=True))
    # The final state is --json's, to the bit; each command answers its state and is the CSV's torque.
    last = states[-1][1]
    fs = doc["final_state"]
    assert list(last.position) == [fs["q1"], fs["q2"]] and list(last.velocity) == [fs["dq1"], fs["dq2"]]
    assert list(last.name) == list(NAMES) and last.header.frame_id == "base_link"
    for (_, c), (_, s) in zip(commands, states, strict=True):
        stamp = s.header.stamp.sec * 1_000_000_000 + s.header.stamp.nanosec
        assert LockstepGate.answers_of([d.label for d in c.layout.dim]) == stamp
    assert [c.data[0] for _, c in commands] == list(rows["tau"])
    # A status at each stage change, then DONE with the outcome.
    status = [m for _, m in by[("/underact2r_controller/status", "diagnostic_msgs/msg/DiagnosticStatus")]]
    changes = [s for k, s in enumerate(rows["stage"]) if (k == 0 or s != rows["stage"][k - 1]) and s != "DONE"]
    assert [s.message for s in status] == [f"RUNNING {s}" for s in changes] + ["DONE"]
    end = {kv.key: kv.value for kv in status[-1].values}
    assert json.loads(end["outcome_json"]) == doc
    # The arm's markers at the plant's 10 Hz, the elbow green while stuck, and the URDF once.
    markers = by[("/underact2r_plant/markers", "visualization_msgs/msg/MarkerArray")]
    assert len(markers) == pytest.approx(stamps[-1] / MARKER_PERIOD + 1, abs=2)
    elbow = markers[-1][1].markers[2]
    assert (elbow.color.g, elbow.color.r) == (pytest.approx(0.8), pytest.approx(0.1))  # at rest: stuck
    (desc,) = by[("/robot_description", "std_msgs/msg/String")]
    assert "<inertial>" in desc[1].data and "joint2" in desc[1].data
    assert f"{len(msgs)} messages" in capsys.readouterr().out


def test_simulate_bag_refuses_an_existing_folder_before_running(tmp_path, capsys):
    (tmp_path / "taken").mkdir()
    assert simulate_main(["--bag", str(tmp_path / "taken")]) == 2
    err = capsys.readouterr().err
    assert "--bag" in err and "exists" in err and len(err.strip().splitlines()) == 1


def test_an_open_loop_run_is_recorded_too(tmp_path):
    prof = tmp_path / "tau.csv"
    prof.write_text("t,tau\n0,0.5\n0.5,-0.5\n1.0,0\n")
    assert simulate_main(["--torque-csv", str(prof), "--bag", str(tmp_path / "ol"), "--json",
                          str(tmp_path / "ol.json")]) == 0
    msgs = read_mcap(tmp_path / "ol")
    states = [m for topic, _, _, m in msgs if topic == "/joint_states"]
    fs = json.loads((tmp_path / "ol.json").read_text())["final_state"]
    assert len(states) == 3 and list(states[-1].position) == [fs["q1"], fs["q2"]]


# ---------------------------------------------------------------- identify --bag
@pytest.fixture(scope="module")
def excitation() -> Recording:
    enc = SensorModel((16384, 16384), (0.0, 0.0), "difference")
    s = ExcitationSettings(duration=25.0, segments=4)
    return experiment(StickSlipPlant(ArmParams(c1=0.8, F2=0.1), (0.3, 0.5)), Excitation(s, ArmParams()), 250.0,
                      Sensor(enc, 1))


def write_bag(path, rec: Recording, *, labelled=True, storage="mcap", namespace="", t0_ns=1_700_000_000_000_000_000,
              lateness=None, extra_device=False):
    """rec as a rosbag2 recording, as rosbag2 writes it: JointStates and effort commands, CDR. Labelled commands
    name the state they answer (this project's controller); unlabelled ones are logged `lateness` (s, per period)
    after their state (any other controller)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    m = _Messages()
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        cs = w.add_connection(f"{namespace}/joint_states", "sensor_msgs/msg/JointState", typestore=m.store)
        cc = w.add_connection(f"{namespace}/effort_controller/commands", "std_msgs/msg/Float64MultiArray",
                              typestore=m.store)
        for k in range(len(rec.t)):
            ns = t0_ns + round(float(rec.t[k]) * 1e9)
            x = [float(rec.q[k, 0]), float(rec.q[k, 1]), math.nan, math.nan]
            w.write(cs, ns, m.store.serialize_cdr(m.joint_state(ns, x, 0.0, NAMES, "base_link"), cs.msgtype))
            if extra_device:
                other = m.joint_state(ns, [0.0, 0.0, 0.0, 0.0], 0.0, ("gripper", "wrist"), "base_link")
                w.write(cs, ns, m.store.serialize_cdr(other, cs.msgtype))
            late = 0 if lateness is None else round(lateness[k] * 1e9)
            cmd = m.command(float(rec.tau[k]), ns if labelled else None)
            if not labelled:
                cmd.layout.dim = []
            w.write(cc, ns + late, m.store.serialize_cdr(cmd, cc.msgtype))


def test_a_bag_reads_back_as_the_recording_it_holds(tmp_path, excitation):
    rec = excitation
    write_bag(tmp_path / "b", rec)
    got = read_bag(str(tmp_path / "b"), NAMES, margin=1e9)
    assert got.labelled and got.segments >= 4
    assert np.allclose(got.recording.t, rec.t - rec.t[0], atol=1e-9)
    assert np.array_equal(got.recording.tau, rec.tau) and np.array_equal(got.recording.q, rec.q)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_unlabelled_commands_pair_by_log_time_in_either_storage(tmp_path, excitation, storage):
    # Another controller's commands carry no label: each is logged 0.1 to 0.9 of a period after its state.
    rec = excitation
    late = np.random.default_rng(3).uniform(0.1, 0.9, len(rec.t)) * float(np.median(np.diff(rec.t)))
    write_bag(tmp_path / "b", rec, labelled=False, storage=storage, lateness=late, namespace="/arm1",
              extra_device=True)
    got = read_bag(str(tmp_path / "b"), NAMES, margin=1e9)
    assert not got.labelled and got.states_topic == "/arm1/joint_states"
    assert np.array_equal(got.recording.tau, rec.tau) and np.array_equal(got.recording.q, rec.q)


def test_identify_from_a_bag_equals_identify_from_the_same_data_as_csv(tmp_path, excitation, capsys):
    write_bag(tmp_path / "b", excitation)
    out_bag, out_csv, csv = tmp_path / "bag.yaml", tmp_path / "csv.yaml", tmp_path / "rec.csv"
    assert identify_main(["--bag", str(tmp_path / "b"), "--out", str(out_bag), "--record-csv", str(csv)]) == 0
    assert "paired by the states they answer" in capsys.readouterr().out
    assert identify_main(["--csv", str(csv), "--out", str(out_csv)]) == 0
    assert read_sections(str(out_bag)) == read_sections(str(out_csv))
    ident = read_sections(str(out_bag))["underact2r_controller"]
    assert ident["c1"] == pytest.approx(0.8, rel=0.03) and ident["F2"] == pytest.approx(0.1, rel=0.05)


def test_topics_are_found_in_one_namespace_or_named():
    two = {"/a/joint_states": "sensor_msgs/msg/JointState", "/b/joint_states": "sensor_msgs/msg/JointState",
           "/a/effort_controller/commands": "std_msgs/msg/Float64MultiArray",
           "/b/effort_controller/commands": "std_msgs/msg/Float64MultiArray"}
    from underact2r_ros.errors import ConfigError

    with pytest.raises(ConfigError, match="--states-topic"):
        choose_topics(two, None, None)
    assert choose_topics(two, "/b/joint_states", "/b/effort_controller/commands") == (
        "/b/joint_states", "/b/effort_controller/commands")
    with pytest.raises(ConfigError, match="no topic '/c/joint_states'"):
        choose_topics(two, "/c/joint_states", None)
    with pytest.raises(ConfigError, match="not sensor_msgs/msg/JointState"):
        choose_topics(two, "/a/effort_controller/commands", None)


def test_bad_bags_are_one_line_and_exit_2(tmp_path, excitation, capsys):
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "metadata.yaml").write_text("not: a bag\n")
    quiet = Recording(excitation.t, np.zeros_like(excitation.tau), excitation.q)
    write_bag(tmp_path / "quiet", quiet)
    cases = [([str(tmp_path / "missing")], "does not exist"), ([str(junk)], "cannot read"),
             ([str(tmp_path / "quiet")], "every command"),
             ([str(tmp_path / "quiet"), "--states-topic", "/nope"], "no topic '/nope'")]
    for extra, words in cases:
        assert identify_main(["--bag", *extra]) == 2
        err = capsys.readouterr().err
        assert words in err and len(err.strip().splitlines()) == 1, err
    assert identify_main(["--csv", "x.csv", "--bag", "y"]) == 2
    assert identify_main(["--validate-bag", "y"]) == 2
