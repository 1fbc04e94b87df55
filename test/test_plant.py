"""The stick–slip plant against closed forms, invariants and an independent reference."""

import math
from pathlib import Path

import numpy as np
import pytest

from underact2r_ros.core.drive import simulate_torques
from underact2r_ros.core.model import ArmParams, kinetic_energy, mass_matrix
from underact2r_ros.core.plant import StickSlipPlant

DATA = Path(__file__).parent / "data"


def braking(m, F, b, v0):
    """Closed form of m dv/dt = -F sgn(v) - b v from v0 > 0: stop time and distance."""
    ts = (m / b) * math.log(1.0 + b * v0 / F)
    xs = (m / b) * v0 - (F / b) * ts
    v = lambda t: (v0 + F / b) * math.exp(-b * t / m) - F / b  # noqa: E731
    x = lambda t: (m / b) * (v0 + F / b) * (1 - math.exp(-b * t / m)) - (F / b) * t  # noqa: E731
    return ts, xs, v, x


def test_link1_braking_matches_closed_form_and_then_sticks():
    # Link 2 held by a large static friction: link 1 alone, inertia m11(q2).
    p = ArmParams(F2=50.0)
    q2 = 0.9
    m11 = mass_matrix(p, q2)[0]
    v0 = 1.7
    ts, xs, v, x = braking(m11, p.F1, p.b1, v0)
    plant = StickSlipPlant(p, (0.2, q2), (v0, 0.0))
    h = 1e-3
    for k in range(1, int(ts / h) + 300):
        plant.step(0.0, h)
        t = k * h
        if t < ts:
            assert plant.x[0] - 0.2 == pytest.approx(x(t), abs=1e-10)
            assert plant.x[2] == pytest.approx(v(t), abs=1e-10)
    assert plant.x[2] == 0.0 and plant.stuck == (True, True)
    assert plant.x[0] - 0.2 == pytest.approx(xs, abs=1e-10)
    assert plant.x[1] == q2  # never moved
    stick = [e for e in plant.events if e[1] == 0 and e[2] == "stick"]
    assert len(stick) == 1
    assert abs(stick[0][0] - ts) < 1e-9


def test_link2_braking_matches_closed_form_with_link1_held():
    p = ArmParams(F1=50.0)
    v0 = -0.8
    ts, xs, v, x = braking(p.c2, p.F2, p.b2, abs(v0))
    plant = StickSlipPlant(p, (0.0, 1.0), (0.0, v0))
    h = 1e-3
    n = int(ts / h)
    for _ in range(n):
        plant.step(0.0, h)
    assert plant.x[1] - 1.0 == pytest.approx(-x(n * h), abs=1e-10)
    for _ in range(200):
        plant.step(0.0, h)
    assert plant.x[1] - 1.0 == pytest.approx(-xs, abs=1e-10)
    assert plant.x[0] == 0.0 and plant.x[2] == 0.0 and plant.x[3] == 0.0
    stick = [e for e in plant.events if e[1] == 1 and e[2] == "stick"]
    assert abs(stick[0][0] - ts) < 1e-9


@pytest.mark.parametrize("tau", [0.0, 0.259, -0.2599, 0.26])
def test_torque_within_static_friction_moves_nothing_exactly(tau):
    p = ArmParams()
    q0 = (0.123, -0.456)
    plant = StickSlipPlant(p, q0)
    for _ in range(2000):
        plant.step(tau, 1e-3)
    assert plant.x == (q0[0], q0[1], 0.0, 0.0)
    assert plant.state.work_in == 0.0


