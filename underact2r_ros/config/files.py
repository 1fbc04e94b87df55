"""ROS 2 params files: read one, stack several (later files win, as ROS stacks repeated --params-file),
and load both nodes' configurations from them. Raises ConfigError naming the problem.

The file is a ROS 2 params file::

    underact2r_plant:
      ros__parameters: {...}
    underact2r_controller:
      ros__parameters: {...}
"""

from __future__ import annotations

from typing import Any

import yaml

from underact2r_ros.config import yaml_text
from underact2r_ros.config.nodes import ControllerConfig, PlantConfig, controller_config, plant_config
from underact2r_ros.config.table import CONTROLLER_NODE, PLANT_NODE, SPECS, defaults
from underact2r_ros.errors import ConfigError


def node_of(key: str) -> str:
    """The node a params-file section is for: its last name ('/arm1/underact2r_plant' → 'underact2r_plant');
    '**' for wildcards ('/**', '/arm1/**')."""
    return str(key).strip("/").split("/")[-1]


def read_sections(path: str) -> dict[str, dict[str, Any]]:
    """The ros__parameters of each of our nodes in a ROS 2 params file.

    Keys may be the node name with any namespace ('underact2r_plant', '/arm1/underact2r_plant')
    or a wildcard ('/**', '/arm1/**'), which applies to both nodes (node-specific keys win;
    a wildcard key neither node knows is an error). Raises ConfigError naming the problem.
    """
    doc = yaml_text.load(path)
    if doc is None:
        doc = {}
    if not isinstance(doc, dict):
        raise ConfigError("params_file", f"{path!r} must map node names to ros__parameters")
    out: dict[str, dict[str, Any]] = {PLANT_NODE: {}, CONTROLLER_NODE: {}}
    order = sorted(doc, key=lambda k: 0 if node_of(k) == "**" else 1)
    for key in order:
        name = node_of(key)
        if name not in ("**", PLANT_NODE, CONTROLLER_NODE):
            raise ConfigError(str(key), f"unknown section in {path!r}; expected {PLANT_NODE}, {CONTROLLER_NODE} "
                                        f"or /** (optionally under a namespace)")
        body = doc[key]
        if not isinstance(body, dict) or not isinstance(body.get("ros__parameters"), dict):
            raise ConfigError(f"{key}.ros__parameters", "missing or not a mapping")
        vals = dict(body["ros__parameters"])
        if name == "**":
            known = {s.name for node in SPECS for s in SPECS[node]}
            for k in vals:
                if k not in known:
                    raise ConfigError(str(k), f"in section {key!r} of {path!r} is not a parameter of "
                                              f"{PLANT_NODE} or {CONTROLLER_NODE} (known: {', '.join(sorted(known))})")
            for node in SPECS:
                node_known = {s.name for s in SPECS[node]}
                out[node].update({k: v for k, v in vals.items() if k in node_known})
        else:
            out[name].update(vals)
    return out


def read_stack(paths: list[str]) -> dict[str, dict[str, Any]]:
    """Several params files, later ones overriding earlier ones key by key (as ROS stacks
    repeated --params-file)."""
    out: dict[str, dict[str, Any]] = {PLANT_NODE: {}, CONTROLLER_NODE: {}}
    for p in paths:
        for node, vals in read_sections(p).items():
            out[node].update(vals)
    return out


def load_params_file(path: str | list[str] | None) -> tuple[PlantConfig, ControllerConfig]:
    """Read and validate both sections of one params file or a stack of them (None → built-in defaults)."""
    paths = [path] if isinstance(path, str) else list(path or [])
    sections = read_stack(paths)
    return plant_config(sections[PLANT_NODE]), controller_config(sections[CONTROLLER_NODE])


def dump_defaults() -> str:
    """A params file holding every default, floats written with a decimal point."""
    doc = {node: {"ros__parameters": defaults(node)} for node in (PLANT_NODE, CONTROLLER_NODE)}
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)
