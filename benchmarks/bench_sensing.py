"""Real sensors (issue 10): encoder counts, noise and differenced velocity, with and without an estimator.

The plant is measured through :class:`underact2r_ros.core.sensors.Sensor`; the controller is the recommended
strategy told what its sensors are. "none" takes the drive's velocity as it comes (what the package did
before: differenced counts); "model" is the Kalman filter around the stick-slip model, "lsq" the windowed
least-squares differentiator (both in underact2r_ros/estimation.py). Success: outcome success, link 2 never
slipped (neither seen by the controller nor in the true plant), true final joint errors <= 1e-2 rad.

    python benchmarks/bench_sensing.py [--quick]
"""

from __future__ import annotations

import math
import zlib
from collections import Counter
from dataclasses import replace

import numpy as np
from common import ARM, ROOT, SEED, STRATEGIES, goal_set, percentile, pool_map, table

from underact2r_ros.config.files import load_params_file
from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.core.model import wrap_angle
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.core.sensors import Sensor, SensorModel
from underact2r_ros.planning.rollout import rollout

RECOMMENDED = STRATEGIES["recommended"]
REAL_ARM = load_params_file([str(ROOT / "config" / "recommended.yaml"), str(ROOT / "config" / "real_arm.yaml")])

Q14, Q12 = 2 ** 14, 2 ** 12
SENSING = [
    # (label, counts, sigma rad, rate Hz)
    ("ideal sensors", 0, 0.0, 250.0),
    ("2^14 counts/rev, velocity by difference, 250 Hz", Q14, 0.0, 250.0),
    ("2^14 counts/rev, velocity by difference, 1 kHz", Q14, 0.0, 1000.0),
    ("2^12 counts/rev, velocity by difference, 250 Hz", Q12, 0.0, 250.0),
    ("σ = 1e-3 rad on positions, velocity by difference, 250 Hz", 0, 1e-3, 250.0),
]
ESTIMATORS = ("none", "model", "lsq")
MISMATCH = [(p, f) for p in ("F1", "F2", "b1", "b2", "c1", "c2", "c3") for f in (0.9, 1.1)]


def settings_for(counts: int, sigma: float, estimator: str):
    """The recommended strategy told its sensors; with an estimator also the sampled Stage-1a law."""
    if counts == 0 and sigma == 0.0:
        return RECOMMENDED if estimator == "none" else None
    vel = "difference"
    base = RECOMMENDED if estimator == "none" else REAL_ARM[1].settings
    return replace(base, encoder_counts=(counts, counts), position_noise=(sigma, sigma), velocity_source=vel,
                   estimator=estimator)


def _run(args):
    label, counts, sigma, rate, estimator, param, k, start, goal = args
    settings = settings_for(counts, sigma, estimator)
    sensors = SensorModel((counts, counts), (sigma, sigma), "exact" if counts == 0 and sigma == 0.0 else
                          "difference")
    arm = ARM if param is None else ARM.replace(**{param[0]: getattr(ARM, param[0]) * param[1]})
    seed = [SEED, k, counts, int(sigma * 1e9), int(rate), zlib.crc32(estimator.encode())]
    plant = StickSlipPlant(arm, start, max_substep=min(1.0 / rate, 4e-3))
    o = rollout(plant, TwoStageController(ARM, settings), goal, rate, sensor=Sensor(sensors, seed),
                record=False).outcome
    x = plant.x
    e = (abs(wrap_angle(x[0] - goal[0])), abs(wrap_angle(x[1] - goal[1])))
    ok = o.outcome == "success" and max(e) <= 1e-2 and not o.link2_slipped and not o.plant_link2_slipped
    if ok:
        why = ""
    elif o.outcome == "success":
        why = ("link 2 slipped (unseen)" if not o.link2_slipped else "slip seen, recovered") \
            if (o.link2_slipped or o.plant_link2_slipped) else "true final error > 1e-2"
    else:
        why = o.fault_kind.value if o.fault_kind else o.reason[:30]
    return label, estimator, param, ok, ok and max(e) <= 1e-3, max(e), o.maneuver_time, why