def test_link2_holds_exactly_below_coupling_limit_and_breaks_away_above():
    # From rest with sin(q2)=0 the need on joint 2 is m12 (tau - F1)/m11 at the
    # first instant and then only falls (viscous b1 slows the acceleration).
    p = ArmParams()
    m11, m12, _ = mass_matrix(p, 0.0)
    tau_star = p.F1 + p.F2 * m11 / m12
    below = StickSlipPlant(p, (0.0, 0.0))
    for _ in range(1000):
        below.step(tau_star * (1 - 1e-6), 1e-3)
    assert below.x[1] == 0.0 and below.x[3] == 0.0
    assert below.x[2] > 0.1  # link 1 did move

    above = StickSlipPlant(p, (0.0, 0.0))
    for _ in range(50):
        above.step(tau_star * (1 + 1e-3), 1e-3)
    # Link 2 breaks away at once, lagging behind link 1 (its coupling pushes it
    # backwards), until viscous b1 q̇1 brings the need back under F2 and it sticks again.
    slips = [e for e in above.events if e[1] == 1]
    assert slips[0] == (0.0, 1, "slip") and slips[1][2] == "stick"
    assert above.x[1] < 0.0 and above.x[3] == 0.0


def test_energy_balance_on_random_torque_profile():
    rng = np.random.default_rng(7)
    p = ArmParams()
    plant = StickSlipPlant(p, (0.4, -0.3))
    h = 1e-3
    work = 0.0
    for k in range(6000):
        tau = float(rng.normal(0.0, 0.6)) if k % 50 else 0.0
        tau = tau if k < 4500 else 0.0
        q1_before = plant.x[0]
        plant.step(tau, h)
        work += tau * (plant.x[0] - q1_before)  # exact: tau is constant over the period
    st = plant.state
    ke = kinetic_energy(p, st.q[1], st.dq[0], st.dq[1])
    assert sum(plant.transitions) > 4  # the profile really sticks and slips
    assert work == pytest.approx(st.work_in, abs=1e-12)
    assert abs(work - ke - st.dissipated) < 1e-9


def test_matches_independent_reference_trajectory():
    d = np.genfromtxt(DATA / "open_loop_public.csv", delimiter=",", names=True)
    out = simulate_torques(ArmParams(), (d["q1"][0], d["q2"][0]), d["t"], d["tau"])
    ref = np.column_stack([d["q1"], d["q2"], d["dq1"], d["dq2"]])
    assert np.max(np.abs(out[:, :2] - ref[:, :2])) < 1e-8
    assert np.max(np.abs(out[:, 2:] - ref[:, 2:])) < 1e-8


def test_reference_stick_slip_transition_counts():
    # The reference's README: link 2 changes between stick and slip 6 times, link 1 4 times.
    d = np.genfromtxt(DATA / "open_loop_public.csv", delimiter=",", names=True)
    plant = StickSlipPlant(ArmParams(), (d["q1"][0], d["q2"][0]))
    for k in range(len(d) - 1):
        plant.step(d["tau"][k], d["t"][k + 1] - d["t"][k])
    assert plant.transitions == [4, 6]


@pytest.mark.slow
def test_result_does_not_depend_on_substep():
    d = np.genfromtxt(DATA / "open_loop_public.csv", delimiter=",", names=True)
    a = simulate_torques(ArmParams(), (0.3, -1.0), d["t"], d["tau"], max_substep=1e-3)
    b = simulate_torques(ArmParams(), (0.3, -1.0), d["t"], d["tau"], max_substep=1e-4)
    assert np.max(np.abs(a - b)) < 1e-9


def test_bad_inputs_are_refused():
    plant = StickSlipPlant(ArmParams(), (0.0, 0.0))
    with pytest.raises(ValueError, match="tau"):
        plant.step(float("nan"), 1e-3)
    with pytest.raises(ValueError, match="dt"):
        plant.step(0.0, 0.0)
    with pytest.raises(ValueError, match="initial state"):
        StickSlipPlant(ArmParams(), (float("inf"), 0.0))
    assert plant.x == (0.0, 0.0, 0.0, 0.0)


