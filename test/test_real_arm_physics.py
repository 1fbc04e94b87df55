"""The real-arm effects of the plant against closed forms: static friction above Coulomb, a tilted base,
torque ripple, and a transport delay and a first-order lag on the drive. With every effect off the plant is the
textbook one."""

import math

import numpy as np
import pytest

from underact2r_ros.core.drive import DelayedPlant, LaggedPlant, make_arm
from underact2r_ros.core.model import ArmParams, gravity, kinetic_energy, potential_energy, sliding_friction
from underact2r_ros.core.plant import StickSlipPlant

ARM = ArmParams()


def test_the_breakaway_torque_is_the_static_level_not_the_coulomb_one():
    arm = ARM.replace(Fs1=1.5 * ARM.F1, Fs2=1.5 * ARM.F2)
    for tau, moves in ((arm.Fs1 * (1 - 1e-6), False), (arm.Fs1 * (1 + 1e-3), True)):
        plant = StickSlipPlant(arm, (0.3, 0.7))
        for _ in range(200):
            plant.step(tau, 1e-3)
        assert (plant.x != (0.3, 0.7, 0.0, 0.0)) == moves
        if not moves:  # stuck: exactly still, not merely slow
            assert plant.x == (0.3, 0.7, 0.0, 0.0) and plant.breakaways == [0, 0]
    # Between F1 and Fs1 the textbook arm breaks away at once.
    plant = StickSlipPlant(ARM, (0.3, 0.7))
    plant.step(0.5 * (ARM.F1 + 1.5 * ARM.F1), 1e-3)
    assert plant.breakaways[0] == 1


def test_sliding_friction_follows_the_stribeck_curve():
    arm = ARM.replace(Fs1=0.39, Fs2=0.15, stribeck_velocity=0.02)
    f1, f2 = sliding_friction(arm, 0.02, -0.04)
    assert f1 == pytest.approx(0.26 + 0.13 * math.exp(-1.0), rel=1e-15)
    assert f2 == pytest.approx(0.116 + 0.034 * math.exp(-4.0), rel=1e-15)
    assert sliding_friction(arm, 0.0, 0.0) == (0.39, 0.15)


@pytest.mark.parametrize("phi", [0.0, 1.1, -2.5])
def test_a_tilted_arm_at_rest_holds_while_gravity_is_within_static_friction(phi):
    # Zero torque, both joints stuck: joint 1 needs G1, joint 2 needs G2 (signs aside).
    arm = ARM.replace(g1=0.2, g2=0.1, gravity_phase=phi, Fs1=0.35)
    q = (0.4, -0.9)
    G1, G2 = gravity(arm, *q)
    assert abs(G1) <= arm.static1 and abs(G2) <= arm.static2
    plant = StickSlipPlant(arm, q)
    for _ in range(500):
        plant.step(0.0, 1e-3)
    assert plant.x == (*q, 0.0, 0.0)


def test_a_tilted_arm_that_cannot_hold_falls_as_the_pendulum_closed_form_says():
    # Link 2 held by a large static friction; joint 1 slides with Coulomb friction F1 only (b1 = 0): with link 2
    # still, ½ m11 q̇1² = g1 (sin(q10 − φ) − sin(q1 − φ)) − F1 |q1 − q10| while it falls.
    arm = ARM.replace(b1=0.0, Fs2=50.0, g1=0.6, g2=0.0, gravity_phase=-math.pi / 2)
    q10, q2 = 1.0, 0.5  # |G1| = 0.6 sin(1.0) = 0.50 > F1 = 0.26: it cannot hold
    plant = StickSlipPlant(arm, (q10, q2))
    m11 = arm.c1 + arm.c2 + 2 * arm.c3 * math.cos(q2)
    worst = 0.0
    for _ in range(2000):
        plant.step(0.0, 1e-3)
        q1, _, dq1, dq2 = plant.x
        assert dq2 == 0.0
        if dq1 == 0.0:
            break
        energy = arm.g1 * (math.sin(q10 - arm.gravity_phase) - math.sin(q1 - arm.gravity_phase)) \
            - arm.F1 * abs(q1 - q10)
        worst = max(worst, abs(0.5 * m11 * dq1 * dq1 - energy))
    assert abs(plant.x[0] - q10) > 0.1  # it did fall
    assert worst < 1e-9


