"""The offline simulator CLI, run as a user would."""

import csv
import json
import subprocess
import sys

import pytest

KEYS = {"law", "control_rate_hz", "start", "goal", "stages", "stage2_case", "q10", "alpha", "maneuver_time",
        "final_error", "peak_torque", "max_coupling_ratio", "link2_slipped", "outcome", "reason"}


def run(*args):
    return subprocess.run([sys.executable, "-m", "underact2r_ros.simulate", *args],
                          capture_output=True, text=True, timeout=120)


def test_json_and_csv_of_the_papers_scenario(tmp_path):
    j, c = tmp_path / "o.json", tmp_path / "o.csv"
    r = run("--rate", "500", "--json", str(j), "--csv", str(c))
    assert r.returncode == 0, r.stderr
    assert "outcome: success" in r.stdout
    doc = json.loads(j.read_text())
    assert set(doc) == KEYS
    assert set(doc["start"]) == {"q1", "q2"} and set(doc["final_error"]) == {"q1", "q2", "end_effector"}
    assert all(set(s) == {"name", "t_start", "t_end"} for s in doc["stages"])
    assert doc["outcome"] == "success" and doc["stage2_case"] == 2 and doc["control_rate_hz"] == 500.0
    rows = list(csv.DictReader(c.open()))
    assert list(rows[0]) == ["t", "tau", "q1", "q2", "dq1", "dq2", "stage"]
    assert float(rows[1]["t"]) == pytest.approx(0.002)
    assert rows[-1]["stage"] == "DONE"


def test_goal_point_and_law_flags(tmp_path):
    j = tmp_path / "o.json"
    r = run("--law", "bhat_bernstein", "--start", "0.0", "0.5", "--goal-point", "0.3", "0.35", "--json", str(j))
    assert r.returncode == 0, r.stdout + r.stderr
    doc = json.loads(j.read_text())
    assert doc["law"] == "bhat_bernstein" and doc["final_error"]["end_effector"] < 1e-3


def test_torque_csv_open_loop_rows_at_the_same_times(tmp_path):
    prof = tmp_path / "tau.csv"
    prof.write_text("t,tau\n0.0,0.5\n0.05,0.5\n0.1,-0.4\n0.3,0.0\n1.0,0.0\n")
    out = tmp_path / "traj.csv"
    r = run("--torque-csv", str(prof), "--start", "0.0", "0.3", "--csv", str(out))
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(out.open()))
    assert [float(x["t"]) for x in rows] == [0.0, 0.05, 0.1, 0.3, 1.0]
    assert [float(x["tau"]) for x in rows] == [0.5, 0.5, -0.4, 0.0, 0.0]
    assert float(rows[0]["q1"]) == 0.0 and float(rows[-1]["q1"]) != 0.0
    assert "residual" in r.stdout


@pytest.mark.parametrize(
    "args,words",
    [
        (["--rate", "0"], "--rate"),
        (["--goal-point", "5.0", "0.0"], "unreachable"),
        (["--goal", "nan", "0.0"], "--goal"),
    ],
)
def test_bad_arguments_exit_nonzero_with_one_line(args, words):
    r = run(*args)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0]


def test_bad_params_file_names_the_field(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("underact2r_plant:\n  ros__parameters:\n    b1: -1.0\n")
    r = run("--params-file", str(p))
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [r.stderr.strip()] and "b1" in r.stderr


def test_fault_prints_its_reason_and_exits_nonzero(tmp_path):
    p = tmp_path / "slip.yaml"
    p.write_text("underact2r_plant:\n  ros__parameters:\n    F2: 0.09\n")
    r = run("--params-file", str(p), "--rate", "250")
    assert r.returncode == 1
    assert "outcome: fault" in r.stdout and "slipped" in r.stdout


def test_plot_writes_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "f.png"
    r = run("--rate", "250", "--plot", str(png))
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
