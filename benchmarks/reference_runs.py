"""The 18 reference runs: a fingerprint of what `simulate` computes, to prove a change behaviour-free.

Three parameter stacks (the paper's method, the recommended strategy, real sensors on top of it) x three
control rates (100, 250, 1000 Hz) x two goals (the paper's, and one only a multi-leg plan reaches), each run
through the installed `simulate` command exactly as a user runs it. Every number of each run's ``--json``
(outcome, stage times, final errors, legs, ...) goes into its fingerprint at full precision (``repr``), so two
trees that print the same table agree bit for bit.

    python benchmarks/reference_runs.py --save /tmp/before.txt     # on the old tree
    python benchmarks/reference_runs.py --check /tmp/before.txt    # on the new one: exit 1 on any difference
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STACKS = {
    "paper": ["config/params.yaml"],
    "recommended": ["config/params.yaml", "config/recommended.yaml"],
    "real_sensors": ["config/params.yaml", "config/recommended.yaml", "config/real_arm.yaml"],
}
RATES = (100.0, 250.0, 1000.0)
GOALS = {"paper": [], "multi_leg": ["--start", "0.3", "-1.0", "--goal", "2.0", "2.6"]}


def _simulate() -> list[str]:
    exe = shutil.which("simulate", path=os.path.dirname(sys.executable)) or shutil.which("simulate")
    if exe is None:
        raise SystemExit("reference_runs: the `simulate` command is not installed (pip install -e .)")
    return [exe]


def runs() -> list[tuple[str, list[str]]]:
    out = []
    for stack, files in STACKS.items():
        for rate in RATES:
            for goal, gargs in GOALS.items():
                args = [a for f in files for a in ("--params-file", os.path.join(ROOT, f))]
                out.append((f"{stack}/{rate:g}Hz/{goal}", args + ["--rate", f"{rate:g}"] + gargs))
    return out


def fingerprint(name: str, args: list[str], folder: str, without: tuple[str, ...] = ()) -> str:
    path = os.path.join(folder, name.replace("/", "_") + ".json")
    proc = subprocess.run(_simulate() + args + ["--json", path], capture_output=True, text=True, check=False)
    doc = json.load(open(path)) if os.path.exists(path) else {}
    dropped = {k: doc.pop(k) for k in without if k in doc}
    if dropped:  # shown, so that what the fingerprint leaves out is seen
        print(f"{name}: left out {dropped}", file=sys.stderr)
    text = repr(proc.returncode) + "|" + repr(sorted(_flatten(doc)))
    return hashlib.sha256(text.encode()).hexdigest()[:16] + f" rc={proc.returncode} {doc.get('outcome', '?')}"


def _flatten(doc, prefix=""):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _flatten(v, f"{prefix}.{k}")
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _flatten(v, f"{prefix}[{i}]")
    else:
        yield (prefix, repr(doc))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--save", metavar="FILE")
    p.add_argument("--check", metavar="FILE")
    p.add_argument("--without", metavar="KEY", action="append", default=[],
                   help="leave a top-level key of the outcome out (one a change added: the rest checked against a "
                        "file saved before it); repeatable, and each value left out is printed")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        lines = [f"{name} {fingerprint(name, args, folder, tuple(a.without))}" for name, args in runs()]
    print("\n".join(lines))
    if a.save:
        with open(a.save, "w") as f:
            f.write("\n".join(lines) + "\n")
    if a.check:
        want = open(a.check).read().split("\n")[: len(lines)]
        bad = [f"  was {w}\n  now {g}" for w, g in zip(want, lines, strict=False) if w != g]
        print(f"{len(lines) - len(bad)} of {len(lines)} reference runs identical")
        if bad:
            print("\n".join(bad))
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