def test_the_energy_balance_includes_gravity_stribeck_and_ripple():
    arm = ARM.replace(Fs1=0.35, Fs2=0.15, g1=0.08, g2=0.04, gravity_phase=0.7, ripple_amplitude=0.02,
                      ripple_periods=12, ripple_phase=0.3)
    rng = np.random.default_rng(7)
    plant = StickSlipPlant(arm, (0.2, -0.4))
    start = kinetic_energy(arm, -0.4, 0.0, 0.0) + potential_energy(arm, 0.2, -0.4)
    for tau in rng.uniform(-1.5, 1.5, 60):
        for _ in range(50):
            plant.step(float(tau), 2e-3)
    s = plant.state
    end = kinetic_energy(arm, s.q[1], *s.dq) + potential_energy(arm, *s.q)
    assert plant.transitions[0] + plant.transitions[1] > 4  # stick-slip happened
    assert s.work_in == pytest.approx(end - start + s.dissipated, abs=1e-8)


@pytest.mark.parametrize("delay", [3e-3, 4.37e-3])
def test_a_delay_shifts_the_trajectory_exactly(delay):
    # x_delayed(t) = x(t − delay): the undelayed arm is sampled at the shifted instants (its holds split there,
    # which changes nothing but round-off), the delayed one on its own grid. Whole periods: to round-off.
    h = 1e-3
    taus = [0.9] * 40 + [-0.6] * 60 + [0.2] * 100
    late = DelayedPlant(StickSlipPlant(ARM, (0.3, 0.7)), delay)
    delayed = [late.step(t, h) for t in taus]
    direct = StickSlipPlant(ARM, (0.3, 0.7))
    samples = [(k + 1) * h - delay for k in range(len(taus))]  # the instants to read the undelayed arm at
    got, i = [], 0
    for s in samples:
        if s <= 0.0:
            got.append(direct.x)  # before the first command arrives: at rest where it started
            continue
        while direct.t < s - 1e-12:
            hold = taus[i] if i < len(taus) else 0.0
            boundary = (i + 1) * h
            direct.step(hold, min(boundary, s) - direct.t)
            if direct.t >= boundary - 1e-12:
                i += 1
        got.append(direct.x)
    whole = abs(delay / h - round(delay / h)) < 1e-9
    for k, (a, b) in enumerate(zip(delayed, got, strict=True)):
        if whole:
            assert np.allclose(a, b, rtol=0.0, atol=1e-12), k  # round-off only: the same substeps, shifted
        else:
            assert np.allclose(a, b, rtol=0.0, atol=1e-9), k


def test_the_lags_step_response_is_exact():
    # Link 2 held by a large static friction at q2 = 0 (no centripetal push), link 1 at rest, a step u at t = 0:
    # the torque is u (1 − e^(−t/T)); link 1 breaks away at t_b where it reaches F1, then
    # m11 v' + b1 v = (u − F1)(1 − e^(−(t − t_b)/T)), a linear ODE with a closed form.
    arm = ARM.replace(Fs2=100.0)
    lag, u, h = 5e-3, 2.0, 4e-3
    plant = LaggedPlant(arm, (0.3, 0.0), lag=lag, max_substep=1e-4)  # RK4 on the e^(-t/T) input: (h/T)^4
    m = arm.c1 + arm.c2 + 2.0 * arm.c3
    alpha, beta, k = arm.b1 / m, 1.0 / lag, u - arm.F1
    c = -k / (m * (alpha - beta))
    t_b = -lag * math.log(1.0 - arm.F1 / u)
    for n in range(1, 251):
        q1, q2, dq1, dq2 = plant.step(u, h)
        t = n * h
        assert plant.applied_torque == pytest.approx(u * (1.0 - math.exp(-t / lag)), rel=1e-14)
        s = t - t_b
        v = k / arm.b1 * (1 - math.exp(-alpha * s)) + c * (math.exp(-beta * s) - math.exp(-alpha * s))
        q = 0.3 + k / arm.b1 * (s - (1 - math.exp(-alpha * s)) / alpha) + c * (
            (1 - math.exp(-beta * s)) / beta - (1 - math.exp(-alpha * s)) / alpha)
        assert (q1, dq1) == pytest.approx((q, v), abs=1e-10), t
        assert (q2, dq2) == (0.0, 0.0)
    assert plant.breakaways == [1, 0] and plant.events[0][0] == pytest.approx(t_b, abs=1e-10)


