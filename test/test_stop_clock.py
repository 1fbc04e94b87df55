"""A brake to rest that has spent its stage1b_timeout goes on while it is still slowing (StopClock): closed forms for
a constant deceleration, a stop that does not slow and a limit cycle, and the paper's scenario with its Stage 1b
given less time than it takes."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from underact2r_ros.config.nodes import controller_config
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.control.strategies import StopClock
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.outcome import FaultKind
from underact2r_ros.errors import ConfigError
from underact2r_ros.planning.rollout import predict

DT = 4e-3  # s: one period at 250 Hz
ALLOWED = 2.0  # s
GRACE = ControllerSettings().stop_grace  # the default, 2


def _first_expiry(speed, t_end: float, grace: float = GRACE) -> float | None:
    """The first time (s) the clock calls a stop whose speed (rad/s) follows speed(t) expired, up to t_end."""
    clock = StopClock(grace)
    n = int(round(t_end / DT))
    for i in range(n + 1):
        t = i * DT
        if clock.expired(t, speed(t), 0.0, ALLOWED):
            return t
    return None


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("share", [0.5, 1.0, 1.2, 1.45])
def test_a_stop_at_constant_deceleration_within_one_and_a_half_times_the_time_allowed_runs_to_rest(share, sign):
    # At half the deceleration measured, a stop of duration D at constant deceleration is predicted at rest by
    # t + 2 (D - t) = 2D - t; checked first at t = T, so it is allowed on exactly where D <= grace T - T / 2.
    d = share * ALLOWED
    assert d <= (GRACE - 0.5) * ALLOWED
    v0 = 1.3

    def speed(t: float) -> float:
        return sign * v0 * max(0.0, 1.0 - t / d)

    assert _first_expiry(speed, d) is None


@pytest.mark.parametrize("share", [1.6, 2.5])
def test_a_stop_at_constant_deceleration_that_would_take_longer_faults_once_the_time_allowed_is_spent(share):
    d = share * ALLOWED

    def speed(t: float) -> float:
        return 0.7 * max(0.0, 1.0 - t / d)

    t = _first_expiry(speed, d)
    assert t is not None and ALLOWED < t <= ALLOWED + DT


def test_a_grace_of_one_is_a_fixed_limit():
    def speed(t: float) -> float:
        return 0.7 * max(0.0, 1.0 - t / (1.2 * ALLOWED))  # would finish within the default grace

    assert _first_expiry(speed, 1.2 * ALLOWED) is None
    t = _first_expiry(speed, 1.2 * ALLOWED, grace=1.0)
    assert t is not None and ALLOWED < t <= ALLOWED + DT
    assert StopClock(1.0).tail() == "" and "on course to rest within 2 x" in StopClock(2.0).tail()


@pytest.mark.parametrize("speed", [lambda t: 0.2, lambda t: -0.05 - 0.01 * t], ids=["constant", "speeding up"])
def test_a_stop_that_does_not_slow_faults_once_the_time_allowed_is_spent(speed):
    t = _first_expiry(speed, 3 * ALLOWED)
    assert t is not None and ALLOWED < t <= ALLOWED + DT


@pytest.mark.parametrize("period", [0.024, 0.3, 0.77])
def test_a_limit_cycle_faults_no_later_than_the_grace(period):
    # A brake that chatters across the deadband (issue 21's 24 ms cycle) has no trend in its speed; sampled at the
    # window's marks it may still look like slowing, so the grace is bounded.
    t = _first_expiry(lambda t: 0.05 * math.sin(2 * math.pi * t / period), 3 * ALLOWED)
    assert t is not None and ALLOWED < t <= GRACE * ALLOWED + DT


def test_a_new_stage_starts_a_new_clock():
    clock = StopClock()
    for i in range(int(2.5 * ALLOWED / DT)):
        if clock.expired(i * DT, 0.3, 0.0, ALLOWED):
            break
    else:
        pytest.fail("a stop that does not slow never expired")
    t1 = 10.0  # a later stage: its own time allowed, from its own start
    assert not clock.expired(t1 + DT, 0.3, t1, ALLOWED)
    assert not clock.expired(t1 + ALLOWED - DT, 0.3, t1, ALLOWED)


def _stage1b(o) -> tuple[float, float | None]:
    (span,) = [s for s in o.stages if s.name == "STAGE1B"]
    return span.t_start, span.t_end


def test_the_papers_stage1b_given_less_time_than_it_takes():
    arm, s0 = ArmParams(), ControllerSettings()
    start, goal = (math.pi / 5, math.pi / 4), (math.pi, math.pi / 6)
    free = predict(start, goal, arm, replace(s0, stage1b_timeout=1e3), 250.0)
    assert free.outcome.succeeded
    t0, t1 = _stage1b(free.outcome)
    assert t1 is not None
    took = t1 - t0
    # allowed 1/1.3 of what it takes: it is still slowing (the brake decelerates link 1 steadily), so it runs on,
    # and the move is the same to the bit
    slow = predict(start, goal, arm, replace(s0, stage1b_timeout=took / 1.3), 250.0)
    assert slow.outcome.succeeded
    assert (slow.trajectory.x[-1] == free.trajectory.x[-1]).all()
    assert _stage1b(slow.outcome) == (t0, t1)
    # with stop_grace 1 the limit is fixed, as the paper's controller had it
    fixed = predict(start, goal, arm, replace(s0, stage1b_timeout=took / 1.3, stop_grace=1.0), 250.0).outcome
    assert fixed.fault_kind is FaultKind.STAGE1B_TIMEOUT and fixed.reason.endswith(f"={took / 1.3} s")
    # allowed 1/2.5 of it: not on course to rest within twice that, so it faults when the time allowed is spent,
    # and names both limits
    short = took / 2.5
    cut = predict(start, goal, arm, replace(s0, stage1b_timeout=short), 250.0)
    o = cut.outcome
    assert o.fault_kind is FaultKind.STAGE1B_TIMEOUT
    assert f"stage1b_timeout={short} s" in o.reason and "on course to rest" in o.reason
    assert short < o.maneuver_time - t0 <= short + 2.0 / 250.0


def test_a_grace_below_one_is_refused_naming_the_field():
    with pytest.raises(ConfigError, match="stop_grace"):
        controller_config({"stop_grace": 0.5})
