"""A node process's command line, read and checked before ROS starts: --ros-args sections, params
files (validated as the nodes will read them) and -p overrides."""

from __future__ import annotations

from dataclasses import dataclass

from underact2r_ros.config import yaml_text
from underact2r_ros.config.files import node_of, read_sections, read_stack
from underact2r_ros.config.nodes import controller_config, plant_config
from underact2r_ros.config.table import CONTROLLER_NODE, PLANT_NODE, SPECS, suggest
from underact2r_ros.errors import ConfigError


@dataclass(frozen=True)
class RosArgs:
    """What a node's command line asks for: --help, params files and -p overrides (name -> text)."""

    help: bool
    params_files: tuple[str, ...]
    overrides: tuple[tuple[str, str], ...]


# ROS arguments that take a value, besides the ones read here.
_ROS_VALUE_FLAGS = ("-r", "--remap", "-e", "--enclave", "--log-level", "--log-config-file")


def parse_ros_args(argv: list[str]) -> RosArgs:
    """Read the arguments a node gets (``--ros-args ... [--]`` sections and plain ones).

    Raises ConfigError for a flag missing its value or a malformed -p.
    """
    help_ = False
    files: list[str] = []
    overrides: list[tuple[str, str]] = []
    ros = False
    it = iter(argv)
    for a in it:
        if a == "--ros-args":
            ros = True
        elif a == "--" and ros:
            ros = False
        elif not ros:
            if a in ("--params-file", "-p", "--param"):
                # Outside --ros-args rcl ignores it, and the node would run on defaults without a word.
                raise ConfigError(a, f"is a ROS argument: write --ros-args {a} ... (it was outside --ros-args, "
                                     "where it would be ignored)")
            help_ = help_ or a in ("-h", "--help")
        elif a == "--params-file":
            f = next(it, None)
            if f is None:
                raise ConfigError("--params-file", "needs a file path")
            files.append(f)
        elif a in ("-p", "--param"):
            kv = next(it, None)
            if kv is None or ":=" not in kv:
                raise ConfigError(a, f"needs name:=value, got {kv!r}")
            name, value = kv.split(":=", 1)
            overrides.append((name, value))
        elif a in _ROS_VALUE_FLAGS:
            next(it, None)
    return RosArgs(help_, tuple(files), tuple(overrides))


def check_ros_args(argv: list[str], nodes: tuple[str, ...]) -> tuple[RosArgs, list[str]]:
    """Validate a node process's arguments before ROS starts: every params file (stacked, both
    sections, unknown keys and sections are errors) and every -p name (it must belong to one of
    ``nodes``). Returns the parsed arguments and warnings. Raises ConfigError naming the problem.
    """
    args = parse_ros_args(argv)
    warnings = []
    sections = read_stack(list(args.params_files))
    for f in args.params_files:
        if not any(read_sections(f).values()):
            warnings.append(f"params file {f!r} sets no parameter of {' or '.join(nodes)}: running on defaults")
    for name, text in args.overrides:
        # "-p node:name:=value" is for that node only (rcl's syntax); "-p name:=value" for every node.
        target, _, pname = name.rpartition(":")
        targets = [n for n in nodes if not target or node_of(target) == n]
        if target and not targets:
            continue  # another node's parameter
        if pname in ROS_OWN_PARAMS:
            continue
        known = {s.name for n in targets for s in SPECS[n]}
        if pname not in known:
            raise ConfigError(pname, f"(-p) is not a parameter of {' or '.join(targets)}{suggest(pname, known)} "
                                     f"(known: {', '.join(sorted(known))})")
        # rcl parses the value as YAML and then the node checks it: both before anything starts.
        value = yaml_text.parse(text, f"the value {text!r}", pname)
        for n in targets:
            if any(s.name == pname for s in SPECS[n]):
                sections[n][pname] = value
    plant_config(sections[PLANT_NODE])
    controller_config(sections[CONTROLLER_NODE])
    return args, warnings


# Parameters every rclpy node may be given, that are not ours to check.
ROS_OWN_PARAMS = frozenset({"use_sim_time", "start_type_description_service"})
