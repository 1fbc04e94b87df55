import math
from pathlib import Path

import pytest

from underact2r_ros.config import files, nodes, table
from underact2r_ros.core.model import ArmParams
from underact2r_ros.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent


def write(tmp_path, text):
    p = tmp_path / "p.yaml"
    p.write_text(text)
    return str(p)


def test_shipped_file_holds_the_papers_values():
    plant, ctrl = files.load_params_file(str(ROOT / "config" / "params.yaml"))
    paper = ArmParams()
    assert plant.arm == paper and ctrl.arm == paper
    assert ctrl.settings.law == "paper" and ctrl.settings.margin == 0.01 and ctrl.settings.deadband == 0.01
    assert plant.initial_positions == pytest.approx((0.6283185307179586, 0.7853981633974483))


def test_shipped_file_sets_every_parameter():
    sections = files.read_sections(str(ROOT / "config" / "params.yaml"))
    for node, specs in table.SPECS.items():
        missing = {s.name for s in specs} - set(sections[node]) - {"m1", "m2", "r1", "r2", "I1", "I2"}
        assert not missing, f"{node} lacks {sorted(missing)}"


@pytest.mark.parametrize(
    "body,field,words",
    [
        ("underact2r_controller:\n  ros__parameters:\n    F2: -0.1\n", "F2", "(0.0, inf]"),
        ("underact2r_controller:\n  ros__parameters:\n    c1: 1\n", "c1", "write 1.0"),
        ("underact2r_controller:\n  ros__parameters:\n    law: pid\n", "law", "'paper', 'bhat_bernstein'"),
        ("underact2r_controller:\n  ros__parameters:\n    c4: 1.0\n", "c4", "not a parameter"),
        ("underact2r_controller:\n  ros__parameters:\n    margin: 0.2\n", "margin", "F2=0.116"),
        ("underact2r_controller:\n  ros__parameters:\n    c2: 0.3\n", "c2", "c2 > c3"),
        ("underact2r_plant:\n  ros__parameters:\n    publish_rate: 300.0\n", "publish_rate", "whole multiple"),
        ("underact2r_plant:\n  ros__parameters:\n    initial_positions: [0.0]\n", "initial_positions", "2"),
        ("underact2r_plant:\n  ros__parameters:\n    step_mode: fast\n", "step_mode", "lockstep"),
        ("other_node:\n  ros__parameters: {}\n", "other_node", "unknown section"),
        ("underact2r_plant: [1, 2]\n", "underact2r_plant.ros__parameters", "missing"),
        ("a: [\n", "params_file", "not valid YAML"),
    ],
)
def test_bad_file_is_rejected_naming_the_field(tmp_path, body, field, words):
    with pytest.raises(ConfigError) as exc:
        files.load_params_file(write(tmp_path, body))
    assert exc.value.field == field
    assert words in str(exc.value)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        files.load_params_file(str(tmp_path / "nope.yaml"))


def test_physical_inertia_source(tmp_path):
    body = (
        "underact2r_plant:\n  ros__parameters:\n    inertia_source: physical\n"
        "    m1: 2.0\n    m2: 1.5\n    r1: 0.2\n    r2: 0.25\n    I1: 0.01\n    I2: 0.08\n    l1: 0.4\n"
    )
    plant, _ = files.load_params_file(write(tmp_path, body))
    assert plant.arm.c3 == pytest.approx(1.5 * 0.4 * 0.25)
    with pytest.raises(ConfigError) as exc:
        files.load_params_file(write(tmp_path, body.replace("m2: 1.5", "m2: 0.0")))
    assert exc.value.field == "m2"


def test_wildcard_section_applies_to_both_nodes(tmp_path):
    body = "/**:\n  ros__parameters:\n    F2: 0.2\n    law: bhat_bernstein\n"
    plant, ctrl = files.load_params_file(write(tmp_path, body))
    assert plant.arm.F2 == 0.2 and ctrl.arm.F2 == 0.2 and ctrl.settings.law == "bhat_bernstein"


def test_defaults_round_trip_through_yaml(tmp_path):
    plant, ctrl = files.load_params_file(write(tmp_path, files.dump_defaults()))
    assert plant == nodes.plant_config() and ctrl == nodes.controller_config()


def test_recommended_stacks_on_params_and_holds_only_its_changes():
    import dataclasses

    from underact2r_ros.config.files import read_sections

    root = Path(__file__).resolve().parent.parent / "config"
    load_params_file = files.load_params_file
    base_plant, base = load_params_file(str(root / "params.yaml"))
    plant, rec = load_params_file([str(root / "params.yaml"), str(root / "recommended.yaml")])
    changed = {f.name for f in dataclasses.fields(rec.settings)
               if getattr(rec.settings, f.name) != getattr(base.settings, f.name)}
    # Every key the file sets changes something, and nothing else differs from params.yaml.
    assert changed == set(read_sections(str(root / "recommended.yaml"))["underact2r_controller"])
    assert plant == base_plant and rec.arm == base.arm
    assert load_params_file(str(root / "recommended.yaml"))[1] == rec  # alone: the same (defaults are params.yaml)


