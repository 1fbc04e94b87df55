"""The steady brake (steady_brake): a Stage-1b brake whose torque does not fall as link 1 slows, so that a drive the
belief does not know (a lag, a delay) cannot over-brake link 1 and drag link 2 (checked against the model's own
equations and the exact plant's breakaway count)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from underact2r_ros.config.files import load_params_file
from underact2r_ros.control import laws
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.core.drive import make_arm
from underact2r_ros.core.model import ArmParams, centripetal, coupling_torque, mass_matrix
from underact2r_ros.planning.rollout import rollout

ARM = ArmParams()
RECOMMENDED = load_params_file("config/recommended.yaml")[1].settings


def _coupling(p: ArmParams, q2d: float, dq1: float, tau: float) -> float:
    """The push on a held link 2 (N·m) under joint-1 torque tau (N·m), by the model's own equation."""
    m11 = mass_matrix(p, q2d)[0]
    ddq1 = (tau - math.copysign(p.F1, dq1) - p.b1 * dq1) / m11
    return coupling_torque(p, q2d, dq1, ddq1)


@pytest.mark.parametrize("q2d", [0.5, 2.0, -1.0])
def test_the_steady_brake_decelerates_as_it_can_at_rest_where_the_centripetal_push_helps_and_as_the_brake_elsewhere(
        q2d):
    c = 0.02
    lim = ARM.F2 - c
    m12 = mass_matrix(ARM, q2d)[1]
    for dq1 in (0.6, -0.6, 1.5, -1.5):
        h2 = centripetal(ARM, q2d) * dq1 * dq1
        fast = laws.brake_torque(ARM, q2d, dq1, c, 0.01)
        steady = laws.brake_torque(ARM, q2d, dq1, c, 0.01, steady=True)
        sg = math.copysign(1.0, dq1)
        if sg * h2 <= 0.0:  # the push works against the brake: nothing changes
            assert steady == fast
            continue
        if sg * h2 <= 2.0 * lim:
            # Link 1 decelerates at lim / m12 (the push at rest, none on a level arm) and link 2 feels the push on top.
            m11 = mass_matrix(ARM, q2d)[0]
            ddq1 = (steady - sg * ARM.F1 - ARM.b1 * dq1) / m11
            assert ddq1 == pytest.approx(-sg * lim / m12, rel=1e-12)
        coupling = _coupling(ARM, q2d, dq1, steady)
        assert abs(coupling) <= lim * (1 + 1e-12)
        assert abs(steady) < abs(fast) or sg * steady > sg * fast  # a weaker brake than the one at the cone's edge


def test_the_steady_brake_falls_only_at_the_cones_far_edge_and_an_unknown_10_ms_lag_no_longer_drags_link_2():
    """Issue 21's lag 10 ms row (the controller believes the textbook arm): goal 24 of the 100 seeded pairs, the
    direct maneuver. The brake at the cone's edge falls in torque as link 1 slows, the drive applies it late, and link
    2 breaks away while held (the plant's count) though the move ends "success". The steady brake's torque falls by
    more than the viscous term's share (b1 q̈1) only while it puts the coupling at the cone's far edge (a centripetal
    push beyond 2·lim), where braking harder than asked moves it inside; and link 2 stays held."""
    start, goal = (2.7937745566012664, 1.2309056302219252), (0.22062477671902414, -2.1809794694931597)
    lim = ARM.F2 - RECOMMENDED.margin

    def move(steady: bool):
        s = replace(RECOMMENDED, steady_brake=steady)
        plant = make_arm(ARM, start, lag=0.010, max_substep=4e-3)
        return rollout(plant, TwoStageController(ARM, s), goal, 250.0)

    fast, steady = move(False), move(True)
    assert fast.outcome.succeeded and fast.outcome.plant_link2_slipped
    assert steady.outcome.succeeded and not steady.outcome.plant_link2_slipped
    for pred, is_steady in ((fast, False), (steady, True)):
        tr = pred.trajectory
        b = np.flatnonzero(np.array(tr.stage) == "STAGE1B")
        # Outside the stop's band (where the torque hands over to the stop), period by period.
        b = b[np.abs(tr.x[b, 2]) > laws.STOP_BAND * RECOMMENDED.deadband][:-1]
        assert len(b) > 20
        q2d = float(tr.x[b[0], 1])
        viscous = ARM.b1 * (ARM.F2 + abs(centripetal(ARM, q2d))) / mass_matrix(ARM, q2d)[1] * 4e-3 * 1.05
        falls = b[np.abs(tr.tau[b]) - np.abs(tr.tau[b + 1]) > viscous]
        far = [math.copysign(1.0, tr.x[k, 2]) * _coupling(ARM, tr.x[k, 1], tr.x[k, 2], tr.tau[k]) for k in falls]
        assert len(falls) > 5
        if is_steady:
            assert min(far) >= lim * (1 - 1e-3)  # at the far edge: a late drive's extra braking moves it inside
        else:
            assert max(far) <= -lim * (1 - 1e-3)  # at the near edge: extra braking drags link 2
