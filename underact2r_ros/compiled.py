"""Which implementation of the inner loop is running: the mypyc-compiled modules or plain Python.

The core, control and planning layers are written once, in typed Python. An install with
``UNDERACT2R_COMPILE=1`` (setup.py, docs/speed.md) also compiles them with mypyc into C extensions
that sit beside the sources; Python imports an extension before a source of the same name. Nothing
else changes: the same source, the same float operations in the same order, hence the same results.

``UNDERACT2R_PURE_PYTHON=1`` in the environment (read once, when the package is first imported)
makes this process import the sources even where extensions are built: for a debugger, for a
profiler that must see every function, and for the test that checks both paths agree.

An extension built from an older source would run the old code silently, so the build records a
hash of every compiled source (SOURCES_STAMP) and the package compares it at import: on any
difference it warns once and imports the sources.
"""

from __future__ import annotations

import hashlib
import importlib.abc
import importlib.machinery
import importlib.util
import os
import sys
import warnings
from collections.abc import Sequence
from types import ModuleType

PURE_ENV = "UNDERACT2R_PURE_PYTHON"
COMPILE_ENV = "UNDERACT2R_COMPILE"
# Layers setup.py compiles (every module but the Protocols of core/interfaces.py and the packages' __init__).
COMPILED_LAYERS = ("core", "control", "planning")
NOT_COMPILED = ("interfaces.py", "__init__.py")
SOURCES_STAMP = "compiled_sources.sha256"  # beside this file: "<sha256>  <path>" per compiled source
_PACKAGE = __name__.rpartition(".")[0]
_HERE = os.path.dirname(os.path.abspath(__file__))


def compiled_sources(root: str = _HERE) -> list[str]:
    """The sources setup.py compiles, relative to the package folder ``root``, in build order."""
    out = ["errors.py"]
    for layer in COMPILED_LAYERS:
        out += [f"{layer}/{n}" for n in sorted(os.listdir(os.path.join(root, layer)))
                if n.endswith(".py") and n not in NOT_COMPILED]
    return out


def sources_digest(root: str = _HERE) -> str:
    """The stamp's text for the sources as they are now."""
    lines = []
    for rel in compiled_sources(root):
        with open(os.path.join(root, rel), "rb") as f:
            lines.append(f"{hashlib.sha256(f.read()).hexdigest()}  {rel}\n")
    return "".join(lines)


def _stale() -> bool:
    """True when extensions are built here but from sources other than these."""
    stamp = os.path.join(_HERE, SOURCES_STAMP)
    core = os.path.join(_HERE, "core")
    built = any(n.endswith(tuple(importlib.machinery.EXTENSION_SUFFIXES)) for n in os.listdir(core))
    if not (built and os.path.exists(stamp)):
        return False
    with open(stamp) as f:
        return f.read() != sources_digest()


class _SourceOnly(importlib.abc.MetaPathFinder):
    """Finds this package's modules as .py files only, so that a built extension beside one is not loaded."""

    def find_spec(self, fullname: str, path: Sequence[str] | None,
                  target: ModuleType | None = None) -> importlib.machinery.ModuleSpec | None:
        if not fullname.startswith(_PACKAGE + ".") or path is None:
            return None
        leaf = fullname.rpartition(".")[2]
        for folder in path:
            source = os.path.join(folder, leaf + ".py")
            if os.path.isfile(source):
                return importlib.util.spec_from_file_location(fullname, source)
        return None  # a subpackage: the normal finders find its __init__.py


def use_sources_if_asked() -> None:
    """Put the source-only finder first when UNDERACT2R_PURE_PYTHON=1 or the extensions are stale
    (called by the package's __init__)."""
    if any(isinstance(f, _SourceOnly) for f in sys.meta_path):
        return
    if os.environ.get(PURE_ENV, "") == "1":
        sys.meta_path.insert(0, _SourceOnly())
    elif _stale():
        warnings.warn("underact2r_ros: the compiled modules were built from other sources than these; running the "
                      "sources (rebuild: UNDERACT2R_COMPILE=1 python setup.py build_ext --inplace)", stacklevel=2)
        sys.meta_path.insert(0, _SourceOnly())


def layer_modules() -> list[str]:
    """The modules of the layers setup.py compiles, by name (compiled_sources but errors.py)."""
    return [f"{_PACKAGE}.{rel[:-3].replace('/', '.')}" for rel in compiled_sources() if "/" in rel]


def compiled_modules() -> list[str]:
    """The modules of the compiled layers that this process runs as C extensions (empty: plain Python)."""
    return [name for name in layer_modules()
            if not str(getattr(importlib.import_module(name), "__file__", "")).endswith(".py")]


def implementation() -> str:
    """'compiled (mypyc)', 'python' or 'partly compiled (k of n modules)', for --version and the benchmarks."""
    found, expected = len(compiled_modules()), len(layer_modules())
    if found == 0:
        return "python"
    return "compiled (mypyc)" if found == expected else f"partly compiled ({found} of {expected} modules)"
