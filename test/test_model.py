import math

import pytest

from underact2r_ros.core.model import ArmParams, bias, forward_kinematics, inverse_kinematics, mass_matrix, wrap_angle
from underact2r_ros.errors import ConfigError


@pytest.mark.parametrize(
    "field,value,words",
    [
        ("c1", -1.0, "> 0"),
        ("c3", 0.0, "> 0"),
        ("F2", -0.1, ">= 0"),
        ("b1", float("nan"), "finite"),
        ("l2", 0.0, "> 0"),
        ("c1", 0.1, "positive definite"),  # c1 c2 = 0.032 < c3^2 = 0.099: M indefinite at q2 = 0
    ],
)
def test_validation_names_field_and_range(field, value, words):
    with pytest.raises(ConfigError) as exc:
        ArmParams().replace(**{field: value})
    assert exc.value.field == field
    assert words in str(exc.value)


def test_any_physical_arm_is_a_plant_but_the_method_needs_c2_above_c3():
    from underact2r_ros.control.controller import TwoStageController
    from underact2r_ros.core.plant import StickSlipPlant

    weak = ArmParams(c2=0.3, c3=0.35)  # c1 c2 = 0.2175 > c3^2 = 0.1225: a physical arm
    for q2 in [k * 0.1 for k in range(63)]:
        m11, m12, m22 = mass_matrix(weak, q2)
        assert m11 * m22 - m12 * m12 > 0  # positive definite everywhere, though m12 vanishes near q2 = 2.6
    plant = StickSlipPlant(weak, (0.0, 0.0))
    plant.step(1.0, 0.01)
    assert plant.x[2] > 0.0
    assert "c2 > c3" in weak.method_applies() and ArmParams().method_applies() == ""
    with pytest.raises(ValueError, match="c2 > c3"):
        TwoStageController(weak)


def test_physical_parameters_give_the_c_constants():
    m1, m2, l1, r1, r2, I1, I2 = 2.0, 1.5, 0.4, 0.2, 0.25, 0.01, 0.08
    p = ArmParams.from_physical(m1, m2, l1, r1, r2, I1, I2, l2=0.5)
    assert p.c1 == pytest.approx(m1 * r1**2 + m2 * l1**2 + I1)
    assert p.c2 == pytest.approx(m2 * r2**2 + I2)
    assert p.c3 == pytest.approx(m2 * l1 * r2)


def test_inertia_is_symmetric_positive_definite_for_all_q2(paper_arm):
    for q2 in [k * 0.1 for k in range(63)]:
        m11, m12, m22 = mass_matrix(paper_arm, q2)
        assert m11 > 0 and m11 * m22 - m12 * m12 > 0
        assert m12 > 0  # strong inertial coupling, c2 > c3


def test_bias_terms_do_no_work(paper_arm):
    # The Coriolis/centripetal forces satisfy dq.(dM/dt dq/2 - h) = 0: qdot^T h = 1/2 qdot^T Mdot qdot.
    q2, dq1, dq2 = 0.7, 1.3, -0.4
    h1, h2 = bias(paper_arm, q2, dq1, dq2)
    dm11 = -2 * paper_arm.c3 * math.sin(q2) * dq2
    dm12 = -paper_arm.c3 * math.sin(q2) * dq2
    half_mdot = 0.5 * (dm11 * dq1 * dq1 + 2 * dm12 * dq1 * dq2)
    assert dq1 * h1 + dq2 * h2 == pytest.approx(half_mdot, abs=1e-14)


@pytest.mark.parametrize("q", [(0.3, 1.0), (-2.0, -0.5), (3.0, 2.9), (1.0, -3.0)])
def test_ik_of_fk_round_trip_both_elbows(q):
    p = ArmParams(l1=0.4, l2=0.25)
    x, y = forward_kinematics(p, *q)
    sols = inverse_kinematics(p, x, y)
    assert len(sols) == 2
    assert sols[0][1] > 0 > sols[1][1]
    for s in sols:
        assert forward_kinematics(p, *s) == pytest.approx((x, y), abs=1e-12)
    assert any(abs(wrap_angle(s[0] - q[0])) < 1e-9 and abs(wrap_angle(s[1] - q[1])) < 1e-9 for s in sols)


def test_ik_single_solution_at_full_reach():
    p = ArmParams(l1=0.4, l2=0.25)
    sols = inverse_kinematics(p, 0.65, 0.0)
    assert len(sols) == 1
    assert sols[0] == pytest.approx((0.0, 0.0), abs=1e-7)


