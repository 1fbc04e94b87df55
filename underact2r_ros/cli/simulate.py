"""Offline simulator: the paper's scenario (or yours) end to end, no ROS.

    python -m underact2r_ros.cli.simulate                      # the paper's scenario
    python -m underact2r_ros.cli.simulate --law bhat_bernstein --json out.json --csv out.csv --plot out.png
    python -m underact2r_ros.cli.simulate --torque-csv profile.csv --csv traj.csv   # open loop

The plant uses the ``underact2r_plant`` section of the params file (the true
arm), the controller the ``underact2r_controller`` section (its belief).

Exit codes: 0 success, 1 the move faulted, 2 a bad argument or parameter file,
3 the goal was refused (predicted to fail against the controller's model, even as a multi-leg plan;
``--force`` runs a --goal anyway, as the single maneuver).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
from dataclasses import replace

import numpy as np

from underact2r_ros.cli.bag_write import check_bag_output
from underact2r_ros.config.files import load_params_file, read_sections
from underact2r_ros.control.coast import Coast
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.core.drive import make_arm
from underact2r_ros.core.model import kinetic_energy
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.core.sensors import Sensor
from underact2r_ros.core.trajectory import Trajectory
from underact2r_ros.errors import ConfigError, GoalRefused
from underact2r_ros.planning.goals import check_joint_goal, check_point_goal
from underact2r_ros.planning.planner import Plan, PlanRequest, plan_joint_goal, plan_point_goal, replanner
from underact2r_ros.planning.robust import SATURATION_WARNING, saturated_periods
from underact2r_ros.planning.rollout import rollout, time_budget
from underact2r_ros.version import package_version

PAPER_GOAL = (math.pi, math.pi / 6)
MAX_RATE_HZ = 100_000.0
# What one recorded control period costs in memory, bytes: tracemalloc's peak for the paper's move at
# 1 kHz is about 300 per row on CPython 3.11 (lists of floats and states, then the arrays); rounded up.
BYTES_PER_ROW = 400
EXIT_FAULT, EXIT_BAD_ARGUMENT, EXIT_REFUSED = 1, 2, 3


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="simulate", description=__doc__.split("\n\n")[0])
    p.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    p.add_argument("--params-file", action="append", default=[], metavar="FILE",
                   help="ROS 2 params YAML; repeat to stack files, later ones winning (default: built-in paper values)")
    p.add_argument("--start", nargs=2, type=float, metavar=("Q1", "Q2"),
                   help="start angles, rad (default: the plant's initial_positions)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--goal", nargs=2, type=float, metavar=("Q1", "Q2"), help="goal angles, rad (default: pi, pi/6)")
    g.add_argument("--goal-point", nargs=2, type=float, metavar=("X", "Y"), help="goal end-effector point, m")
    p.add_argument("--law", choices=("paper", "bhat_bernstein"), help="Stage-1a law (overrides the params file)")
    p.add_argument("--rate", type=float, default=1000.0,
                   help=f"control rate, Hz (default 1000; at most {MAX_RATE_HZ:g})")
    p.add_argument("--no-plan", action="store_true",
                   help="the single two-stage maneuver only (no multi-leg plan; the paper's method)")
    p.add_argument("--force", action="store_true",
                   help="run a --goal even when it is predicted to fail (it is vetted like --goal-point otherwise)")
    p.add_argument("--json", metavar="PATH", help="write the outcome as JSON")
    p.add_argument("--csv", metavar="PATH", help="write the trajectory: t, tau, q1, q2, dq1, dq2, stage")
    p.add_argument("--plot", metavar="PATH", help="write a PNG like the paper's Fig. 3")
    p.add_argument("--animate", metavar="PATH", help="write a GIF of the arm moving (the elbow: stuck or sliding)")
    p.add_argument("--bag", metavar="PATH", help="write the run as a rosbag2 recording (MCAP, a new folder) with the "
                                               "nodes' ROS 2 message types, for Foxglove, PlotJuggler, ros2 bag play")
    p.add_argument("--torque-csv", metavar="PATH",
                   help="open loop: apply this file's (t, tau) rows, each held until the next row's t")
    return p


def _write_csv(path: str, traj: Trajectory) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["t", "tau", "q1", "q2", "dq1", "dq2", "stage"])
        for k in range(len(traj.t)):
            w.writerow([f"{traj.t[k]:.9f}", repr(float(traj.tau[k]))] + [repr(float(v)) for v in traj.x[k]]
                       + [traj.stage[k]])


def _read_torque_csv(path: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise ConfigError("--torque-csv", f"cannot read {path!r}: {exc.strerror}") from exc
    if not rows or "t" not in rows[0] or "tau" not in rows[0]:
        raise ConfigError("--torque-csv", f"{path!r} needs a header with columns t and tau and at least one row")
    try:
        t = np.array([float(r["t"]) for r in rows])
        tau = np.array([float(r["tau"]) for r in rows])
    except (TypeError, ValueError) as exc:
        raise ConfigError("--torque-csv", f"{path!r} has a non-numeric t or tau: {exc}") from exc
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(tau))):
        raise ConfigError("--torque-csv", "t and tau must be finite")
    if len(t) > 1 and not np.all(np.diff(t) > 0.0):
        raise ConfigError("--torque-csv", "t must be strictly increasing")
    return t, tau


def run_open_loop(args, plant_cfg) -> int:
    t, tau = _read_torque_csv(args.torque_csv)
    start = tuple(args.start) if args.start else plant_cfg.initial_positions
    plant = StickSlipPlant(plant_cfg.arm, start, max_substep=plant_cfg.max_substep, t0=float(t[0]))
    lim = plant_cfg.effort_limit
    applied = np.clip(tau, -lim, lim)  # as the plant node would apply them
    clamped = int(np.count_nonzero(applied != tau))
    # Pictures want the motion between the rows too: then each held row is stepped in pieces of at
    # most 5 ms (the same constant torque, so the same physics) and every piece is kept for them.
    dense = bool(args.plot or args.animate)
    xs = np.empty((len(t), 4))
    ts_d, tau_d, xs_d = [], [], []
    for k in range(len(t)):
        xs[k] = plant.x
        if k + 1 < len(t):
            span = float(t[k + 1] - t[k])
            n = max(1, math.ceil(span / 5e-3)) if dense else 1
            for i in range(n):
                if dense:
                    ts_d.append(float(t[k]) + i * span / n)
                    tau_d.append(float(applied[k]))
                    xs_d.append(plant.x)
                plant.step(float(applied[k]), span / n)
    traj = Trajectory(t, applied, xs, ["OPEN_LOOP"] * len(t))
    if dense:
        ts_d.append(float(t[-1]))
        tau_d.append(float(applied[-1]))
        xs_d.append(plant.x)
        picture = Trajectory(np.array(ts_d), np.array(tau_d), np.array(xs_d), ["OPEN_LOOP"] * len(ts_d))
    st = plant.state
    ke = kinetic_energy(plant_cfg.arm, st.q[1], st.dq[0], st.dq[1])
    summary = {
        "mode": "open_loop",
        "rows": len(t),
        "t_end": float(t[-1]),
        "final_state": {"q1": st.q[0], "q2": st.q[1], "dq1": st.dq[0], "dq2": st.dq[1]},
        "work_in": st.work_in,
        "dissipated": st.dissipated,
        "kinetic_energy": ke,
        "stick_slip_transitions": {"joint1": plant.transitions[0], "joint2": plant.transitions[1]},
        "clamped_rows": clamped,
    }
    print(f"open loop: {len(t)} torque rows over {t[-1] - t[0]:.3f} s from q = ({start[0]:.4f}, {start[1]:.4f}) rad")
    if clamped:
        print(f"warning: {clamped} torque rows exceed effort_limit={lim} N m and were clamped to it "
              f"(the CSV's tau column has the applied torque)")
    print(f"final q = ({st.q[0]:.6f}, {st.q[1]:.6f}) rad, dq = ({st.dq[0]:.3g}, {st.dq[1]:.3g}) rad/s")
    print(f"stick/slip transitions: joint 1 {plant.transitions[0]}, joint 2 {plant.transitions[1]}")
    print(f"energy: work in {st.work_in:.6f} J = kinetic {ke:.6f} J + dissipated {st.dissipated:.6f} J "
          f"(residual {st.work_in - ke - st.dissipated:.2e} J)")
    title = (f"open loop: {len(t)} torque rows, start ({start[0]:.3f}, {start[1]:.3f}) rad; "
             f"stick/slip: joint 1 {plant.transitions[0]}, joint 2 {plant.transitions[1]}")
    _outputs(args, traj, summary, title, plant_cfg.arm, events=list(plant.events),
             picture=picture if dense else None)
    _bag(args, traj, plant_cfg, None, summary)
    return 0


def check_outputs(args, flags=("json", "csv", "plot", "animate"), pictures=("plot", "animate")) -> None:
    """Before any simulating: every output's folder exists and is writable, and the picture flags have
    matplotlib. flags, pictures: argparse attribute names (``record_csv`` is ``--record-csv``)."""
    for flag in flags:
        path = getattr(args, flag)
        if path is None:
            continue
        name = "--" + flag.replace("_", "-")
        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder):
            raise ConfigError(name, f"folder {folder!r} does not exist")
        if not os.access(folder, os.W_OK):
            raise ConfigError(name, f"folder {folder!r} is not writable")
    for flag in pictures:
        if getattr(args, flag):
            try:
                import matplotlib  # noqa: F401
                import PIL  # noqa: F401  (matplotlib's own dependency; the GIF writer uses it)
            except ImportError:
                raise ConfigError("--" + flag, "needs matplotlib: pip install 'underact2r_ros[plot]'") from None


def _check_memory(rate_hz: float, seconds: float) -> None:
    """Refuse a run whose recorded trajectory would not fit in the memory available now."""
    need = rate_hz * seconds * BYTES_PER_ROW
    try:
        avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not Linux
        return
    if need > 0.5 * avail:
        raise ConfigError("--rate", f"{rate_hz:g} Hz over the move's time budget of {seconds:.0f} s would record "
                                    f"{rate_hz * seconds:.3g} periods, about {need / 2**30:.1f} GiB; "
                                    f"{avail / 2**30:.1f} GiB are available: lower --rate")


def _outputs(args, traj: Trajectory, doc: dict, title: str, arm, goal=None, margin=None, events=None,
             picture: Trajectory | None = None) -> None:
    """Write what was asked for; ``picture`` (default traj) is what the plot and the animation show."""
    picture = traj if picture is None else picture
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=2)
    if args.csv:
        _write_csv(args.csv, traj)
    if args.plot:
        from underact2r_ros.cli import plot

        if events is not None:
            plot.plot_open_loop(picture, events, args.plot, title)
        else:
            plot.plot_trajectory(picture, args.plot, title, arm, goal, margin)
    if args.animate:
        from underact2r_ros.cli.plot import animate_arm

        animate_arm(picture, arm, args.animate, goal)


def _bag(args, traj: Trajectory, plant_cfg, goal, doc: dict) -> None:
    if not args.bag:
        return
    from underact2r_ros.cli.bag_write import write_run_bag
    from underact2r_ros.core.urdf import arm_urdf

    shifted = Trajectory(traj.t - traj.t[0], traj.tau, traj.x, traj.stage)
    outcome = doc if goal is not None else {"outcome": "success", "reason": "", **doc}  # open loop: no goal
    n = write_run_bag(args.bag, shifted, arm=plant_cfg.arm, joint_names=plant_cfg.joint_names,
                      frame_id=plant_cfg.frame_id, goal=goal,
                      urdf=arm_urdf(plant_cfg.arm, plant_cfg.joint_names, plant_cfg.frame_id,
                                    physical=plant_cfg.physical), outcome=outcome)
    print(f"wrote {args.bag} ({n} messages, MCAP)")


def summary_lines(o, settings) -> list[str]:
    """A short human summary of an Outcome."""
    lines = [
        f"law {o.law}, control {o.control_rate_hz:g} Hz; start ({o.start[0]:.4f}, {o.start[1]:.4f}) rad "
        f"-> goal ({o.goal[0]:.4f}, {o.goal[1]:.4f}) rad",
    ]
    legs = {g.t_start: g for g in o.legs} if len(o.legs) > 1 else {}
    for s in o.stages:
        if s.t_start in legs:
            g = legs[s.t_start]
            lines.append(f" leg {g.index + 1} of {len(o.legs)}: link 2 to {g.q2d:.4f} rad")
        end = f"{s.t_end:8.3f}" if s.t_end is not None else "     ..."
        lines.append(f"  {s.name:<8} {s.t_start:8.3f} -> {end} s")
    if o.stage2_case is not None:
        lines.append(f"stage 2: case {o.stage2_case}, q10 = {o.q10:.4f} rad, alpha = {o.alpha:.5f} rad/s^2, "
                     f"T = {o.stage2_time:.3f} s")
    if o.final_error is not None:
        e = o.final_error
        lines.append(f"final error: q1 {e[0]:.2e} rad, q2 {e[1]:.2e} rad, end effector {e[2]:.2e} m")
    if o.maneuver_time is not None:
        lines.append(f"maneuver time {o.maneuver_time:.3f} s")
    truth = "" if o.plant_link2_slipped is None else f" (plant: {'yes' if o.plant_link2_slipped else 'no'})"
    lines.append(f"peak |tau| {o.peak_torque:.4f} N m; max coupling {o.max_coupling_ratio:.4f} F2; "
                 f"link 2 slipped: {'yes' if o.link2_slipped else 'no'}{truth}"
                 + (f" (recovered {o.recoveries}x)" if o.recoveries else ""))
    if o.releases:
        lines.append(f"link 2 let go on purpose {o.releases}x where the Stage-1b brake could not hold it, and placed "
                     "again (max_releases)")
    if o.replans:
        lines.append(f"planned again {o.replans}x on the way, on a belief revised by what the arm did "
                     "(disturbance_replan)")
    lines.append("strategy: " + settings.strategy())
    lines.append("tolerances: q2 {q2_tolerance:g} rad, dq2 {dq2_tolerance:g} rad/s, rest {rest_velocity:g} rad/s, "
                 "slip {slip_tolerance:g} rad, final {final_tolerance:g} rad, c {margin:g} N m, "
                 "eps {deadband:g} rad/s".format(**o.tolerances))
    lines.append(f"outcome: {o.outcome}" + (f" ({o.reason})" if o.reason else ""))
    return lines


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if not (math.isfinite(args.rate) and 0.0 < args.rate <= MAX_RATE_HZ):
            raise ConfigError("--rate", f"must be in (0, {MAX_RATE_HZ:g}] Hz, got {args.rate!r}")
        for flag in ("start", "goal", "goal_point"):
            v = getattr(args, flag)
            if v is not None and not all(math.isfinite(x) for x in v):
                raise ConfigError("--" + flag.replace("_", "-"), f"must be finite, got {v!r}")
        if args.torque_csv and (args.goal or args.goal_point or args.force or args.no_plan):
            raise ConfigError("--torque-csv", "runs open loop: --goal, --goal-point, --force and --no-plan do not "
                                              "apply to it; leave them out")
        if args.force and args.goal_point:
            raise ConfigError("--force", "applies to --goal only: a --goal-point is always planned (both elbows)")
        check_outputs(args)
        check_bag_output(args.bag)
        plant_cfg, ctrl_cfg = load_params_file(args.params_file)
        for f in args.params_file:
            if not any(read_sections(f).values()):
                print(f"warning: params file {f!r} sets no parameter of either node: running on defaults",
                      file=sys.stderr)
        if args.torque_csv:
            return run_open_loop(args, plant_cfg)
        settings = ctrl_cfg.settings if args.law is None else replace(ctrl_cfg.settings, law=args.law)
        _check_memory(args.rate, time_budget(settings))
        start = tuple(args.start) if args.start else plant_cfg.initial_positions
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_ARGUMENT
    legs = 1 if args.no_plan else ctrl_cfg.plan_max_legs
    request = PlanRequest(start, ctrl_cfg.arm, settings, args.rate, max_legs=legs, budget=ctrl_cfg.plan_budget,
                          max_rollouts=ctrl_cfg.plan_rollouts)
    waypoints: tuple[float, ...] = ()
    gains: tuple[float, ...] = ()
    via: float | None = None
    coast: Coast | None = None
    plan: Plan | None = None
    try:
        # The move services' own checks (finite, within 100 rad or 1000 m): the same goal, the same answer.
        if args.goal_point:
            check_point_goal(*args.goal_point)
        elif args.goal:
            check_joint_goal(*args.goal)
        if args.goal_point:
            plan = plan_point_goal(tuple(args.goal_point), request)
            goal, waypoints, gains, via = plan.goal, plan.waypoints, plan.gains, plan.via
            coast = plan.coast
        else:
            goal = tuple(args.goal) if args.goal else PAPER_GOAL
            if not args.force:
                plan = plan_joint_goal(goal, request)
                waypoints, gains, via, coast = plan.waypoints, plan.gains, plan.via, plan.coast
    except GoalRefused as exc:
        hint = "" if args.goal_point or "out of range" in str(exc) else " (--force runs it anyway)"
        print(f"refused: {exc}{hint}", file=sys.stderr)
        return EXIT_REFUSED
    if waypoints and plan is not None:
        print(f"planned: {len(waypoints) + 1} legs, elbow waypoints "
              + ", ".join(f"{w:.4f}" for w in waypoints) + f" rad (planned in {plan.planning_time:.2f} s)")
    if via is not None:
        print(f"planned: link 1 first moved to q1 = {via:.4f} rad with the elbow held (a pre-move: gravity on link 2 "
              f"then aids the brakes)")
    if coast is not None:
        print(f"planned: a coast, link 1 thrown {coast.throw:+.4f} rad in {coast.throw_time:.4f} s"
              + (f" after a carry of {coast.carry:+.4f} rad" if coast.carry else "")
              + " and held, link 2 coasting to rest at the goal's elbow")
    if plan is not None and plan.vetted:
        print(f"vetted: the plan also succeeds on {plan.vetted} perturbed arms (vet_uncertainty "
              f"{settings.vet_uncertainty:g}; planned in {plan.planning_time:.2f} s)")
    if plan is not None and plan.fragile:
        print(f"warning: no plan holds on every perturbed arm (vet_policy prefer): {plan.fragile}", file=sys.stderr)
    if plan is not None and not plan.vetted:  # (a vetted plan was tried on arms that differ)
        sat = saturated_periods(plan.prediction.trajectory.tau.tolist(), settings.effort_limit)
        if sat > SATURATION_WARNING:
            print(f"warning: the planned move rides the effort limit for {sat} control periods in a row: it has "
                  f"no torque left for an arm that differs from the belief (vet_uncertainty vets plans against "
                  f"that)", file=sys.stderr)
    arm = make_arm(plant_cfg.arm, start, delay=plant_cfg.drive_delay, lag=plant_cfg.drive_lag,
                   max_substep=plant_cfg.max_substep)
    # The plant section's sensors measure the arm (ideal by default; config/real_arm.yaml has encoders).
    sensor = None if plant_cfg.sensors.ideal else Sensor(plant_cfg.sensors, plant_cfg.sensor_seed)
    # A planned move may plan its rest again on a belief revised on the way (under disturbance_replan).
    again = replanner(goal, request) if plan is not None else None
    pred = rollout(arm, TwoStageController(ctrl_cfg.arm, settings), goal, args.rate, sensor=sensor,
                   waypoints=waypoints, leg_gains=gains, replan=again, via=via, coast=coast)
    o = pred.outcome
    print("\n".join(summary_lines(o, settings)))
    title = (f"law {o.law}, {o.control_rate_hz:g} Hz: ({o.start[0]:.3f}, {o.start[1]:.3f}) -> "
             f"({goal[0]:.3f}, {goal[1]:.3f}) rad, {o.outcome}"
             + (f", stage-2 case {o.stage2_case}" if o.stage2_case else ""))
    doc = o.to_dict()
    last = pred.trajectory.x[-1]
    doc["final_state"] = {"q1": float(last[0]), "q2": float(last[1]), "dq1": float(last[2]), "dq2": float(last[3])}
    _outputs(args, pred.trajectory, doc, title, ctrl_cfg.arm, goal, settings.margin)
    _bag(args, pred.trajectory, plant_cfg, goal, doc)
    return 0 if o.succeeded else EXIT_FAULT


if __name__ == "__main__":
    sys.exit(main())
