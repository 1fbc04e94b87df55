"""The compiled inner loop (mypyc, docs/speed.md) computes what the sources compute.

The same moves run in this process (the compiled modules, where built) and in a child process told to import the
sources (UNDERACT2R_PURE_PYTHON=1): planned seeded pairs through the batch API, and the paper's scenario through
`simulate --json`. CI builds the extensions and sets UNDERACT2R_REQUIRE_COMPILED=1, so there this cannot skip.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from underact2r_ros.compiled import PURE_ENV, compiled_modules, implementation, layer_modules

ROOT = Path(__file__).resolve().parent.parent
STACK = [str(ROOT / "config" / "params.yaml"), str(ROOT / "config" / "recommended.yaml")]
PAIRS_SEED, PAIRS = 20061, 6

# The child prints the implementation it runs, then the pairs' results (floats as repr: exact).
CHILD = """
import json, sys
import numpy as np
from underact2r_ros.compiled import implementation
from underact2r_ros.config.files import load_params_file
from underact2r_ros.planning.batch import plan_moves
from underact2r_ros.study.spec import random_pair
_, cc = load_params_file(json.loads(sys.argv[1]))
rng = np.random.default_rng(int(sys.argv[2]))
pairs = [random_pair(rng) for _ in range(int(sys.argv[3]))]
rows = [[r.outcome, r.reason, [list(s) for s in r.stage_times], list(r.final_state), r.legs, r.rollouts]
        for r in plan_moves(pairs, cc.arm, cc.settings, 250.0)]
print(json.dumps({"implementation": implementation(), "rows": rows}))
"""


def _require_compiled() -> None:
    if implementation() != "compiled (mypyc)":
        why = f"the extensions are not built ({implementation()}): UNDERACT2R_COMPILE=1 python setup.py build_ext"
        if os.environ.get("UNDERACT2R_REQUIRE_COMPILED") == "1":
            pytest.fail(why)
        pytest.skip(why)


def _env(pure: bool) -> dict[str, str]:
    env = dict(os.environ)
    env.pop(PURE_ENV, None)
    if pure:
        env[PURE_ENV] = "1"
    return env


def _child(pure: bool) -> dict:
    proc = subprocess.run([sys.executable, "-c", CHILD, json.dumps(STACK), str(PAIRS_SEED), str(PAIRS)],
                          capture_output=True, text=True, env=_env(pure), cwd=ROOT, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout)


def _close(a, b, tol=1e-12) -> bool:
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(_close(x, y, tol) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return (np.isnan(a) and np.isnan(b)) or abs(a - b) <= tol
    return a == b


def test_every_module_of_the_compiled_layers_is_an_extension_when_built():
    _require_compiled()
    assert compiled_modules() == layer_modules()
    assert all(not m.endswith(".interfaces") for m in compiled_modules())  # Protocols stay Python


def test_planned_pairs_agree_with_the_sources_outcome_for_outcome():
    _require_compiled()
    compiled, pure = _child(pure=False), _child(pure=True)
    assert compiled["implementation"] == "compiled (mypyc)" and pure["implementation"] == "python"
    assert len(pure["rows"]) == PAIRS
    # Outcome and reason exactly; stage times (s), final state (rad, rad/s), legs and rollouts to 1e-12.
    for c, p in zip(compiled["rows"], pure["rows"], strict=True):
        assert c[:2] == p[:2]
        assert _close(c, p), (c, p)
    assert any(r[0] == "success" for r in pure["rows"])


def test_simulate_json_is_the_same_compiled_and_from_the_sources(tmp_path):
    _require_compiled()
    docs = []
    for pure in (False, True):
        out = tmp_path / f"{pure}.json"
        proc = subprocess.run([sys.executable, "-m", "underact2r_ros.cli.simulate", "--rate", "250",
                               "--params-file", STACK[0], "--params-file", STACK[1], "--json", str(out)],
                              capture_output=True, text=True, env=_env(pure), cwd=ROOT, timeout=300, check=False)
        assert proc.returncode == 0, proc.stderr[-2000:]
        docs.append(json.loads(out.read_text()))
    assert docs[0]["outcome"] == "success"
    assert _close(_flat(docs[0]), _flat(docs[1]))


def _flat(doc, prefix=""):
    """The document as a sorted list of [path, value] (numbers as float), so _close compares every leaf."""
    if isinstance(doc, dict):
        return sorted(x for k, v in doc.items() for x in _flat(v, f"{prefix}/{k}"))
    if isinstance(doc, list):
        return [x for i, v in enumerate(doc) for x in _flat(v, f"{prefix}[{i}]")]
    value = float(doc) if isinstance(doc, (int, float)) and not isinstance(doc, bool) else doc
    return [[prefix, value]]
