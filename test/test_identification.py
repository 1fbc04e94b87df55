"""Identification: the regressor is the model's own dynamics, the excitation does what the fit needs
within its limits, and a known arm is found within the stated tolerances from simulated encoders."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from helpers import motion_starts, zeros_before
from underact2r_ros.cli.identify import main as identify_main
from underact2r_ros.config.files import read_sections
from underact2r_ros.config.nodes import controller_config
from underact2r_ros.core.model import ArmParams, mode_dynamics
from underact2r_ros.core.plant import StickSlipPlant
from underact2r_ros.core.sensors import Sensor, SensorModel
from underact2r_ros.errors import ConfigError
from underact2r_ros.identification.excitation import Excitation, experiment, held_out
from underact2r_ros.identification.fit import NAMES, controller_yaml, fit, regressors, rows, validate
from underact2r_ros.identification.recording import Recording
from underact2r_ros.identification.settings import ExcitationSettings, FitSettings

ENCODERS = SensorModel(encoder_counts=(2 ** 14, 2 ** 14), velocity_source="difference")
# The accuracy: 2% on the inertias and viscous terms, 3% on the Coulomb levels.
TOLERANCE = {"c1": 0.02, "c2": 0.02, "c3": 0.02, "F1": 0.03, "F2": 0.03, "b1": 0.02, "b2": 0.02}
# A belief 25% off in friction: the excitation's tracking law uses it, the fit must not care.
BELIEF = ArmParams().replace(F1=0.26 * 1.25, b1=0.6236 * 0.75)


def _theta(arm: ArmParams) -> np.ndarray:
    return np.array([getattr(arm, n) for n in NAMES])


def _random_arm(rng: np.random.Generator) -> ArmParams:
    """Each parameter drawn within ±30% of the paper's; redrawn until the inertia matrix is positive
    definite (any physical arm, whether or not the two-stage method applies to it)."""
    while True:
        try:
            return ArmParams(*(_theta(ArmParams()) * rng.uniform(0.7, 1.3, 7)))
        except ConfigError:
            continue


def _run(truth: ArmParams, sensors: SensorModel | None, settings: ExcitationSettings | None = None,
         seed=1) -> Recording:
    plant = StickSlipPlant(truth, (0.3, 0.5))
    sensor = Sensor(sensors, seed) if sensors else None
    return experiment(plant, Excitation(settings or ExcitationSettings(), BELIEF), 250.0, sensor)


@pytest.fixture(scope="module")
def paper_run() -> Recording:
    return _run(ArmParams(), ENCODERS)


def test_the_regressor_rows_are_the_model_dynamics():
    # At random states with both joints sliding, the exact accelerations of the model satisfy
    # A1 θ = τ and A2 θ = 0 to round-off, for any physical arm.
    rng = np.random.default_rng(3)
    for _ in range(200):
        arm = _random_arm(rng)
        x = (0.0, rng.uniform(-math.pi, math.pi), rng.uniform(-3, 3), rng.uniform(-3, 3))
        tau = rng.uniform(-5, 5)
        a1, a2, _, _ = mode_dynamics(arm, x, tau, (int(np.sign(x[2])), int(np.sign(x[3]))))
        A1, A2 = rows(np.array([x[1]]), np.array([x[2:]]), np.array([[a1, a2]]))
        assert A1[0] @ _theta(arm) == pytest.approx(tau, abs=1e-12)
        assert A2[0] @ _theta(arm) == pytest.approx(0.0, abs=1e-12)


def test_the_excitation_slides_both_joints_both_ways_sticks_and_keeps_its_limits(paper_run):
    s = ExcitationSettings()
    v = paper_run.x[:, 2:]
    assert not paper_run.fault
    for i in (0, 1):
        assert np.mean(v[:, i] > 0) > 0.1 and np.mean(v[:, i] < 0) > 0.1, f"joint {i + 1} slides both ways"
        assert np.mean(v[:, i] == 0.0) > 0.1, f"joint {i + 1} sticks (exactly still in the plant)"
    assert np.max(np.abs(v)) < s.speed_limit
    assert np.max(np.abs(paper_run.tau)) <= s.effort_limit
    # Every segment's motion follows at least a dwell of zero torque, the first one's exactly one.
    tau, h = paper_run.tau, float(paper_run.t[1] - paper_run.t[0])
    starts = motion_starts(tau)
    assert len(starts) >= s.segments - 1
    for k in starts:
        assert zeros_before(tau, k) * h >= s.dwell - h
    assert starts[0] * h == pytest.approx(s.dwell, abs=h)
    # Link 2 sweeps most of its circle while it slides (30° bins).
    assert fit(paper_run, ArmParams()).q2_coverage >= 0.75
    assert np.ptp(paper_run.x[:, 1]) > math.pi


def test_only_sliding_samples_away_from_stops_enter_a_joints_rows(paper_run):
    _, _, _, (t, _, _, _, slide, h) = regressors(paper_run)
    v = paper_run.x[: len(t), 2:]
    g = math.ceil(FitSettings().guard / h)
    for i in (0, 1):
        stopped = np.flatnonzero(v[:, i] == 0.0)
        used = np.flatnonzero(slide[i])
        assert len(used) > 1000
        # Every used sample is more than the guard away from every sample where the joint was still.
        gap = np.min(np.abs(used[:, None] - stopped[None, :]), axis=1)
        assert np.all(gap > g)


@pytest.mark.slow
@pytest.mark.parametrize("sensors", [ENCODERS, None], ids=["2^14 counts, difference", "ideal"])
@pytest.mark.parametrize("seed", [11, 12])
def test_a_random_arm_is_identified_within_the_tolerances(sensors, seed):
    truth = _random_arm(np.random.default_rng(seed))
    rec = _run(truth, sensors, seed=seed)
    ident = fit(rec, BELIEF)
    for n in NAMES:
        got, want = getattr(ident.arm, n), getattr(truth, n)
        assert abs(got - want) <= TOLERANCE[n] * want, f"{n}: {got:.5g} vs {want:.5g}\n{ident.table(truth)}"
    assert ident.condition < 100.0
    assert np.all(ident.std_error > 0.0)


@pytest.mark.slow
def test_bounds_keep_a_frictionless_joint_physical():
    truth = ArmParams(F1=0.0, b2=0.0)
    ident = fit(_run(truth, ENCODERS), BELIEF)
    assert ident.arm.F1 >= 0.0 and ident.arm.b2 >= 0.0
    assert ident.arm.F1 < 0.01 and ident.arm.b2 < 0.005


@pytest.mark.slow
def test_validation_is_exact_for_the_true_arm_and_worse_for_a_wrong_one():
    truth = ArmParams()
    rec = _run(truth, None, held_out(ExcitationSettings()))
    rec = Recording(rec.t, rec.tau, rec.x[:, :2])
    assert max(validate(truth, rec).max_error) < 1e-9  # the same deterministic plant
    assert max(validate(BELIEF, rec).max_error) > 1e-2


def test_the_speed_limit_stops_the_excitation_with_zero_torque():
    ex = Excitation(ExcitationSettings(speed_limit=1.0), ArmParams())
    ex.start(0.0)
    assert ex.update(1.0, (0.0, 0.0, 0.0, 0.0)) == 0.0  # the dwell: the arm at rest since
    assert ex.update(2.0, (0.0, 0.0, 0.5, 0.2)) != 0.0
    assert ex.update(2.004, (0.0, 0.0, 0.5, 1.2)) == 0.0
    assert "speed_limit" in ex.fault
    assert ex.update(2.008, (0.0, 0.0, 0.1, 0.1)) == 0.0


def test_bad_excitation_settings_name_the_field():
    with pytest.raises(ConfigError, match="dwell"):
        ExcitationSettings(duration=10.0, segments=10, dwell=1.0)
    with pytest.raises(ConfigError, match="speed_limit"):
        ExcitationSettings(speed_limit=-1.0)
    with pytest.raises(ConfigError, match="identify_dwell"):
        controller_config({"identify_dwell": 7.0})


def test_csv_round_trip_and_bad_files(tmp_path, paper_run):
    p = tmp_path / "rec.csv"
    paper_run.write_csv(str(p))
    back = Recording.read_csv(str(p))
    assert np.array_equal(back.t, paper_run.t) and np.array_equal(back.q, paper_run.q)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,tau,q1\n0,0,0\n")
    with pytest.raises(ConfigError, match="q2"):
        Recording.read_csv(str(bad))
    bad.write_text("t,tau,q1,q2\n" + "".join(f"{k * 0.004},0,0,x\n" for k in range(60)))
    with pytest.raises(ConfigError, match="line 2"):
        Recording.read_csv(str(bad))
    with pytest.raises(ConfigError, match="increasing"):
        Recording(np.zeros(300), np.zeros(300), np.zeros((300, 2)))  # (at least MIN_SAMPLES = 200)


def test_a_still_arm_cannot_be_identified():
    t = np.arange(1000) * 0.004
    with pytest.raises(ConfigError, match="joint 1 slides"):
        fit(Recording(t, np.zeros(1000), np.zeros((1000, 2))))


def test_the_written_section_loads_as_the_identified_arm(tmp_path, paper_run):
    ident = fit(paper_run, BELIEF)
    p = tmp_path / "identified.yaml"
    p.write_text(controller_yaml(ident, "a test"))
    cfg = controller_config(read_sections(str(p))["underact2r_controller"])
    assert _theta(cfg.arm).tolist() == pytest.approx(ident.theta.tolist(), rel=1e-15)
    # Plans are then vetted on arms as far off as the fit may be: at least as far as it is off the truth.
    truth = _theta(ArmParams())  # paper_run is the paper's arm through 14-bit encoders
    assert 0.01 <= cfg.settings.vet_uncertainty <= 0.5
    assert np.max(np.abs(ident.theta / truth - 1.0)) <= cfg.settings.vet_uncertainty


@pytest.mark.slow
def test_identify_command_offline_and_from_csv(tmp_path, capsys):
    out, rec = tmp_path / "id.yaml", tmp_path / "rec.csv"
    params = tmp_path / "p.yaml"
    params.write_text("underact2r_plant:\n  ros__parameters:\n    c1: 0.8\n    F2: 0.1\n"
                      "    encoder_counts: [16384, 16384]\n    velocity_source: difference\n")
    assert identify_main(["--params-file", str(params), "--out", str(out), "--record-csv", str(rec)]) == 0
    text = capsys.readouterr().out
    assert "identified: joint error" in text and "belief before: joint error" in text
    arm = controller_config(read_sections(str(out))["underact2r_controller"]).arm
    assert arm.c1 == pytest.approx(0.8, rel=0.02) and arm.F2 == pytest.approx(0.1, rel=0.03)
    # The recording fits the same from the CSV (the CSV keeps every digit).
    out2 = tmp_path / "id2.yaml"
    assert identify_main(["--csv", str(rec), "--out", str(out2)]) == 0
    assert read_sections(str(out2)) == read_sections(str(out))
    assert identify_main(["--validate-csv", str(rec)]) == 2
    assert "--validate-csv" in capsys.readouterr().err
    assert identify_main(["--csv", str(tmp_path / "missing.csv")]) == 2


def _csv(path, t, tau, q):
    with open(path, "w") as f:
        f.write("t,tau,q1,q2\n")
        for a, b, c, d in zip(t, tau, q[:, 0], q[:, 1], strict=True):
            f.write(f"{float(a)!r},{float(b)!r},{float(c)!r},{float(d)!r}\n")
    return str(path)


@pytest.mark.parametrize("case, words", [
    ("50 rows", "needs at least 200 samples, got 50"),
    ("torque x 1e300", r"\|tau\| must be at most 1e\+06 N m"),
    ("a gap to t = 1e12", "sampling too uneven to resample"),
    ("all-zero torque", "joint 1 slides in only 0 usable samples"),
])
def test_a_recording_that_cannot_identify_the_arm_is_refused_in_one_line(tmp_path, case, words):
    import subprocess
    import sys

    rng = np.random.default_rng(3)
    n = 50 if case == "50 rows" else 600
    t = np.arange(n) * 0.004
    tau = rng.normal(size=n) * (1e300 if case == "torque x 1e300" else 1.0)
    q = np.cumsum(rng.normal(size=(n, 2)) * 1e-3, axis=0)
    if case == "a gap to t = 1e12":
        t[-1] = 1e12
    if case == "all-zero torque":
        tau, q = np.zeros(n), np.zeros((n, 2))
    out = tmp_path / "section.yaml"
    path = _csv(tmp_path / "r.csv", t, tau, q)
    r = subprocess.run([sys.executable, "-m", "underact2r_ros.cli.identify", "--csv", path, "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert re.search(words, r.stderr), r.stderr
    assert not out.exists()  # refused: nothing written


class ForeignArm:
    """Another simulator behind the Plant protocol only (t, x, step): what identify_plant must work with."""

    def __init__(self, inner):
        self._inner = inner

    @property
    def t(self) -> float:
        return self._inner.t

    @property
    def x(self):
        return tuple(self._inner.x)

    def step(self, tau: float, dt: float):
        return self._inner.step(tau, dt)


def test_the_real_arm_effects_are_found_and_the_found_arm_predicts_a_held_out_excitation():
    # A tilted arm with static friction above Coulomb behind a delayed, lagged drive, ideal encoders: gravity is
    # linear in the regressor, the drive is a search over (delay, lag), Fs1 comes from the segments' breakaways.
    # The arm is reached only through the Plant protocol (identify_plant: excitation, rest, held-out run, fit).
    from underact2r_ros.core.drive import make_arm
    from underact2r_ros.identification.from_plant import identify_plant

    truth = ArmParams().with_tilt(math.radians(0.5), 0.8, 2.0, 1.05).replace(Fs1=0.39)
    found = identify_plant(ForeignArm(make_arm(truth, (0.3, 0.5), delay=0.004, lag=0.005)), BELIEF)
    ident = found.identified
    fx = ident.effects
    assert fx is not None and fx.gravity_significant
    assert fx.g1 == pytest.approx(truth.g1, rel=0.02) and fx.g2 == pytest.approx(truth.g2, rel=0.02)
    assert abs(fx.gravity_phase - 0.8) < math.radians(1.0)
    assert fx.Fs1 == pytest.approx(0.39, rel=0.03) and fx.static_above_coulomb
    assert fx.drive.delay == pytest.approx(0.004, abs=5e-4) and fx.drive.lag == pytest.approx(0.005, abs=5e-4)
    assert ident.arm.g2 == fx.g2 and ident.arm.static1 == fx.Fs1  # the found arm carries them
    for n in NAMES:
        assert getattr(ident.arm, n) == pytest.approx(getattr(truth, n), rel=TOLERANCE[n]), n
    # The held-out run started at rest where the first ended, and the found arm predicts it 5x better.
    assert np.max(np.abs(found.held_out.x[0, 2:])) < 1e-6
    assert max(found.after.rms_error) * 5.0 < min(found.before.rms_error)
    # The written section adopts them (and says what the controller cannot take yet: the drive).
    section = read_sections_text(controller_yaml(ident))
    assert section["g2"] == fx.g2 and section["Fs1"] == fx.Fs1 and section["tilt"] == 0.0
    assert (section["drive_delay"], section["drive_lag"]) == (fx.drive.delay, fx.drive.lag)
    assert controller_config(section).arm.g2 == pytest.approx(truth.g2, rel=0.02)


def test_a_level_arm_identifies_no_gravity_no_stiction_and_no_drive(paper_run):
    fx = fit(paper_run, BELIEF, FitSettings(resolution=2 * math.pi / 2 ** 14)).effects
    assert fx is not None and not fx.gravity_significant and not fx.static_above_coulomb
    assert fx.drive.delay <= 1e-3 and fx.drive.lag <= 2e-3
    assert fx.arm_changes() == {}


def read_sections_text(text: str) -> dict:
    import yaml

    return yaml.safe_load(text)["underact2r_controller"]["ros__parameters"]