def test_a_lagged_drive_keeps_the_energy_balance_and_stacks_with_a_delay():
    arm = ARM.replace(Fs1=0.35, g1=0.05, g2=0.03, gravity_phase=-0.4)
    rng = np.random.default_rng(3)
    plant = make_arm(arm, (0.2, -0.4), lag=7e-3, delay=2.5e-3)
    assert isinstance(plant, DelayedPlant) and isinstance(plant.plant, LaggedPlant)
    start = potential_energy(arm, 0.2, -0.4)
    for tau in rng.uniform(-1.5, 1.5, 40):
        for _ in range(25):
            plant.step(float(tau), 4e-3)
    s = plant.state
    end = kinetic_energy(arm, s.q[1], *s.dq) + potential_energy(arm, *s.q)
    assert plant.transitions[0] + plant.transitions[1] > 4
    assert s.work_in == pytest.approx(end - start + s.dissipated, abs=1e-8)
    # With no lag and no delay the factory gives the textbook plant, bit for bit.
    a, b = make_arm(ARM, (0.1, 0.2)), StickSlipPlant(ARM, (0.1, 0.2))
    assert type(a) is StickSlipPlant
    assert [a.step(0.7, 4e-3) for _ in range(50)] == [b.step(0.7, 4e-3) for _ in range(50)]


def test_the_effects_are_parameters_of_the_plant_and_simulate_takes_them(tmp_path):
    import json
    import subprocess
    import sys

    from underact2r_ros.config.nodes import plant_config

    cfg = plant_config({"Fs1": 0.39, "tilt": 0.0087, "mass_moments": [0.5, 0.3], "gravity_phase": 0.4,
                        "ripple_amplitude": 0.005, "drive_delay": 0.004})
    assert cfg.arm.static1 == 0.39 and cfg.arm.g1 == pytest.approx(0.5 * 9.81 * math.sin(0.0087))
    assert cfg.drive_delay == 0.004
    params = tmp_path / "arm.yaml"
    params.write_text("underact2r_plant:\n  ros__parameters:\n    drive_delay: 0.004\n    Fs2: 0.15\n")
    out = {}
    for name, extra in (("textbook", []), ("real", ["--params-file", str(params)])):
        path = tmp_path / f"{name}.json"
        r = subprocess.run([sys.executable, "-m", "underact2r_ros.cli.simulate", "--rate", "250", "--no-plan",
                            "--law", "bhat_bernstein", "--force", "--json", str(path), *extra],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode in (0, 1), r.stderr
        out[name] = json.loads(path.read_text())
    assert out["real"]["stages"] != out["textbook"]["stages"]  # the delayed drive changed the move


def test_the_example_in_docs_loads_as_the_arm_it_describes(tmp_path):
    import re
    from pathlib import Path

    from underact2r_ros.config.files import load_params_file

    text = (Path(__file__).resolve().parent.parent / "docs" / "real_arm.md").read_text(encoding="utf-8")
    block = re.search(r"```yaml\n(.*?)```", text, re.S).group(1)
    p = tmp_path / "that.yaml"
    p.write_text(block)
    plant, _ = load_params_file(str(p))
    assert plant.arm.static1 == 0.39
    assert plant.arm.g2 == pytest.approx(1.05 * 9.81 * math.sin(0.0043633))


def test_the_derived_levels_follow_every_way_an_arm_is_made():
    # static1, static2 and textbook are computed once at construction: a copy with a field changed (either way of
    # copying), a pickled arm and a tilted one must each compute them again from their own fields.
    import dataclasses
    import pickle

    base = ArmParams()
    assert (base.static1, base.static2, base.textbook) == (base.F1, base.F2, True)
    copied = base.replace(Fs1=0.4)
    made = (copied, dataclasses.replace(base, Fs1=0.4), pickle.loads(pickle.dumps(copied)))
    for arm in made:
        assert (arm.static1, arm.static2, arm.textbook) == (0.4, base.F2, False)
    assert base.replace(Fs2=0.2).static2 == 0.2 and not base.replace(Fs2=0.2).textbook
    assert not base.with_tilt(0.01, 0.0, 2.0, 1.0).textbook and not base.replace(ripple_amplitude=0.01).textbook
    assert base.replace(Fs1=0.4).replace(Fs1=0.0).textbook
    # Not arguments and not part of equality or the repr.
    assert base == ArmParams() and "static1" not in repr(base)
