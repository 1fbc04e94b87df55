"""A URDF of the arm, built from its parameters (ROS-free; the plant node publishes it, recordings carry it).

Two continuous joints about z in the base frame: ``joint1`` (active, effort
command interface) and ``joint2`` (passive: state interfaces only, its Coulomb
and viscous friction in <dynamics>). Link visuals are boxes along each link;
the tool frame sits at the end of link 2. Lengths in m, friction in N·m and N·m·s/rad.

Each link has an ``<inertial>`` consistent with c1, c2, c3, so that the URDF can go into a physics
simulator and give the same M(q):  c1 = m1 r1² + m2 l1² + I1,  c2 = m2 r2² + I2,  c3 = m2 l1 r2.
With ``inertia_source: physical`` the masses, centres of mass and inertias given are used. Otherwise three
numbers cannot fix six, and the URDF says what it assumed: link 2's centre of mass at mid-link (or where
c1 and c2 leave room for positive m1 and I2), link 1 a uniform rod (centre of mass at mid-link, I1 = m1 l1²/12).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.native import picklable

_SECTION = 0.02  # m: the square section of the link boxes (visual, and the inertia across the link)


@dataclass(frozen=True)
class LinkInertia:
    """mass kg, centre of mass m from the link's joint along the link, inertia kg·m² about the centre of mass (z)."""

    mass: float
    com: float
    izz: float


def inertials(arm: ArmParams, physical: tuple[float, float, float, float, float, float] | None = None
              ) -> tuple[LinkInertia, LinkInertia, str]:
    """(link 1, link 2, what was assumed: "" when physical = (m1, r1, I1, m2, r2, I2) is given)."""
    if physical is not None:
        m1, r1, i1, m2, r2, i2 = physical
        return LinkInertia(m1, r1, i1), LinkInertia(m2, r2, i2), ""
    # m1 > 0 needs c1 > m2 l1^2 = c3 l1 / r2, I2 > 0 needs c2 > m2 r2^2 = c3 r2 / l1: r2 in (c3 l1/c1, c2 l1/c3),
    # an interval that c1 c2 > c3^2 (ArmParams' own rule) never leaves empty. Mid-link when inside it.
    lo, hi = arm.c3 * arm.l1 / arm.c1, arm.c2 * arm.l1 / arm.c3
    r2 = min(max(arm.l2 / 2.0, lo + 0.1 * (hi - lo)), hi - 0.1 * (hi - lo))
    m2 = arm.c3 / (arm.l1 * r2)
    rest = arm.c1 - m2 * arm.l1 ** 2  # = m1 r1^2 + I1 = m1 l1^2 / 3 for a uniform rod
    assumed = (f"assumed (no masses given): link 2's centre of mass at {r2!r} m, link 1 a uniform rod; "
               "c1, c2, c3 are exact")
    m1 = rest / (arm.l1 ** 2 / 3.0)
    return (LinkInertia(m1, arm.l1 / 2.0, m1 * arm.l1 ** 2 / 12.0),
            LinkInertia(m2, r2, arm.c2 - m2 * r2 ** 2), assumed)


def _inertial(i: LinkInertia) -> str:
    across = i.mass * 2.0 * _SECTION ** 2 / 12.0  # about the link's own axis: a square rod
    return (f'    <inertial>\n'
            f'      <origin xyz="{i.com!r} 0 0" rpy="0 0 0"/>\n'
            f'      <mass value="{i.mass!r}"/>\n'
            f'      <inertia ixx="{across!r}" ixy="0" ixz="0" iyy="{i.izz!r}" iyz="0" izz="{i.izz!r}"/>\n'
            f'    </inertial>\n')


def arm_urdf(arm: ArmParams, joint_names: Sequence[str], base_frame: str = "base_link",
             name: str = "underact2r_arm", *,
             physical: tuple[float, float, float, float, float, float] | None = None) -> str:
    """The URDF text. joint_names = (active, passive); physical = (m1, r1, I1, m2, r2, I2) when known."""
    j1, j2 = (quoteattr(n) for n in joint_names)
    base = quoteattr(base_frame)
    in1, in2, assumed = inertials(arm, physical)

    def link(link_name: str, length: float, rgba: str, inertia: LinkInertia) -> str:
        return (f'  <link name="{link_name}">\n'
                f'    <visual>\n'
                f'      <origin xyz="{length / 2!r} 0 0" rpy="0 0 0"/>\n'
                f'      <geometry><box size="{length!r} {_SECTION} {_SECTION}"/></geometry>\n'
                f'      <material name="{link_name}_colour"><color rgba="{rgba}"/></material>\n'
                f'    </visual>\n'
                + _inertial(inertia) +
                '  </link>\n')

    return (
        f'<?xml version="1.0"?>\n'
        f'<!-- 2R horizontal arm; {joint_names[1]} is passive (no actuator), braked by its own static friction. -->\n'
        + (f'<!-- inertials {assumed} -->\n' if assumed else '')
        + f'<robot name={quoteattr(name)}>\n'
        f'  <link name={base}/>\n'
        + link("link1", arm.l1, "0.2 0.4 0.8 1", in1)
        + link("link2", arm.l2, "0.9 0.5 0.1 1", in2)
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


picklable(LinkInertia)