def test_later_files_win_key_by_key(tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text("underact2r_controller:\n  ros__parameters:\n    gain: 2.0\n    margin: 0.02\n")
    b.write_text("underact2r_controller:\n  ros__parameters:\n    gain: 3.0\n")
    _, c = files.load_params_file([str(a), str(b)])
    assert (c.settings.gain, c.settings.margin) == (3.0, 0.02)


def test_effort_limit_is_bounded_and_any_finite_command_leaves_the_plant_stepping():
    # A 1e308 limit was accepted, and a 1e308 command then overflowed the dynamics (math domain error).
    from underact2r_ros.node_logic.driver import PlantDriver

    for node_config in (nodes.plant_config, nodes.controller_config):
        with pytest.raises(ConfigError, match=r"effort_limit: must be in \(0.0, 1000.0\]"):
            node_config({"effort_limit": 1e308})
    d = PlantDriver(nodes.plant_config({"effort_limit": 1000.0}))
    for tau in (1e308, -1e308, 5e-324):
        assert d.command([tau]) is None
        d.advance(1)
        assert all(math.isfinite(v) for v in d.plant.x)
    assert d.counters.clamped == 2 and d.applied == 5e-324


def _params(tmp_path, body: str, name: str = "p.yaml"):
    p = tmp_path / name
    p.write_text(body)
    return str(p)


@pytest.mark.parametrize("text, value", [("1e-4", 1e-4), ("1.0e1", 10.0), ("1.0e308", 1e308), ("-2.5E-3", -2.5e-3)])
def test_numbers_rcl_reads_as_doubles_are_doubles(tmp_path, text, value):
    # PyYAML's YAML 1.1 rules read these as strings; rcl's parser (strtod) reads them as doubles.
    path = _params(tmp_path, f"underact2r_controller:\n  ros__parameters:\n    rest_velocity: {text}\n")
    assert files.read_sections(path)["underact2r_controller"]["rest_velocity"] == value


def test_integers_stay_integers_and_strings_strings(tmp_path):
    path = _params(tmp_path, "underact2r_controller:\n  ros__parameters:\n    max_recoveries: 2\n    law: paper\n"
                             "    frame_id: '1e5'\n")
    got = files.read_sections(path)["underact2r_controller"]
    assert got["max_recoveries"] == 2 and isinstance(got["max_recoveries"], int)
    assert got["law"] == "paper" and got["frame_id"] == "1e5"


def test_a_duplicate_key_is_refused_with_its_name(tmp_path):
    path = _params(tmp_path, "underact2r_controller:\n  ros__parameters:\n    margin: 0.01\n    margin: 0.02\n")
    with pytest.raises(ConfigError, match=r"^margin: appears twice .*\(line 4, column 5\)"):
        files.read_sections(path)


def test_anchors_and_aliases_are_refused_as_rcl_refuses_them(tmp_path):
    body = "underact2r_controller:\n  ros__parameters:\n    margin: &m 0.01\n    deadband: *m\n"
    with pytest.raises(ConfigError, match="anchor or alias"):
        files.read_sections(_params(tmp_path, body))


def test_deep_nesting_and_huge_files_are_refused_quickly(tmp_path):
    import time

    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match="nested deeper than 32"):
        files.read_sections(_params(tmp_path, "a: " + "[" * 100_000 + "]" * 100_000 + "\n", "deep.yaml"))
    with pytest.raises(ConfigError, match=r"bytes; at most 1048576 are read"):
        files.read_sections(_params(tmp_path, "x: " + "y" * (2 << 20) + "\n", "big.yaml"))
    assert time.perf_counter() - t0 < 30.0  # not minutes (a 50 MB file once parsed for 12)


def test_long_strings_and_echoed_values_are_bounded():
    with pytest.raises(ConfigError, match="frame_id: must be at most 256 characters, got 50000000"):
        nodes.plant_config({"frame_id": "x" * 50_000_000})
    with pytest.raises(ConfigError) as exc:
        nodes.controller_config({"law": "z" * 1_000_000})
    assert len(str(exc.value)) <= 2000


def test_a_misspelt_key_suggests_the_name_meant(tmp_path):
    path = _params(tmp_path, "underact2r_controller:\n  ros__parameters:\n    f2: 0.1\n")
    with pytest.raises(ConfigError, match=r"f2: is not a parameter of underact2r_controller \(did you mean F2\?\)"):
        files.load_params_file(path)


@pytest.mark.parametrize("override, words", [("c1:=[", "not valid YAML"), ("c1:=abc", "c1: must be a float"),
                                             ("effort_limit:=1e308", r"effort_limit: must be in \(0.0, 1000.0\]"),
                                             ("gian:=2.0", r"did you mean gain\?")])
def test_bad_p_values_are_refused_before_rcl_sees_them(override, words):
    from underact2r_ros.ros.args import check_ros_args

    with pytest.raises(ConfigError, match=words):
        check_ros_args(["--ros-args", "-p", override], ("underact2r_controller",))


def test_a_params_file_outside_ros_args_is_refused_with_the_hint():
    # `plant_sim --params-file X` ran on defaults without a word: rcl reads only what follows --ros-args.
    from underact2r_ros.ros.args import check_ros_args

    with pytest.raises(ConfigError, match=r"--params-file: is a ROS argument: write --ros-args --params-file"):
        check_ros_args(["--params-file", "x.yaml"], ("underact2r_plant",))
