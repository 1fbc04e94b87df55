"""Issue 5 side by side: Stage-2 time against the bound, per case and profile, on the plant."""

from __future__ import annotations

from common import ARM, table

from underact2r_ros.control import profiles
from underact2r_ros.control.settings import ControllerSettings
from underact2r_ros.planning.rollout import predict

CASES = [(0.0, 2.7, 0.52), (2.7, 0.0, 0.52), (0.0, 2.7, -0.52), (2.7, 0.0, -0.52), (0.0, 1.3, 0.0),
         (0.0, 0.4, 1.5), (3.0, 0.0, -1.5), (0.0, 1.0, 2.4)]


def run(quick: bool) -> str:
    rows = []
    for q10, q1d, q2d in CASES:
        s = q1d - q10
        pa = profiles.plan_paper(ARM, s, q2d, 0.01)
        to = profiles.plan_time_optimal(ARM, s, q2d, 0.01)
        sims = []
        for prof in ("paper", "time_optimal"):
            st = ControllerSettings(stage2_profile=prof, feedforward="sampled_exact")
            o = predict((q10, q2d), (q1d, q2d), ARM, st, rate_hz=250.0).outcome
            span = [x for x in o.stages if x.name == "STAGE2"][0]
            sims.append((span.t_end - span.t_start, o.outcome, abs(o.final_error[0])))
        rows.append((pa.case, f"{s:+.2f}", f"{q2d:+.2f}", f"{pa.T:.4f}", f"{to.T:.4f}", f"{pa.T / to.T:.3f}",
                     f"{sims[1][0]:.4f}", f"{sims[1][0] / to.T:.4f}", sims[1][1], sims[1][2]))
    t = table(["case", "s rad", "q2d rad", "paper T s", "bound T* s", "paper / bound", "time_optimal on plant s",
               "plant / bound", "outcome", "final |e q1| rad"], rows)
    return ("### Stage-2 time against the friction bound (c = 0.01 N m; plant at 250 Hz, sampled_exact "
            "feed-forward)\n\n"
            "The bound T* is the time-optimal rest-to-rest move with |m12 q̈1 + c3 sin(q2d) q̇1²| <= F2 − c at every "
            "instant (closed form; the tests check it against a brute-force integration). On the plant the Stage-2 "
            "duration is counted until both links are at rest.\n\n" + t)


if __name__ == "__main__":
    import sys

    from common import machine_info

    print(f"Machine: {machine_info()}\n")
    print(run("--quick" in sys.argv))
