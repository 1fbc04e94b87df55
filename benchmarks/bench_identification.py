"""Identification (issue 11): how well the excitation and the fit find the arm, and what that buys.

Accuracy: 20 random true arms, each parameter drawn within ±30% of the paper's (any physical arm,
c1 c2 > c3², whether or not the two-stage method applies to it), identified from the default 50 s
excitation at 250 Hz, measured by 2^14-count encoders (positions only; velocity by difference for the
excitation's own tracking) and by ideal sensors. The excitation is driven by a belief 25% off in
friction. Target: every parameter within 2% (c1, c2, c3, b1, b2) and 3% (F1, F2) in >= 90% of arms.

End to end: the plant is the paper's arm with one parameter 25% off, the controller believes the paper's
values; it identifies the arm (2^14 encoders) and then runs the robustness goal set (section 4's pairs)
with the identified model. Success as in section 4: outcome success, true final joint errors <= 1e-2 rad,
link 2 never slipped. Target >= 95%.

    python benchmarks/bench_identification.py [--quick]
"""

from __future__ import annotations

import sys
import time
import zlib

import numpy as np
from common import ARM, STRATEGIES, goal_set, pool_map, table

from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.core.model import ArmParams, wrap_angle
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.core.sensors import Sensor, SensorModel
from underact2r_ros.errors import ConfigError
from underact2r_ros.identification.excitation import Excitation, experiment
from underact2r_ros.identification.fit import NAMES, fit
from underact2r_ros.identification.settings import ExcitationSettings
from underact2r_ros.planning.rollout import rollout

RATE = 250.0
ENCODERS = SensorModel(encoder_counts=(2 ** 14, 2 ** 14), velocity_source="difference")
TOL = {"c1": 0.02, "c2": 0.02, "c3": 0.02, "F1": 0.03, "F2": 0.03, "b1": 0.02, "b2": 0.02}
BELIEF = ARM.replace(F1=ARM.F1 * 1.25, b1=ARM.b1 * 0.75)
RECOMMENDED = STRATEGIES["recommended"]
SEED = 11011


def random_arm(rng: np.random.Generator) -> ArmParams:
    base = np.array([getattr(ARM, n) for n in NAMES])
    while True:
        try:
            return ArmParams(*(base * rng.uniform(0.7, 1.3, 7)))
        except ConfigError:
            continue


def identify(truth: ArmParams, belief: ArmParams, sensors: SensorModel | None, seed: int):
    """(identified arm, relative errors per parameter, condition number, q2 coverage, fault, seconds)."""
    t0 = time.process_time()
    plant = StickSlipPlant(truth, (0.3, 0.5))
    rec = experiment(plant, Excitation(ExcitationSettings(), belief), RATE, Sensor(sensors, seed) if sensors else None)
    ident = fit(rec, belief)
    err = {n: getattr(ident.arm, n) / getattr(truth, n) - 1.0 for n in NAMES}
    return ident.arm, err, ident.condition, ident.q2_coverage, rec.fault, time.process_time() - t0


def _accuracy(args):
    k, sensed = args
    truth = random_arm(np.random.default_rng([SEED, k]))
    _, err, cond, cov, fault, sec = identify(truth, BELIEF, ENCODERS if sensed else None, k)
    return k, sensed, truth, err, cond, cov, fault, sec


def _move(args):
    label, truth, model, k, start, goal = args
    plant = StickSlipPlant(truth, start)
    try:
        ctrl = TwoStageController(model, RECOMMENDED)
    except ConfigError as exc:
        return label, k, False, "the controller refuses the model: " + str(exc).split(":")[0] + " <= c3"
    o = rollout(plant, ctrl, goal, RATE, record=False).outcome
    x = plant.x
    e = max(abs(wrap_angle(x[0] - goal[0])), abs(wrap_angle(x[1] - goal[1])))
    ok = o.outcome == "success" and e <= 1e-2 and not o.link2_slipped
    why = "" if ok else (o.fault_kind.value if o.fault_kind else ("slipped" if o.link2_slipped else "final error"))
    return label, k, ok, why


