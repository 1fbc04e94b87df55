"""A URDF of the arm, built from its parameters (ROS-free; the plant node publishes it).

Two continuous joints about z in the base frame: ``joint1`` (active, effort
command interface) and ``joint2`` (passive: state interfaces only, its Coulomb
and viscous friction in <dynamics>). Link visuals are boxes along each link;
the tool frame sits at the end of link 2. Lengths in m, friction in N·m and N·m·s/rad.
"""

from __future__ import annotations

from collections.abc import Sequence
from xml.sax.saxutils import quoteattr

from underact2r_ros.core.model import ArmParams


def arm_urdf(arm: ArmParams, joint_names: Sequence[str], base_frame: str = "base_link",
             name: str = "underact2r_arm") -> str:
    """The URDF text. joint_names = (active, passive)."""
    j1, j2 = (quoteattr(n) for n in joint_names)
    base = quoteattr(base_frame)

    def link(link_name: str, length: float, rgba: str) -> str:
        return (f'  <link name="{link_name}">\n'
                f'    <visual>\n'
                f'      <origin xyz="{length / 2!r} 0 0" rpy="0 0 0"/>\n'
                f'      <geometry><box size="{length!r} 0.02 0.02"/></geometry>\n'
                f'      <material name="{link_name}_colour"><color rgba="{rgba}"/></material>\n'
                f'    </visual>\n'
                f'  </link>\n')

    return (
        f'<?xml version="1.0"?>\n'
        f'<!-- 2R horizontal arm; {joint_names[1]} is passive (no actuator), braked by its own static friction. -->\n'
        f'<robot name={quoteattr(name)}>\n'
        f'  <link name={base}/>\n'
        + link("link1", arm.l1, "0.2 0.4 0.8 1")
        + link("link2", arm.l2, "0.9 0.5 0.1 1")
        + '  <link name="tool0"/>\n'
        f'  <joint name={j1} type="continuous">\n'
        f'    <parent link={base}/><child link="link1"/>\n'
        f'    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>\n'
        f'    <dynamics damping="{arm.b1!r}" friction="{arm.F1!r}"/>\n'
        f'  </joint>\n'
        f'  <joint name={j2} type="continuous">\n'
        f'    <parent link="link1"/><child link="link2"/>\n'
        f'    <origin xyz="{arm.l1!r} 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>\n'
        f'    <dynamics damping="{arm.b2!r}" friction="{arm.F2!r}"/>\n'
        f'  </joint>\n'
        f'  <joint name="tool0_joint" type="fixed">\n'
        f'    <parent link="link2"/><child link="tool0"/>\n'
        f'    <origin xyz="{arm.l2!r} 0 0" rpy="0 0 0"/>\n'
        f'  </joint>\n'
        f'  <ros2_control name={quoteattr(name)} type="system">\n'
        f'    <joint name={j1}>\n'
        f'      <command_interface name="effort"/>\n'
        f'      <state_interface name="position"/><state_interface name="velocity"/>'
        f'<state_interface name="effort"/>\n'
        f'    </joint>\n'
        f'    <!-- passive joint: no command interface -->\n'
        f'    <joint name={j2}>\n'
        f'      <state_interface name="position"/><state_interface name="velocity"/>\n'
        f'    </joint>\n'
        f'  </ros2_control>\n'
        f'</robot>\n'
    )
