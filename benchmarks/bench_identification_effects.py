"""Identification of the real-arm effects (issue 20): how well the fit finds gravity, both joints' static
friction and the drive's delay and lag, beside the seven parameters.

20 random arms: the seven parameters within ±30% of the paper's, a tilt up to 1° towards a uniform direction (mass
moments [2.0, 1.05] kg m, each ±30%), Fs1 1.0–1.5 F1 and Fs2 1.0–1.5 F2, a delay of 0–8 ms and a lag of 0–10 ms,
a Stribeck velocity of 0.004–0.025 rad/s (log-uniform); each identified from a 60 s excitation at 250 Hz through
2^14-count encoders, and again through ideal position sensors. Targets (issue 20): the seven within 3%; g1, g2
within 5% (or 2e-3 N m if smaller); φ within 3° where g2 > 0.1 F2; Fs within 5%; the Stribeck velocity where the
data support it (counted here: within 10%); delay within 1 ms; lag within 2 ms; the identified arm predicts a
held-out excitation >= 5x better (RMS) than the nominal belief. A second table says what the identified arm takes:
how many static levels are adopted, how many of those are more than 5% off (a wrong belief), and the breakaways
each joint used; --detail prints each arm's levels, their errors and the Stribeck velocity. --issue-arms draws no
Stribeck velocity (the arms keep the belief's 0.01 rad/s): the issue's own list of what its 20 arms vary, which
leaves it out; the default draws it as well, a harder test (through encoders a breakaway fixes a combination of
the static level and vs).

--excitations N fits N excitations of the arm together (each 60 s, its own phases; the later ones run on from where
the one before left the arm, after a rest), one recording in the fit each.

    python benchmarks/bench_identification_effects.py [--quick] [--detail] [--issue-arms] [--excitations N]
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import replace

import numpy as np
from common import pool_map, table

from underact2r_ros.core.drive import make_arm
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.sensors import Sensor, SensorModel
from underact2r_ros.errors import ConfigError
from underact2r_ros.identification.excitation import Excitation, experiment, held_out
from underact2r_ros.identification.fit import NAMES, fit, validate
from underact2r_ros.identification.from_plant import excite
from underact2r_ros.identification.settings import ExcitationSettings, FitSettings

RATE = 250.0
ENCODERS = SensorModel(encoder_counts=(2 ** 14, 2 ** 14), velocity_source="difference")
EXCITATION = ExcitationSettings(duration=60.0)


def random_case(k: int, draw_vs: bool = True) -> tuple[ArmParams, float, float]:
    rng = np.random.default_rng(1000 + k)
    base = ArmParams()
    while True:
        try:
            arm = ArmParams(*(np.array([getattr(base, n) for n in NAMES]) * rng.uniform(0.7, 1.3, 7)))
            break
        except ConfigError:
            continue
    tilt = math.radians(rng.uniform(0.0, 1.0))
    moments = np.array([2.0, 1.05]) * rng.uniform(0.7, 1.3, 2)
    arm = arm.with_tilt(tilt, rng.uniform(-math.pi, math.pi), *moments)
    arm = arm.replace(Fs1=arm.F1 * rng.uniform(1.0, 1.5))
    delay, lag = float(rng.uniform(0.0, 0.008)), float(rng.uniform(0.0, 0.010))
    # Joint 2's static friction and then the Stribeck velocity are drawn last, so the arms' other values are those
    # of the runs before they were.
    arm = arm.replace(Fs2=arm.F2 * rng.uniform(1.0, 1.5))
    if not draw_vs:
        return arm, delay, lag
    return arm.replace(stribeck_velocity=float(np.exp(rng.uniform(math.log(0.004), math.log(0.025))))), delay, lag


def one(args: tuple[int, bool, bool, int]) -> dict:
    k, encoders, draw_vs, excitations = args
    truth, delay, lag = random_case(k, draw_vs)
    sensors = ENCODERS if encoders else None
    def sensor(seed: int) -> Sensor | None:
        return Sensor(sensors, seed) if sensors else None

    def arm():
        return make_arm(truth, (0.3, 0.5), delay=delay, lag=lag)

    # More excitations run on from where the first left the arm (after up to 10 s of rest), as on a bench.
    fitted = excite(arm(), replace(EXCITATION, excitations=excitations), ArmParams(), RATE,
                    sensor_of=lambda j: sensor(k * 2 if j == 0 else 1000 + k * 10 + j), settle_s=10.0)
    held = experiment(arm(), Excitation(held_out(EXCITATION), ArmParams()), RATE, sensor(k * 2 + 1))
    t0 = time.perf_counter()
    ident = fit(fitted, ArmParams(), FitSettings(resolution=ENCODERS.resolution(0) if encoders else 0.0))
    wall = time.perf_counter() - t0
    fx = ident.effects
    assert fx is not None
    seven = max(abs(getattr(ident.arm, n) / getattr(truth, n) - 1.0) for n in NAMES)
    g_err = max(abs(fx.g1 - truth.g1) / max(truth.g1, 2e-3 / 0.05), abs(fx.g2 - truth.g2) / max(truth.g2, 2e-3 / 0.05))
    dphi = abs(math.remainder(fx.gravity_phase - truth.gravity_phase, 2 * math.pi))
    phi_due = truth.g2 > 0.1 * truth.F2
    before = validate(ArmParams(), held)
    after = validate(ident.arm, held, delay=fx.drive.delay, lag=fx.drive.lag)
    ratio = max(before.rms_error) / max(max(after.rms_error), 1e-12)
    return {"k": k, "encoders": encoders, "seven": seven, "g": g_err, "phi": math.degrees(dphi) if phi_due else None,
            "Fs1": abs(fx.Fs1 / truth.static1 - 1.0) if math.isfinite(fx.Fs1) else math.inf,
            "Fs1_adopted": fx.static_above_coulomb, "Fs2_adopted": fx.static2_above_coulomb,
            "breakaways": (fx.breakaways, fx.breakaways2),
            "Fs2": abs(fx.Fs2 / truth.static2 - 1.0) if math.isfinite(fx.Fs2) else math.inf,
            # --detail: k, Fs1/F1, Fs2/F2, vs (truth, fitted, its standard error), each level's error and relative
            # standard error
            "detail": (k, truth.static1 / truth.F1, truth.static2 / truth.F2, truth.stribeck_velocity,
                       fx.stribeck_velocity, fx.stribeck_se, fx.Fs1 / truth.static1 - 1.0, fx.Fs1_se / fx.Fs1,
                       fx.Fs2 / truth.static2 - 1.0, fx.Fs2_se / fx.Fs2),
            "delay": abs(fx.drive.delay - delay) * 1e3,
            "vs": abs(fx.stribeck_velocity / truth.stribeck_velocity - 1.0) if fx.stribeck_supported else None,
            "lag": abs(fx.drive.lag - lag) * 1e3, "sum": abs(fx.drive.delay + fx.drive.lag - delay - lag) * 1e3,
            "ratio": ratio, "fit_s": wall}


def main() -> int:
    quick = "--quick" in sys.argv
    n = 4 if quick else 20
    draw_vs = "--issue-arms" not in sys.argv
    excitations = int(sys.argv[sys.argv.index("--excitations") + 1]) if "--excitations" in sys.argv else 1
    rows = pool_map(one, [(k, enc, draw_vs, excitations) for enc in (True, False) for k in range(n)])
    body: list[list[str]] = []
    adoption: list[list[str]] = []

    def share(v: list, tol: float) -> str:
        return f"{sum(x <= tol for x in v)}/{len(v)} (max {max(v):.3g})" if v else "–"

    for enc in (True, False):
        rs = [r for r in rows if r["encoders"] == enc]
        col = {key: [r[key] for r in rs] for key in ("seven", "g", "Fs1", "Fs2", "delay", "lag", "sum")}
        phis = [r["phi"] for r in rs if r["phi"] is not None]
        ratios = [r["ratio"] for r in rs]
        vs = [r["vs"] for r in rs if r["vs"] is not None]
        body.append(["2^14 encoders" if enc else "ideal positions", share(col["seven"], 0.03), share(col["g"], 0.05),
                     share(phis, 3.0), share(col["Fs1"], 0.05), share(col["Fs2"], 0.05), share(col["delay"], 1.0),
                     share(col["lag"], 2.0), f"{len(vs)}/{len(rs)}", share(vs, 0.1),
                     share(col["sum"], 1.0), f"{sum(x >= 5 for x in ratios)}/{len(ratios)} (min {min(ratios):.3g})",
                     f"{np.median([r['fit_s'] for r in rs]):.2f}"])
        # What the identified arm takes: a level adopted more than 5% off is a wrong belief, worse than Coulomb's.
        taken = {j: [r for r in rs if r[f"Fs{j}_adopted"]] for j in (1, 2)}
        adoption.append(["2^14 encoders" if enc else "ideal positions"]
                        + [f"{len(taken[j])}/{len(rs)}, {sum(r[f'Fs{j}'] > 0.05 for r in taken[j])}" for j in (1, 2)]
                        + [" ".join(f"{a}/{b}" for a, b in (r["breakaways"] for r in rs))])
    print(table(["sensors", "seven within 3%", "g1, g2 within 5%", "phase within 3 deg", "Fs1 within 5%",
                 "Fs2 within 5%", "delay within 1 ms", "lag within 2 ms", "vs supported",
                 "supported vs within 10%", "delay + lag within 1 ms",
                 "held-out >= 5x better", "fit s (median)"], body))
    if "--detail" in sys.argv:
        for r in rows:
            print("enc" if r["encoders"] else "ideal", " ".join(f"{v:.4g}" if isinstance(v, float) else str(v)
                                                             for v in r["detail"]), r["Fs1_adopted"], r["Fs2_adopted"],
                  r["breakaways"])
    print()
    print(table(["sensors", "Fs1 adopted, of them > 5% off", "Fs2 adopted, of them > 5% off",
                 "breakaways used (joint 1/joint 2), arm by arm"], adoption))
    return 0


if __name__ == "__main__":
    sys.exit(main())