def test_a_breakaway_shorter_than_a_substep_is_located(paper_arm):
    """Link 1 at a steady 1 rad/s holds link 2 by its centripetal push alone, 0.1% inside F2. A detent
    (a narrow extra 3e-4 N m on link 2 around q1 = 0.0105 rad, mid-substep, crossed in about 0.3 ms) takes the need
    just past F2 inside one 1 ms substep, whose two ends both hold. The plant must find that breakaway."""
    import math as m

    p = paper_arm
    q2 = m.asin(0.999 * p.F2 / p.c3)  # c3 sin q2 · (1 rad/s)^2 = 0.999 F2

    class Detent(StickSlipPlant):
        def _dynamics(self, x, tau, mode):
            # The arm's equations with an external torque L(q1) on link 2 (written out here, not borrowed).
            load = -3e-4 * m.exp(-(((x[0] - 0.0105) / 1.5e-4) ** 2))
            q, dq1, dq2 = x[1], x[2], x[3]
            m11, m12, m22 = p.c1 + p.c2 + 2 * p.c3 * m.cos(q), p.c2 + p.c3 * m.cos(q), p.c2
            r1 = tau + p.c3 * m.sin(q) * (2 * dq1 * dq2 + dq2 * dq2)
            r2 = -p.c3 * m.sin(q) * dq1 * dq1 + load
            k1, k2 = mode
            if k1 and k2:
                g1, g2 = r1 - p.F1 * k1 - p.b1 * dq1, r2 - p.F2 * k2 - p.b2 * dq2
                det = m11 * m22 - m12 * m12
                return (m22 * g1 - m12 * g2) / det, (m11 * g2 - m12 * g1) / det, 0.0, 0.0
            if k1:
                a1 = (r1 - p.F1 * k1 - p.b1 * dq1) / m11
                return a1, 0.0, 0.0, r2 - m12 * a1
            if k2:
                a2 = (r2 - p.F2 * k2 - p.b2 * dq2) / m22
                return 0.0, a2, r1 - m12 * a2, 0.0
            return 0.0, 0.0, r1, r2

    def run(plant_cls):
        plant = plant_cls(p, (0.0, q2), (1.0, 0.0), max_substep=1e-3)
        tau = p.F1 + p.b1 * 1.0  # exactly what keeps link 1 at 1 rad/s
        while plant.x[0] < 0.02:
            plant.step(tau, 1e-3)
        return [e for e in plant.events if e[1] == 1 and e[2] == "slip"]

    assert run(StickSlipPlant) == []  # without the detent link 2 holds throughout
    slips = run(Detent)
    assert slips, "the short breakaway was missed"
    # The need passes F2 where the detent's load exceeds the 0.1% margin: |q1 - 0.01| < w sqrt(ln(3e-4 / margin)).
    margin = 0.001 * p.F2
    half = 1.5e-4 * m.sqrt(m.log(3e-4 / margin))
    assert abs(slips[0][0] - (0.0105 - half)) < 2e-6


def _square_wave(plant, amp, seconds=2.0):
    xs = []
    for k in range(int(seconds / 1e-3)):
        plant.step(amp if (k // 300) % 2 == 0 else -amp, 1e-3)
        xs.append(plant.x)
    return np.array(xs)


@pytest.mark.slow
def test_error_control_refines_fast_motion_and_leaves_moderate_motion_alone(paper_arm):
    inf = float("inf")
    # Moderate (link speeds up to 2 rad/s): the estimate stays within tolerance, so every substep is the
    # fixed 0.5 ms one and the result is the fixed-step result to the bit.
    fixed = _square_wave(StickSlipPlant(paper_arm, (0.0, 0.6), pos_tol=inf, vel_tol=inf), 3.0)
    assert np.array_equal(_square_wave(StickSlipPlant(paper_arm, (0.0, 0.6)), 3.0), fixed)
    # Fast (16 and 35 rad/s): against a converged run (2 µs substeps), error control is many times
    # closer than fixed 0.5 ms substeps.
    ref = _square_wave(StickSlipPlant(paper_arm, (0.0, 0.6), max_substep=2e-6), 40.0, 1.0)
    fixed = _square_wave(StickSlipPlant(paper_arm, (0.0, 0.6), pos_tol=inf, vel_tol=inf), 40.0, 1.0)
    ctrl = _square_wave(StickSlipPlant(paper_arm, (0.0, 0.6)), 40.0, 1.0)
    assert np.abs(ref[:, 2:]).max() > 15.0
    err_fixed = np.abs(fixed[:, :2] - ref[:, :2]).max()
    err_ctrl = np.abs(ctrl[:, :2] - ref[:, :2]).max()
    assert err_ctrl < err_fixed / 5.0 and err_ctrl < 2e-10