def run(quick: bool) -> str:
    n = 4 if quick else 200
    pairs, stats = goal_set(n, {"recommended": RECOMMENDED})
    items = []
    for label, counts, sigma, rate in SENSING:
        for est in ESTIMATORS:
            if settings_for(counts, sigma, est) is None:
                continue
            items += [(label, counts, sigma, rate, est, None, k, s, g) for k, (s, g) in enumerate(pairs)]
    for param in MISMATCH:
        items += [(SENSING[1][0], Q14, 0.0, 250.0, "model", param, k, s, g) for k, (s, g) in enumerate(pairs)]
        # the same mismatch on ideal sensors, for what the sensing costs
        items += [(SENSING[0][0], 0, 0.0, 250.0, "none", param, k, s, g) for k, (s, g) in enumerate(pairs)]
    res = pool_map(_run, items, label="sensing")
    agg: dict = {}
    for label, est, param, ok, ok3, e, T, why in res:
        a = agg.setdefault((label, est, param), {"n": 0, "ok": 0, "ok3": 0, "e": [], "T": [], "why": Counter()})
        a["n"] += 1
        a["ok"] += ok
        a["ok3"] += ok3
        a["e"].append(e)
        if T is not None:
            a["T"].append(T)
        if why:
            a["why"][why] += 1

    def row(key, name):
        a = agg[key]
        why = ", ".join(f"{w} ({m})" for w, m in a["why"].most_common(3)) or "–"
        return (name, key[1], f"{100 * a['ok'] / a['n']:.1f}%", f"{100 * a['ok3'] / a['n']:.1f}%",
                float(np.median(a["T"])) if a["T"] else math.nan, float(np.median(a["e"])),
                percentile(a["e"], 95), why)

    rows = [row((label, est, None), label) for label, c, s, _ in SENSING for est in ESTIMATORS
            if (label, est, None) in agg]
    head = ["sensing", "estimator", "success", "success ≤1e-3 rad", "median move s", "median error rad",
            "p95 error rad", "failures (count)"]
    mis = [row((SENSING[1][0], "model", p), f"{p[0]} {100 * (p[1] - 1):+.0f}%") for p in MISMATCH]
    tot = sum(agg[(SENSING[1][0], "model", p)]["n"] for p in MISMATCH)
    ok = sum(agg[(SENSING[1][0], "model", p)]["ok"] for p in MISMATCH)
    ok3 = sum(agg[(SENSING[1][0], "model", p)]["ok3"] for p in MISMATCH)
    ideal_ok = sum(agg[(SENSING[0][0], "none", p)]["ok"] for p in MISMATCH)
    ideal_tot = sum(agg[(SENSING[0][0], "none", p)]["n"] for p in MISMATCH)
    counts12 = agg[(SENSING[3][0], "model", None)]["e"]
    r12 = 2 * math.pi / Q12
    return (
        f"{len(pairs)} start/goal pairs (seed {SEED}) that the recommended strategy accepts on ideal sensors "
        f"({stats['accepted_by_all']} of {stats['candidates']} candidates). Plant: the nominal arm; "
        "noise drawn per run from a seed of the run's inputs.\n\n"
        + table(head, rows)
        + f"\n\n2^12 counts/rev with the model estimator: final joint error (largest of the two) median "
          f"{np.median(counts12) / r12:.2f} counts, p95 {percentile(counts12, 95) / r12:.2f} counts, max "
          f"{max(counts12) / r12:.2f} counts (1 count = {r12:.3g} rad).\n\n"
        + "### 2^14 counts/rev (velocity by difference, 250 Hz, model estimator) with ±10% single-parameter "
          "mismatch\n\n"
        + f"All together: {100 * ok / tot:.1f}% success, {100 * ok3 / tot:.1f}% within 1e-3 rad, of {tot} runs. "
          f"The same mismatch on ideal sensors (recommended strategy, no estimator): "
          f"{100 * ideal_ok / ideal_tot:.1f}% of {ideal_tot}.\n\n"
        + table(["plant parameter"] + head[1:], mis))


if __name__ == "__main__":
    import sys

    from common import machine_info

    print(f"Machine: {machine_info()}\n")
    print(run("--quick" in sys.argv))
