"""Mutation score of the core (mutmut), as a benchmark: not part of CI, it takes a long while.

    .venv/bin/pip install mutmut
    .venv/bin/python benchmarks/mutation.py [--minutes 60]      # writes benchmarks/MUTATION.md

mutmut mutates plant.py, laws.py, profiles.py and controller.py one change at a time and runs the
core tests (no ROS) against each mutant; a mutant the tests do not fail "survives". The run works
in a scratch copy of the repository, so the project's own setup.cfg (which colcon reads) is left
alone. Survivors are listed with their diffs; which of them are equivalent (no behaviour can tell
them apart) is a judgement, written in MUTATION.md by whoever reads them.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REVIEW = "<!-- review: kept by mutation.py across runs -->"
SURVIVORS = "## Survivors ("
TARGETS = ["core/plant.py", "control/laws.py", "control/profiles.py", "control/controller.py"]
TESTS = ["test/test_plant.py", "test/test_model.py", "test/test_controller.py", "test/test_strategies.py",
         "test/test_independent_checks.py", "test/test_interfaces.py"]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=60.0, help="stop mutmut after this long")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "MUTATION.md"))
    args = ap.parse_args()
    mutmut = shutil.which("mutmut", path=str(Path(sys.executable).parent))
    if mutmut is None:
        print("error: mutmut is not installed in this venv: pip install mutmut", file=sys.stderr)
        return 2
    work = Path(tempfile.mkdtemp(prefix="underact2r_mutation_"))
    shutil.copytree(ROOT / "underact2r_ros", work / "underact2r_ros")
    shutil.copytree(ROOT / "test", work / "test")  # the tests' data files too
    shutil.copytree(ROOT / "config", work / "config")
    shutil.copy2(ROOT / "pytest.ini", work / "pytest.ini")
    (work / "setup.cfg").write_text(
        "[mutmut]\nsource_paths=underact2r_ros\n"
        "only_mutate=\n" + "".join(f"    underact2r_ros/{t}\n" for t in TARGETS)
        + "pytest_add_cli_args_test_selection=\n" + "".join(f"    {t}\n" for t in TESTS))
    t0 = time.monotonic()
    try:
        subprocess.run([mutmut, "run", "--max-children", "2"], cwd=work, timeout=args.minutes * 60.0,
                       stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        finished = True
    except subprocess.TimeoutExpired:
        finished = False
    minutes = (time.monotonic() - t0) / 60.0
    res = subprocess.run([mutmut, "results", "--all", "true"], cwd=work, capture_output=True, text=True).stdout
    rows = [line.strip() for line in res.splitlines() if ":" in line]
    status: dict[str, str] = {}
    for r in rows:
        name, _, st = r.rpartition(":")
        status[name.strip()] = st.strip()
    counts: dict[str, dict[str, int]] = {t: {} for t in TARGETS}
    for name, st in status.items():
        mod = next((t for t in TARGETS if name.startswith("underact2r_ros." + t[:-3] + ".")), None)
        if mod:
            counts[mod][st] = counts[mod].get(st, 0) + 1
    lines = ["# Mutation score of the core\n",
             f"`python benchmarks/mutation.py`: mutmut over {', '.join(TARGETS)} against {len(TESTS)} core test files; "
             f"{'complete' if finished else f'stopped after {args.minutes:g} min (not every mutant ran)'}, "
             f"{minutes:.1f} min on this machine (2 cores).\n",
             "| module | killed | survived | other (timeout, suspicious, not checked) | score |",
             "|---|---|---|---|---|"]
    total_k = total_s = 0
    for t in TARGETS:
        c = counts[t]
        k, s = c.get("killed", 0), c.get("survived", 0)
        other = sum(v for key, v in c.items() if key not in ("killed", "survived"))
        total_k, total_s = total_k + k, total_s + s
        score = f"{100 * k / (k + s):.1f}%" if k + s else "–"
        lines.append(f"| {t} | {k} | {s} | {other} | {score} |")
    all_score = f"{100 * total_k / (total_k + total_s):.1f}%" if total_k + total_s else "–"
    lines.append(f"| **all** | {total_k} | {total_s} | | **{all_score}** |\n")
    survivors = [n for n, st in status.items() if st == "survived"]
    lines.append(f"## Survivors ({len(survivors)})\n")
    for n in survivors:
        diff = subprocess.run([mutmut, "show", n], cwd=work, capture_output=True, text=True).stdout
        body = "\n".join(x for x in diff.splitlines() if re.match(r"^[+-][^+-]", x))
        lines.append(f"- `{n}`\n\n  ```diff\n" + "\n".join("  " + x for x in body.splitlines()) + "\n  ```\n")
    out = Path(args.out)
    # A reader's review of the survivors (which are equivalent, which became tests) is kept across runs.
    review = ""
    if out.exists() and REVIEW in out.read_text(encoding="utf-8"):
        review = out.read_text(encoding="utf-8").split(REVIEW, 1)[1]
    lines.insert(len(lines) - len(survivors) - 1, REVIEW + review.split(SURVIVORS, 1)[0] if review else REVIEW + "\n")
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines[:12]))
    print(f"written {args.out}; scratch copy in {work}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
