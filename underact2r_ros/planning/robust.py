"""Robust vetting (ROS-free, pure): a plan is kept only if it also succeeds on arms a little off the belief.

A plan found on the controller's model succeeds there by construction; a real arm is never exactly that model.
Many plans that succeed on the model ride the effort limit through Stage 1a, or brake on the cone's very edge,
and fail on an arm whose viscous friction is 20% off or whose drive lags by 2 ms. Robust vetting runs the plan,
exactly as the controller will run it (the belief, its legs and gains), against a small set of perturbed arms:

- each of the seven parameters (c1, c2, c3, F1, F2, b1, b2) and each believed static-friction level ± u, its
  relative uncertainty (``vet_uncertainty``; 0.05 when nothing better is known);
- a believed tilt (g1 and g2 together) ± u;
- the drive: the believed delay + one control period (and − one, when the belief holds at least one), and the
  believed lag × 2 (when one is believed).

Each perturbed arm is a real plant (the exact stick–slip plant behind the perturbed drive), and success is judged
by its truth: the move succeeds, link 2 never broke away while held (the plant's own count), and the true final
joint errors are within the settings' final_tolerance. The first perturbation that breaks the plan is named, with
its reason, so that a refusal says what the plan could not stand.

Angles in rad, times in s, torques in N·m.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from underact2r_ros.control import laws
from underact2r_ros.control.coast import Coast
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.legs import final_error
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.drive import lagged_arm
from underact2r_ros.core.model import ArmParams, State
from underact2r_ros.core.native import picklable
from underact2r_ros.core.outcome import Outcome
from underact2r_ros.core.sensors import Sensor
from underact2r_ros.core.trajectory import Trajectory
from underact2r_ros.errors import ConfigError
from underact2r_ros.planning.rollout import AT_LIMIT, rollout

# The parameters every belief perturbs (relative), in the order they are tried: the held joint's friction and the
# coupling first, as those break plans most often (the cone's edge is F2 − c, its lever m12 = c2 + c3 cos q2).
PARAMETERS = ("F2", "c3", "c2", "c1", "b2", "b1", "F1")
# A planned move at the effort limit for more control periods in a row than this has no torque left for an arm
# that differs from the belief: worth a warning when it was not vetted.
SATURATION_WARNING = 5


@dataclass(frozen=True)
class Perturbation:
    """One arm to vet a plan against: name (what is off, in words), the arm (the plant's), and the plant's drive:
    delay and lag (s)."""

    name: str
    arm: ArmParams
    delay: float = 0.0
    lag: float = 0.0


def perturbations(model: ArmParams, settings: ControllerSettings, rate_hz: float) -> tuple[Perturbation, ...]:
    """The perturbed arms a plan is vetted against (none when settings.vet_uncertainty is 0).

    A perturbation that makes no physical arm (the inertia no longer positive definite) is left out: no real arm
    is like it."""
    u = settings.vet_uncertainty
    if u <= 0.0:
        return ()
    delay, lag, period = settings.drive_delay, settings.drive_lag, 1.0 / rate_hz
    out: list[Perturbation] = []

    def add(name: str, **changes: float) -> None:
        try:
            out.append(Perturbation(name, model.replace(**changes), delay, lag))
        except ConfigError:
            pass

    for sign in (-1.0, 1.0):
        pct = f"{100.0 * sign * u:+.3g}%"
        for name in PARAMETERS:
            add(f"{name} {pct}", **{name: getattr(model, name) * (1.0 + sign * u)})
        for name, level, coulomb in (("Fs1", model.Fs1, "F1"), ("Fs2", model.Fs2, "F2")):
            if level > 0.0:
                # Never below the Coulomb level: the arm would not be physical.
                add(f"{name} {pct}", **{name: max(level * (1.0 + sign * u), getattr(model, coulomb))})
        if model.g1 or model.g2:
            add(f"tilt {pct}", g1=model.g1 * (1.0 + sign * u), g2=model.g2 * (1.0 + sign * u))
    out.append(Perturbation(f"drive delay {1e3 * (delay + period):.3g} ms (one period more)", model,
                            delay + period, lag))
    if delay >= period:
        out.append(Perturbation(f"drive delay {1e3 * (delay - period):.3g} ms (one period less)", model,
                                delay - period, lag))
    if lag > 0.0:
        out.append(Perturbation(f"drive lag {2e3 * lag:.3g} ms (twice the belief)", model, delay, 2.0 * lag))
    return tuple(out)


def breaking_reason(p: Perturbation, start: tuple[float, float], goal: tuple[float, float], model: ArmParams,
                    settings: ControllerSettings, rate_hz: float, *, start_velocity: tuple[float, float] = (0.0, 0.0),
                    waypoints: Sequence[float] = (), leg_gains: Sequence[float] = (), via: float | None = None,
                    coast: Coast | None = None) -> str:
    """Why the plan (waypoints, leg_gains, via, coast: as TwoStageController.start) fails on the perturbed arm p, judged
    by its truth, or "" when it succeeds there. The controller believes model; the sensors are those the settings
    believe (noise from seed 0, as predict's). A plan that needs link 2 let go (max_releases) does not hold: run
    without."""
    settings = replace(settings, max_releases=0)
    plant = lagged_arm(p.arm, start, start_velocity, lag=p.lag, max_substep=min(1.0 / rate_hz, 4e-3))
    sensors = settings.sensors()
    o = rollout(plant, TwoStageController(model, settings), goal, rate_hz, delay=p.delay, record=False,
                sensor=None if sensors.ideal else Sensor(sensors, 0), waypoints=waypoints,
                leg_gains=leg_gains, via=via, coast=coast).outcome
    return truth_reason(o, plant.x, goal, model, settings)


def truth_reason(o: Outcome, x: State, goal: tuple[float, float], model: ArmParams,
                 settings: ControllerSettings, *, tolerance: float | None = None) -> str:
    """Why a simulated move failed by its plant's truth (x: the plant's true final state), or "" when it succeeded:
    the outcome, a slip the controller saw, a held breakaway only the plant counted, the true final joint error
    (rad; within tolerance, default settings.final_tolerance)."""
    tol = settings.final_tolerance if tolerance is None else tolerance
    if not o.succeeded:
        return o.reason or f"the move ended {o.outcome}"  # never "" for a move that did not succeed
    if o.link2_slipped:
        return "link 2 slipped while held (recovered)"
    if o.plant_link2_slipped:
        return "link 2 broke away while held (the plant's truth; below what the sensors see)"
    e1, e2, _ = final_error(model, settings, goal, x[0], x[1])  # as the move counts it, on the true state
    error = max(abs(e1), abs(e2))
    if not error <= tol:
        return f"true final joint error {error:.3g} rad above final_tolerance {tol:g} rad"
    return ""


def stop_reason(traj: Trajectory, model: ArmParams, settings: ControllerSettings) -> str:
    """Why a predicted move's Stage-1b stops would lose link 2 on an arm a little off the belief, or "": at some
    sample of a stop (Stage 1b, 0 < |q̇1| within laws.STOP_BAND dead bands) gravity on link 2 leaves the stop room for
    less joint-1 friction than settings.stop_friction before link 2 reaches F2 lowered by settings.vet_uncertainty.
    The believed arm, whose friction is F1 exactly, still holds link 2 there, so the prediction succeeds; an arm
    whose friction rises as it stops, as stop_stiction allows, loses link 2 unseen. On a level arm the room always
    suffices (m11/m12 > 2.6)."""
    need = settings.stop_friction(model)
    if need is None:
        return ""
    band, lim = laws.STOP_BAND * settings.deadband, model.F2 * (1.0 - settings.vet_uncertainty)
    for k, stage in enumerate(traj.stage):
        dq1 = float(traj.x[k, 2])
        if stage != "STAGE1B" or dq1 == 0.0 or abs(dq1) > band:
            continue
        q1, q2 = float(traj.x[k, 0]), float(traj.x[k, 1])
        cover = laws.stop_cover(model, q2, dq1, lim, q1=q1, stop_friction=need, stop_lim=model.F2 - settings.margin)
        if cover < need:
            return (f"loses link 2 on an arm whose joint-1 friction rises to stop_friction {need:.4g} N·m at its "
                    f"Stage-1b stop at q = ({q1:.4f}, {q2:.4f}) rad: gravity on link 2 leaves room for {cover:.4g} N·m")
    return ""


def saturated_periods(taus: Sequence[float], limit: float) -> int:
    """The longest run of periods whose command is at the effort limit (N·m; within rollout.AT_LIMIT of it)."""
    longest = run = 0
    edge = AT_LIMIT * limit
    for tau in taus:
        run = run + 1 if abs(tau) >= edge else 0
        longest = max(longest, run)
    return longest


picklable(Perturbation)
