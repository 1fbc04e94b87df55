"""Speed: offline real-time factor, per-call costs, predict() time, ROS round trips and realtime rate."""

from __future__ import annotations

import math
import time

import numpy as np
from common import ARM, PAPER_GOAL, PAPER_START, STRATEGIES, percentile, table

from underact2r_ros.control.controller import TwoStageController
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.planning.rollout import predict, rollout


def realtime_factor(quick: bool) -> str:
    rows = []
    for law in ("paper", "bhat_bernstein"):
        for rate in (1000.0, 250.0):
            reps = 1 if quick else 3
            best = math.inf
            for _ in range(reps):
                plant = StickSlipPlant(ARM, PAPER_START, max_substep=5e-4)
                t0 = time.perf_counter()
                pred = rollout(plant, TwoStageController(ARM, ControllerSettings(law=law)), PAPER_GOAL, rate)
                best = min(best, time.perf_counter() - t0)
            sim = pred.outcome.maneuver_time
            rows.append((law, f"{rate:g}", sim, best, sim / best))
    return table(["law", "control Hz", "simulated s", "wall s", "real-time factor"], rows)


def per_call_costs(quick: bool) -> str:
    """µs per plant step (one 1 ms ZOH period, 0.5 ms substeps) and per controller update, over the paper move."""
    rows = []
    for law in ("paper", "bhat_bernstein"):
        plant = StickSlipPlant(ARM, PAPER_START, max_substep=5e-4)
        ctrl = TwoStageController(ARM, ControllerSettings(law=law))
        ctrl.start(PAPER_GOAL, 0.0, plant.x)
        tp, tc = [], []
        k = 0
        pc = time.perf_counter_ns
        while ctrl.busy:
            x = plant.x
            a = pc()
            tau = ctrl.update(k * 1e-3, x)
            b = pc()
            plant.step(tau, 1e-3)
            c = pc()
            tc.append((b - a) / 1e3)
            tp.append((c - b) / 1e3)
            k += 1
        rows.append((law, "plant step (1 ms)", len(tp), np.median(tp), percentile(tp, 99)))
        rows.append((law, "controller update", len(tc), np.median(tc), percentile(tc, 99)))
    return table(["law", "call", "calls", "median µs", "p99 µs"], rows)


def predict_cost(quick: bool) -> str:
    rows = []
    variants = [("paper", ControllerSettings()), ("paper, bhat_bernstein", ControllerSettings(law="bhat_bernstein")),
                ("recommended", STRATEGIES["recommended"])]
    for name, st in variants:
        ts = []
        for _ in range(2 if quick else 5):
            t0 = time.perf_counter()
            o = predict(PAPER_START, PAPER_GOAL, ARM, st, rate_hz=250.0).outcome
            ts.append(time.perf_counter() - t0)
        rows.append((name, o.maneuver_time, 1e3 * float(np.median(ts))))
    return table(["strategy", "predicted move s", "predict() ms at 250 Hz"], rows)


def ros_rates(quick: bool) -> str:
    try:
        from underact2r_ros.ros.harness import Harness
    except ImportError as exc:
        return f"(skipped: ROS 2 Python packages not installed: {exc})"
    dur = 1.5 if quick else 5.0
    rows = []
    with Harness() as h:
        time.sleep(0.5)
        n0, t0 = h.plant.published, time.monotonic()
        time.sleep(dur)
        n1, t1 = h.plant.published, time.monotonic()
        rt = (n1 - n0) / (t1 - t0)
        rows.append(("lockstep", "–", rt, "–", f"{rt / h.plant.cfg.publish_rate:.1f}× real time at 250 Hz"))
    for rate in (250.0, 500.0, 1000.0):
        with Harness(step_mode="realtime", plant={"publish_rate": rate}) as h:
            time.sleep(0.5)
            h.plant.worst_gap = 0.0
            n0, t0 = h.plant.published, time.monotonic()
            time.sleep(dur)
            n1, t1 = h.plant.published, time.monotonic()
            rows.append(("realtime", f"{rate:g}", (n1 - n0) / (t1 - t0), 1e3 * h.plant.worst_gap,
                         f"overruns {h.plant.overruns}"))
    return table(["mode", "publish Hz asked", "round trips (states) /s", "worst gap ms", "note"], rows)


def run(quick: bool) -> str:
    parts = [
        "### Offline real-time factor (paper's scenario, exact plant with 0.5 ms substeps)\n\n"
        + realtime_factor(quick),
        "### Cost per call over the paper's move at 1 kHz\n\n" + per_call_costs(quick),
        "### One predict() rollout (what the move service pays per goal; one RK4 step per period)\n\n"
        + predict_cost(quick),
        "### Through ROS (plant, controller and client in one process, SingleThreadedExecutor)\n\n" + ros_rates(quick),
    ]
    return "\n\n".join(parts)


if __name__ == "__main__":
    import sys

    from common import machine_info

    print(f"Machine: {machine_info()}\n")
    print(run("--quick" in sys.argv))