def run(quick: bool) -> str:
    n_arms = 3 if quick else 20
    res = pool_map(_accuracy, [(k, s) for s in (True, False) for k in range(n_arms)], label="identify arms")
    rows, summary = [], []
    for sensed in (True, False):
        sub = [r for r in res if r[1] == sensed]
        ok = [all(abs(r[3][n]) <= TOL[n] for n in NAMES) for r in sub]
        errs = np.array([[100 * abs(r[3][n]) for n in NAMES] for r in sub])
        label = "2^14 counts/rev" if sensed else "ideal sensors"
        summary.append((label, f"{sum(ok)}/{len(sub)} ({100 * np.mean(ok):.0f}%)",
                        *[f"{np.median(errs[:, i]):.2f} / {np.max(errs[:, i]):.2f}" for i in range(7)],
                        f"{np.median([r[4] for r in sub]):.1f}", f"{np.median([r[5] for r in sub]):.2f}",
                        sum(1 for r in sub if r[6]), f"{np.median([r[7] for r in sub]):.1f}"))
        for r, good in zip(sub, ok, strict=True):
            rows.append((label, r[0], "yes" if r[2].method_applies() == "" else "no",
                         *[f"{100 * r[3][n]:+.2f}" for n in NAMES], f"{r[4]:.1f}", f"{r[5]:.2f}",
                         "ok" if good else "MISSED"))
    text = ["Accuracy (median / max |error| %, per parameter):\n",
            table(["sensors", "all within 2%/3%", *NAMES, "condition", "q2 coverage", "faults", "CPU s per arm"],
                  summary),
            "\n<details><summary>every arm (error %)</summary>\n",
            table(["sensors", "arm", "c2 > c3", *NAMES, "condition", "q2 coverage", "verdict"], rows),
            "\n</details>\n"]
    # End to end on section 4's goal set.
    import bench_robustness as robustness

    n_goals = 4 if quick else 200
    pairs, _ = goal_set(n_goals, robustness.COMPARED)
    conds = []
    for name in ("F1", "b1") if quick else ("F1", "b1", "F2", "b2", "c1", "c2", "c3"):
        for pct in (25, -25):
            truth = ARM.replace(**{name: getattr(ARM, name) * (1 + pct / 100)})
            conds.append((f"{name} {pct:+d}%", truth))
    idents = pool_map(_identify_condition, [(c, t) for c, t in conds], label="identify conditions")
    items = []
    for (cname, truth), (_, arm, _err) in zip(conds, idents, strict=True):
        items += [((cname, "identified"), truth, arm, k, s, g) for k, (s, g) in enumerate(pairs)]
    moves = pool_map(_move, items, label="end to end")
    agg: dict = {}
    for key, _, ok, why in moves:
        a = agg.setdefault(key, {"n": 0, "ok": 0, "why": {}})
        a["n"] += 1
        a["ok"] += ok
        if why:
            a["why"][why] = a["why"].get(why, 0) + 1
    e2e = []
    tot = [0, 0]
    for (cname, truth), (_, _arm, err) in zip(conds, idents, strict=True):
        applies = truth.method_applies() == ""
        a = agg[(cname, "identified")]
        cells = [f"{100 * a['ok'] / a['n']:.1f}%"]
        if applies:
            tot[0] += a["ok"]
            tot[1] += a["n"]
        worst = max(err, key=lambda n: abs(err[n]))
        faults = sorted(agg[(cname, "identified")]["why"].items(), key=lambda i: -i[1])[:2]
        why = ", ".join(f"{w} ({m})" for w, m in faults)
        e2e.append((cname, "yes" if applies else "no (c2 <= c3)", *cells, f"{worst} {100 * err[worst]:+.2f}%",
                    why or "–"))
    text += [f"\nEnd to end: section 4's goal set ({len(pairs)} pairs), recommended strategy, {RATE:g} Hz, the plant "
             "one parameter 25% off, the controller's model identified with 2^14-count encoders (the same conditions "
             "with the nominal model are section 4's ±25% rows, recommended strategy):\n",
             table(["true arm", "method applies", "success, identified model", "largest identification error",
                    "faults with the identified model"], e2e),
             f"\nOver the conditions where the method applies: {100 * tot[0] / tot[1]:.1f}% ({tot[1]} moves)."]
    return "\n".join(text)


def _identify_condition(args):
    cname, truth = args
    arm, err, _, _, _, _ = identify(truth, ARM, ENCODERS, zlib.crc32(cname.encode()))
    return cname, arm, err


if __name__ == "__main__":
    print(run("--quick" in sys.argv))
