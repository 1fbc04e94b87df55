"""The offline simulator CLI, run as a user would."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

KEYS = {"law", "control_rate_hz", "start", "goal", "stages", "stage2_case", "q10", "alpha", "maneuver_time",
        "final_error", "peak_torque", "max_coupling_ratio", "link2_slipped", "plant_link2_slipped", "outcome",
        "reason", "fault_kind", "legs", "t_origin", "final_state", "replans", "releases"}


def run(*args):
    return subprocess.run([sys.executable, "-m", "underact2r_ros.cli.simulate", *args],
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
    assert doc["t_origin"] == 0.0 and doc["stages"][0]["t_start"] == 0.0
    assert [doc["final_state"][k] for k in ("q1", "q2", "dq1", "dq2")] == [float(rows[-1][k]) for k in
                                                                           ("q1", "q2", "dq1", "dq2")]


@pytest.mark.slow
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


def test_open_loop_applies_the_effort_limit_and_says_so(tmp_path):
    prof = tmp_path / "tau.csv"
    prof.write_text("t,tau\n0.0,50.0\n0.01,0.0\n0.2,0.0\n")
    p = tmp_path / "lim.yaml"
    p.write_text("underact2r_plant:\n  ros__parameters:\n    effort_limit: 2.0\n")
    out, j = tmp_path / "traj.csv", tmp_path / "o.json"
    r = run("--torque-csv", str(prof), "--params-file", str(p), "--csv", str(out), "--json", str(j))
    assert r.returncode == 0, r.stderr
    assert "1 torque rows exceed effort_limit=2.0 N m" in r.stdout
    assert [float(x["tau"]) for x in csv.DictReader(out.open())] == [2.0, 0.0, 0.0]
    doc = json.loads(j.read_text())
    assert doc["clamped_rows"] == 1
    # The energy balance holds for the torque applied: work in = kinetic + dissipated.
    assert doc["work_in"] == pytest.approx(doc["kinetic_energy"] + doc["dissipated"], abs=1e-9)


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


@pytest.mark.parametrize("args, words", [
    (["--rate", "1e9"], "--rate: must be in (0, 100000] Hz"),
    (["--json", "/nonexistent-folder/o.json"], "--json: folder '/nonexistent-folder' does not exist"),
    (["--csv", "/nonexistent-folder/o.csv"], "--csv: folder"),
    (["--plot", "/nonexistent-folder/o.png"], "--plot: folder"),
])
def test_bad_outputs_and_rates_are_refused_before_simulating(args, words):
    import time

    t = time.monotonic()
    r = run(*args)
    assert r.returncode == 2 and words in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and time.monotonic() - t < 20  # no 20 s simulation first


def test_a_rate_whose_trajectory_would_not_fit_in_memory_is_refused():
    import os

    from underact2r_ros.cli.simulate import BYTES_PER_ROW, _check_memory
    from underact2r_ros.errors import ConfigError

    avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    rate = avail / (BYTES_PER_ROW * 162.0)  # over the default 162 s time budget: all of the free memory

    with pytest.raises(ConfigError, match="GiB"):
        _check_memory(rate, 162.0)
    _check_memory(1000.0, 162.0)  # the default is far from it


def test_a_goal_predicted_to_fail_is_refused_with_its_own_code_and_force_runs_it():
    # Stage 1a leaves link 1 too fast to brake at this elbow angle: predicted to fail against the model.
    args = ["--rate", "250", "--start", "-1.3", "-1.12", "--goal", "-1.12", "0.46"]
    r = run(*args, "--no-plan")
    assert r.returncode == 3 and r.stderr.startswith("refused: predicted to fail: braking infeasible"), r.stderr
    assert "--force" in r.stderr and "outcome" not in r.stdout
    r = run(*args, "--force")
    assert r.returncode == 1 and "outcome: fault" in r.stdout
    r = run("--goal-point", "5.0", "0.0")
    assert r.returncode == 3 and "unreachable" in r.stderr


@pytest.mark.slow
def test_a_refused_single_maneuver_is_planned_in_legs(tmp_path):
    # The recommended strategy's single maneuver brakes infeasibly here; planned, two legs reach it. A large
    # planning budget: under load the default 2 s of wall time must not decide what the test sees.
    p = tmp_path / "budget.yaml"
    p.write_text("underact2r_controller:\n  ros__parameters:\n    plan_budget: 60.0\n")
    recommended = str(Path(__file__).resolve().parent.parent / "config" / "recommended.yaml")
    args = ["--rate", "250", "--params-file", recommended, "--params-file", str(p),
            "--start", "-1.8346", "0.1436", "--goal", "-0.5571", "-0.8975"]
    assert run(*args, "--no-plan").returncode == 3
    r = run(*args)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("planned: 2 legs") and "leg 2 of 2" in r.stdout and "outcome: success" in r.stdout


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


@pytest.mark.slow
def test_plot_writes_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "f.png"
    r = run("--rate", "250", "--plot", str(png))
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_animate_writes_a_gif_of_the_move_and_the_open_loop_plot_has_its_marks(tmp_path):
    pytest.importorskip("matplotlib")
    from PIL import Image

    gif, png = tmp_path / "arm.gif", tmp_path / "ol.png"
    r = run("--rate", "250", "--animate", str(gif), "--law", "bhat_bernstein")
    assert r.returncode == 0, r.stderr
    im = Image.open(gif)
    assert im.format == "GIF" and 20 <= im.n_frames <= 301
    # The elbow marker is red (sliding) in Stage 1a and green (stuck) once link 2 is held.
    colours = set()
    for k in (1, im.n_frames - 1):
        im.seek(k)
        rgb = np.asarray(im.convert("RGB")).reshape(-1, 3)
        colours.add("red" if ((rgb[:, 0] > 190) & (rgb[:, 1] < 70) & (rgb[:, 2] < 70)).sum() > 50 else "")
        colours.add("green" if ((rgb[:, 1] > 140) & (rgb[:, 0] < 80) & (rgb[:, 2] < 80)).sum() > 50 else "")
    assert {"red", "green"} <= colours
    prof = tmp_path / "tau.csv"
    prof.write_text("t,tau\n0.0,0.9\n0.5,-0.9\n1.2,0.3\n2.0,0.0\n3.0,0.0\n")
    r = run("--torque-csv", str(prof), "--start", "0.0", "0.8", "--plot", str(png), "--csv", str(tmp_path / "o.csv"))
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(list(csv.DictReader((tmp_path / "o.csv").open()))) == 5  # the CSV keeps the rows' own times


@pytest.mark.slow
def test_readme_shows_what_simulate_prints():
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text(encoding="utf-8")
    shown = re.search(r"`simulate` prints:\n\n```\n(.*?)```", readme, re.S).group(1)
    r = run()
    assert r.returncode == 0 and r.stdout == shown


@pytest.mark.parametrize("goal", [("200", "0.5"), ("1e20", "0")])
def test_a_goal_the_services_refuse_is_refused_here_too(goal):
    # ROS refuses |goal| > 100 rad; simulate ran 200 rad, and named 1e20 a "final joint error".
    r = run("--goal", *goal)
    assert r.returncode == 3 and "out of range: each joint goal must be within [-100.0, 100.0] rad" in r.stderr
    assert "--force" not in r.stderr  # no hint to force a goal that is not one


@pytest.mark.parametrize("args, flag", [(["--torque-csv", "t.csv", "--goal", "1", "1"], "--torque-csv"),
                                        (["--goal-point", "0.3", "0.3", "--force"], "--force")])
def test_flags_that_would_be_ignored_are_refused(args, flag):
    r = run(*args)
    assert r.returncode == 2 and r.stderr.startswith(f"error: {flag}: ") and r.stderr.count("\n") == 1


def test_version_and_an_empty_params_file_warns(tmp_path):
    r = run("--version")
    assert r.returncode == 0 and r.stdout.startswith("simulate ")
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing yet\n")
    r = run("--params-file", str(empty), "--rate", "250")
    assert r.returncode == 0 and "sets no parameter of either node: running on defaults" in r.stderr


def test_a_goal_line_is_drawn_on_the_turn_the_angle_ended_on():
    # A multi-leg move that ends at q1 = 2π for a goal of 0 drew the goal line at 0: it looked like a miss.
    import math

    from underact2r_ros.cli.plot import goal_line

    assert goal_line(0.0, 2 * math.pi - 1e-4) == 2 * math.pi
    assert goal_line(0.5236, 0.5237) == 0.5236 and goal_line(1.0, -5.2) == pytest.approx(1.0 - 2 * math.pi)
