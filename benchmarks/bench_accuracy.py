"""Accuracy: final errors against control rate for each strategy; the plant against its own substep."""

from __future__ import annotations

import time

import numpy as np
from common import ARM, PAPER_GOAL, PAPER_START, ROOT, STRATEGIES, pool_map, table

from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.core.drive import simulate_torques
from underact2r_ros.planning.rollout import predict

RATES = (100.0, 250.0, 500.0, 1000.0)
VARIANTS = {
    "paper law, paper method": ControllerSettings(),
    "bhat_bernstein, paper method": ControllerSettings(law="bhat_bernstein"),
    "paper law + sampled_exact": ControllerSettings(feedforward="sampled_exact"),
    "bhat_bernstein + sampled_exact": ControllerSettings(law="bhat_bernstein", feedforward="sampled_exact"),
    "recommended": STRATEGIES["recommended"],
}


def _one(args):
    name, rate = args
    o = predict(PAPER_START, PAPER_GOAL, ARM, VARIANTS[name], rate_hz=rate, max_substep=5e-4).outcome
    fe = o.final_error or (float("nan"),) * 3
    return name, rate, o.outcome, abs(fe[0]), abs(fe[1]), fe[2], o.maneuver_time


def errors_vs_rate(quick: bool) -> tuple[str, dict]:
    items = [(n, r) for n in VARIANTS for r in RATES]
    res = pool_map(_one, items, label="errors vs rate")
    rows = [(n, f"{r:g}", out, e1, e2, ee, T) for n, r, out, e1, e2, ee, T in res]
    by = {(n, r): (e1, e2) for n, r, _, e1, e2, _, _ in res}
    ratio_rows = []
    for law_name, exact_name in [("paper law, paper method", "paper law + sampled_exact"),
                                 ("bhat_bernstein, paper method", "bhat_bernstein + sampled_exact")]:
        for r in (100.0, 250.0):
            z, e = by[(law_name, r)], by[(exact_name, r)]
            ratio_rows.append((law_name.split(",")[0], f"{r:g}", z[0], e[0], z[0] / e[0] if e[0] else float("inf"),
                               max(z) / max(e)))
    t1 = table(["strategy", "control Hz", "outcome", "|e q1| rad", "|e q2| rad", "end-effector m", "move s"], rows)
    t2 = table(["law", "control Hz", "zoh |e q1|", "sampled_exact |e q1|", "q1 error ratio", "max-joint ratio"],
               ratio_rows)
    return t1, {"ratios": t2}


def plant_convergence(quick: bool) -> str:
    d = np.genfromtxt(ROOT / "test" / "data" / "open_loop_public.csv", delimiter=",", names=True)
    ref = np.column_stack([d["q1"], d["q2"], d["dq1"], d["dq2"]])
    q0 = (d["q1"][0], d["q2"][0])
    rows = []
    for sub in (1e-3, 5e-4) if quick else (1e-3, 5e-4, 2.5e-4, 1e-4):
        t0 = time.perf_counter()
        a = simulate_torques(ARM, q0, d["t"], d["tau"], max_substep=sub)
        wall = time.perf_counter() - t0
        b = simulate_torques(ARM, q0, d["t"], d["tau"], max_substep=sub / 10)
        rows.append((f"{sub * 1e3:g} ms", np.max(np.abs(a[:, :2] - b[:, :2])), np.max(np.abs(a[:, 2:] - b[:, 2:])),
                     np.max(np.abs(a[:, :2] - ref[:, :2])), wall))
    return table(["substep", "max |Δq| vs 10× finer, rad", "max |Δq̇| vs 10× finer, rad/s",
                  "max |Δq| vs independent reference, rad", "wall s for 8 s"], rows)


def run(quick: bool) -> str:
    t1, extra = errors_vs_rate(quick)
    return "\n\n".join([
        "### Final errors against control rate (paper's scenario, exact plant, 0.5 ms substeps)\n\n" + t1,
        "### Sampled-data-exact feed-forward against the paper's ZOH sampling (issue 5 §2: target ≥ 10×)\n\n"
        + extra["ratios"],
        "### Plant convergence on the open-loop profile (8 s, 6 link-2 and 4 link-1 stick/slip changes)\n\n"
        + plant_convergence(quick),
    ])


if __name__ == "__main__":
    import sys

    from common import machine_info

    print(f"Machine: {machine_info()}\n")
    print(run("--quick" in sys.argv))
