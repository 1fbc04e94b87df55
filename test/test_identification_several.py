"""Several excitations of one arm fitted together (identify_excitations, identify --csv a --csv b): each
recording's rows, breakaways and dither misfits pooled behind one drive."""

from __future__ import annotations

import numpy as np
import pytest

from underact2r_ros.cli.identify import main as identify_main
from underact2r_ros.config.files import read_sections
from underact2r_ros.config.nodes import controller_config
from underact2r_ros.errors import ConfigError
from underact2r_ros.identification.excitation import held_out, nth_excitation
from underact2r_ros.identification.fit import fit, recordings
from underact2r_ros.identification.recording import Recording
from underact2r_ros.identification.settings import ExcitationSettings, FitSettings

# A tilted arm whose joints both stick above Coulomb, behind a drive with delay and lag, through 14-bit encoders.
PLANT = """underact2r_plant:
  ros__parameters:
    c1: 0.8
    Fs1: 0.34
    Fs2: 0.13
    tilt: 0.005
    mass_moments: [2.0, 1.05]
    drive_delay: 0.004
    drive_lag: 0.003
    encoder_counts: [16384, 16384]
    velocity_source: difference
underact2r_controller:
  ros__parameters:
    identify_duration: 30.0
    identify_segments: 5
    identify_excitations: 2
    encoder_counts: [16384, 16384]
"""


@pytest.mark.slow
def test_two_excitations_run_back_to_back_and_fitted_together_pool_their_rows_and_breakaways(tmp_path, capsys):
    params, rec, out = tmp_path / "p.yaml", tmp_path / "rec.csv", tmp_path / "id.yaml"
    params.write_text(PLANT)
    assert identify_main(["--params-file", str(params), "--out", str(out), "--record-csv", str(rec)]) == 0
    text = capsys.readouterr().out
    assert text.count("excitation: ") == 2  # one motion line each
    first, second = Recording.read_csv(str(rec)), Recording.read_csv(str(tmp_path / "rec-2.csv"))
    # The second ran on from where the first left the arm, with other phases.
    assert second.t[0] > first.t[-1] and not np.array_equal(first.tau[:2000], second.tau[:2000])
    fs = FitSettings(resolution=2 * np.pi / 16384)
    a, b, both = fit(first, None, fs), fit(second, None, fs), fit([first, second], None, fs)
    # Which samples enter depends on the positions alone, so the rows add exactly; a breakaway is used or not
    # by the arm each fit found, so the pooled count lies between the larger and the sum.
    assert both.rows == (a.rows[0] + b.rows[0], a.rows[1] + b.rows[1])
    assert a.effects is not None and b.effects is not None and both.effects is not None
    for n in ("breakaways", "breakaways2"):
        pa, pb, pj = (getattr(x.effects, n) for x in (a, b, both))
        assert max(pa, pb) < pj <= pa + pb, n
    # Twice the data: every one of the seven known better than from either recording alone, and joint 1's level
    # from more breakaways known better too.
    assert np.all(both.std_error < np.minimum(a.std_error, b.std_error))
    assert both.effects.Fs1_se < min(a.effects.Fs1_se, b.effects.Fs1_se)
    assert both.effects.Fs1 == pytest.approx(0.34, rel=0.05) and both.effects.Fs2 == pytest.approx(0.13, rel=0.05)
    # The command line's two recordings are that fit, and what the offline run wrote (the controller's encoders
    # date the breakaways of a recording read back).
    out2 = tmp_path / "id2.yaml"
    assert identify_main(["--params-file", str(params), "--csv", str(rec), "--csv", str(tmp_path / "rec-2.csv"),
                          "--out", str(out2)]) == 0
    assert read_sections(str(out2)) == read_sections(str(out))


def _still(rate_hz: float, n: int = 400) -> Recording:
    t = np.arange(n) / rate_hz
    return Recording(t, np.zeros(n), np.zeros((n, 2)))


def test_recordings_fitted_together_are_at_least_one_and_share_a_sample_rate():
    assert len(recordings(_still(250.0))) == 1 and len(recordings([_still(250.0), _still(250.5)])) == 2
    with pytest.raises(ConfigError, match="recording: give at least one recording"):
        recordings([])
    with pytest.raises(ConfigError, match=r"recording: the recordings fitted together must share a sample rate "
                                          r"\(median periods 4, 2 ms\)"):
        recordings([_still(250.0), _still(500.0)])


def test_the_nth_excitation_has_its_own_phases_never_the_held_out_runs():
    s = ExcitationSettings(seed=7, excitations=3)
    assert nth_excitation(s, 0) is s
    seeds = [nth_excitation(s, k).seed for k in range(3)] + [held_out(s).seed]
    assert len(set(seeds)) == 4
    assert all(nth_excitation(s, k).duration == s.duration for k in range(3))
    with pytest.raises(ConfigError, match="excitations"):
        nth_excitation(s, -1)
    with pytest.raises(ConfigError, match=r"excitations: must be an integer in \[1, 20\], got 0"):
        ExcitationSettings(excitations=0)
    with pytest.raises(ConfigError, match="identify_excitations"):
        controller_config({"identify_excitations": 21})
    assert controller_config({"identify_excitations": 2}).excitation.excitations == 2
