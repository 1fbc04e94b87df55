"""identify: find the arm's seven parameters (c1, c2, c3, F1, F2, b1, b2), offline, and write them as the
controller section of a params file.

    identify --out identified.yaml                     # excite the simulated plant (plant section), fit
    identify --params-file config/real_arm.yaml --out identified.yaml --plot validation.png
    identify --csv recorded.csv --validate-csv held_out.csv --out identified.yaml   # a recorded arm
    identify --csv first.csv --csv second.csv --out identified.yaml   # two excitations of it, fitted together
    identify --bag my_bag --out identified.yaml    # ros2 bag record -o my_bag /joint_states /effort_controller/commands

Offline, the true arm and its sensors are the ``underact2r_plant`` section; the excitation's settings
(identify_*) and the starting belief are the ``underact2r_controller`` section. A second, shorter
excitation with other phases is held out for validation: both models (the belief before and the
identified one) predict it open loop, and the errors are printed (and plotted with --plot). With
identify_excitations N, N excitations run back to back on the arm and are fitted together.

Exit codes: 0 identified, 1 the excitation faulted, 2 a bad argument or file, or a recording that does not identify
the arm (too short, uneven, not excited, not physical): one line with the reason, nothing written.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

import numpy as np

from underact2r_ros.cli.simulate import MAX_RATE_HZ, check_outputs
from underact2r_ros.config.files import load_params_file
from underact2r_ros.core.drive import make_arm
from underact2r_ros.core.sensors import Sensor
from underact2r_ros.errors import ConfigError
from underact2r_ros.identification.excitation import Excitation, experiment, held_out
from underact2r_ros.identification.fit import NAMES, controller_yaml, fit, validate
from underact2r_ros.identification.from_plant import excite
from underact2r_ros.identification.recording import Recording
from underact2r_ros.version import package_version

EXIT_FAILED, EXIT_BAD_ARGUMENT = 1, 2


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="identify", description=__doc__.split("\n\n")[0])
    p.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    p.add_argument("--params-file", action="append", default=[], metavar="FILE",
                   help="ROS 2 params YAML; repeat to stack files, later ones winning")
    p.add_argument("--csv", metavar="PATH", action="append", default=[],
                   help="fit this recording (columns t, tau, q1, q2: s, N m, rad) instead of exciting the simulated "
                        "plant; repeat to fit several excitations of the arm together")
    p.add_argument("--validate-csv", metavar="PATH", help="with --csv: a held-out recording (starting at rest)")
    p.add_argument("--bag", metavar="PATH", action="append", default=[],
                   help="fit this rosbag2 recording (MCAP or sqlite3; the folder with its metadata.yaml): joint states "
                        "and effort commands; repeat to fit several together")
    p.add_argument("--validate-bag", metavar="PATH", help="with --bag: a held-out recording (starting at rest)")
    p.add_argument("--states-topic", metavar="TOPIC", help="with --bag: the JointState topic (default: the one "
                                                           "ending in joint_states)")
    p.add_argument("--commands-topic", metavar="TOPIC", help="with --bag: the Float64MultiArray effort commands "
                                                             "(default: the one ending in commands, same namespace)")
    p.add_argument("--rate", type=float, help="offline excitation rate, Hz (default: expected_rate)")
    p.add_argument("--out", metavar="PATH", help="write the identified controller section here (else stdout)")
    p.add_argument("--record-csv", metavar="PATH", help="write the recording fitted (t, tau, q1, q2): the offline "
                                                        "excitation's, or the one read from --bag; of several, the "
                                                        "k-th (k >= 2) to PATH with -k before its extension")
    p.add_argument("--plot", metavar="PATH", help="write a PNG of the validation")
    return p


def _check_arguments(args) -> None:
    check_outputs(args, ("out", "record_csv", "plot"), ("plot",))
    if args.validate_csv and not args.csv:
        raise ConfigError("--validate-csv", "goes with --csv")
    if args.csv and args.bag:
        raise ConfigError("--bag", "give one recording: --csv or --bag")
    for flag in ("validate_bag", "states_topic", "commands_topic"):
        if getattr(args, flag) and not args.bag:
            raise ConfigError("--" + flag.replace("_", "-"), "goes with --bag")
    if args.rate is not None and not (np.isfinite(args.rate) and 0.0 < args.rate <= MAX_RATE_HZ):
        raise ConfigError("--rate", f"must be in (0, {MAX_RATE_HZ:g}] Hz, got {args.rate!r}")


def _read(path: str, flag: str) -> Recording:
    try:
        return Recording.read_csv(path)
    except OSError as exc:
        raise ConfigError(flag, f"cannot read {path!r}: {exc.strerror}") from exc


def _read_bags(args, joint_names) -> tuple[list[Recording], Recording | None]:
    from underact2r_ros.cli.bag_read import read_bag

    topics = {"states_topic": args.states_topic, "commands_topic": args.commands_topic}
    recs = []
    for path in args.bag:
        found = read_bag(path, joint_names, **topics)
        print(found.line())
        recs.append(found.recording)
    held = read_bag(args.validate_bag, joint_names, **topics).recording if args.validate_bag else None
    return recs, held


def _numbered(path: str, k: int) -> str:
    """PATH for the first recording, PATH with -k before its extension for the k-th."""
    if k == 1:
        return path
    stem, dot, ext = path.rpartition(".")
    return f"{stem}-{k}.{ext}" if dot and "/" not in ext else f"{path}-{k}"


def _excite(truth, belief, plant_cfg, settings, rate_hz: float) -> tuple[list[Recording], Recording]:
    """The offline excitations on the plant section's arm: settings.excitations of them on one arm, each after up
    to 10 s of rest (the later ones with other phases; up to the first that faults), and the held-out one on a
    fresh arm."""
    def arm():
        return make_arm(truth, plant_cfg.initial_positions, delay=plant_cfg.drive_delay, lag=plant_cfg.drive_lag,
                        max_substep=plant_cfg.max_substep)

    def sensor(k: int):
        return None if plant_cfg.sensors.ideal else Sensor(plant_cfg.sensors, plant_cfg.sensor_seed + k)

    # The held-out run keeps seed + 1, as with one excitation; the later ones take seeds past every run's.
    recs = excite(arm(), settings, belief, rate_hz, sensor_of=lambda k: sensor(0 if k == 0 else 1 + k),
                  settle_s=10.0)
    return recs, experiment(arm(), Excitation(held_out(settings), belief), rate_hz, sensor(1))


def motion_lines(rec: Recording) -> list[str]:
    """What the excitation did: duration, peak speeds and torque, and how much each joint slid each way."""
    lines = [f"excitation: {rec.t[-1] - rec.t[0]:.1f} s, {len(rec.t)} samples, peak |tau| "
             f"{np.max(np.abs(rec.tau)):.3g} N m" + (f"; FAULT: {rec.fault}" if rec.fault else "")]
    if rec.x is not None:
        v = rec.x[:, 2:]
        parts = [f"joint {i + 1}: peak {np.max(np.abs(v[:, i])):.2f} rad/s, sliding + {100 * np.mean(v[:, i] > 0):.0f}%"
                 f" - {100 * np.mean(v[:, i] < 0):.0f}%, stuck {100 * np.mean(v[:, i] == 0):.0f}%" for i in (0, 1)]
        lines.append("; ".join(parts) + f"; q2 spans {np.ptp(rec.x[:, 1]):.1f} rad")
    return lines


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        _check_arguments(args)
        plant_cfg, ctrl_cfg = load_params_file(args.params_file)
        truth = None
        if args.csv:
            recs = [_read(path, "--csv") for path in args.csv]
            held = _read(args.validate_csv, "--validate-csv") if args.validate_csv else None
        elif args.bag:
            recs, held = _read_bags(args, ctrl_cfg.joint_names)
        else:
            rate_hz = args.rate or ctrl_cfg.expected_rate
            if ctrl_cfg.fit.cutoff >= 0.4 * rate_hz:
                raise ConfigError("identify_cutoff", f"must be below 0.8 x Nyquist of --rate {rate_hz:g} Hz")
            truth = plant_cfg.arm
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_ARGUMENT
    belief = ctrl_cfg.arm
    if truth is not None:
        recs, held = _excite(truth, belief, plant_cfg, ctrl_cfg.excitation, rate_hz)
    for k, rec in enumerate(recs, start=1):
        if args.record_csv:
            rec.write_csv(_numbered(args.record_csv, k))
        print("\n".join(motion_lines(rec)))
        if rec.fault:
            print(f"failed: the excitation stopped: {rec.fault}", file=sys.stderr)
            return EXIT_FAILED
    try:
        # A simulated excitation is measured by the plant section's sensors: its breakaways are dated to their count.
        fs = ctrl_cfg.fit if truth is None else replace(ctrl_cfg.fit, resolution=plant_cfg.sensors.resolution(0))
        ident = fit(recs, belief, fs)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:  # ConfigError included
        # The data do not identify the arm: refused with the reason, nothing written.
        print(f"error: the recording cannot be fitted: {' '.join(str(exc).split())[:500]}", file=sys.stderr)
        return EXIT_BAD_ARGUMENT
    print(ident.table(truth))
    if held is not None:
        drive = ident.effects.drive if ident.effects is not None else None
        found = {"delay": drive.delay, "lag": drive.lag} if drive is not None else {}
        checks = [("belief before", validate(belief, held)), ("identified", validate(ident.arm, held, **found))]
        print("validation on a held-out excitation (open loop from rest):")
        for label, v in checks:
            print("  " + v.line(label))
        if args.plot:
            from underact2r_ros.cli.plot import plot_validation

            plot_validation(checks, args.plot, "held-out excitation: measured and predicted")
    source = ", ".join(args.csv or args.bag) or ("the simulated plant ("
                                      + ", ".join(f"{n} {getattr(truth, n):g}" for n in NAMES) + ")")
    text = controller_yaml(ident, f"identified by underact2r_ros identify from {source}")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text)
        print(f"wrote {args.out}")
    else:
        print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