@pytest.mark.parametrize("pt", [(0.7, 0.0), (0.1, 0.0), (0.0, 0.0)])
def test_unreachable_points_are_refused_with_the_annulus(pt):
    p = ArmParams(l1=0.4, l2=0.25)
    with pytest.raises(ValueError, match=r"unreachable.*\[0\.15, 0\.65\]"):
        inverse_kinematics(p, *pt)


def test_non_finite_point_is_refused():
    with pytest.raises(ValueError, match="not finite"):
        inverse_kinematics(ArmParams(), float("nan"), 0.1)


def test_wrap_angle_range():
    for x in (-10.0, -math.pi, 0.0, math.pi, 7.0, 3 * math.pi):
        w = wrap_angle(x)
        assert -math.pi < w <= math.pi
        assert math.cos(w) == pytest.approx(math.cos(x)) and math.sin(w) == pytest.approx(math.sin(x), abs=1e-12)


def test_mode_dynamics_against_an_independent_solve(paper_arm):
    import numpy as np

    from underact2r_ros.core.model import mode_dynamics

    p = paper_arm
    x, tau = (0.3, 1.1, 0.7, -0.4), 0.9
    q2, dq1, dq2 = x[1], x[2], x[3]
    M = np.array([[p.c1 + p.c2 + 2 * p.c3 * math.cos(q2), p.c2 + p.c3 * math.cos(q2)],
                  [p.c2 + p.c3 * math.cos(q2), p.c2]])
    h = np.array([-p.c3 * math.sin(q2) * (2 * dq1 * dq2 + dq2**2), p.c3 * math.sin(q2) * dq1**2])
    f = np.array([p.F1 * np.sign(dq1) + p.b1 * dq1, p.F2 * np.sign(dq2) + p.b2 * dq2])
    a = np.linalg.solve(M, np.array([tau, 0.0]) - h - f)
    a1, a2, n1, n2 = mode_dynamics(p, x, tau, (1, -1))
    assert (a1, a2) == pytest.approx(tuple(a), abs=1e-12) and n1 == n2 == 0.0
    # Joint 2 stuck: joint 1 alone, and the friction joint 2 must supply is the second row's residual.
    a1, a2, n1, n2 = mode_dynamics(p, (0.3, 1.1, 0.7, 0.0), tau, (1, 0))
    h = np.array([0.0, p.c3 * math.sin(q2) * dq1**2])
    assert a1 == pytest.approx((tau - h[0] - f[0]) / M[0, 0], abs=1e-12) and a2 == 0.0
    assert n2 == pytest.approx(-(M[1, 0] * a1 + h[1]), abs=1e-12)


def test_joint1_torque_inverts_the_dynamics(paper_arm):
    from underact2r_ros.core.model import joint1_torque, mode_dynamics

    x = (0.0, -0.8, -0.5, 0.3)
    a1, a2, _, _ = mode_dynamics(paper_arm, x, 0.37, (-1, 1))
    # Joint 2's equation fixes a2 from a1; joint 1's, the torque that gives both.
    assert joint1_torque(paper_arm, x[1], x[2], x[3], a1, a2, -1.0) == pytest.approx(0.37, abs=1e-12)


def test_held_link2_coupling_and_the_consistent_mode(paper_arm):
    from underact2r_ros.core.friction import consistent_mode
    from underact2r_ros.core.model import coupling_torque, held_link2_coupling

    p = paper_arm
    m11 = mass_matrix(p, 0.9)[0]
    # Link 1 sliding: q̈1 from its own equation (link 2 held), then the coupling.
    ddq1 = (0.8 - p.F1 - p.b1 * 0.5) / m11
    assert held_link2_coupling(p, 0.9, 0.5, 0.8) == pytest.approx(coupling_torque(p, 0.9, 0.5, ddq1), abs=1e-12)
    # At rest under less than F1: stuck, no coupling at all. Above F1: breaks away in the torque's direction.
    assert held_link2_coupling(p, 0.9, 0.0, 0.9 * p.F1) == 0.0
    assert held_link2_coupling(p, 0.9, 0.0, -2 * p.F1) < 0.0
    assert consistent_mode(p, (0.0, 0.9, 0.0, 0.0), 0.9 * p.F1) == (0, 0)
    # A torque that would drag link 2 past F2 releases it too.
    big = p.F1 + 2.0 * p.F2 * m11 / mass_matrix(p, 0.9)[1]
    assert consistent_mode(p, (0.0, 0.9, 0.0, 0.0), big) == (1, -1)
