"""What mypyc needs told about a class, with a stand-in where mypy is not installed (docs/speed.md).

Compiled classes refuse plain-Python subclasses unless they allow them; the plant and the controller
are meant to be extended (a load on a joint, a new stage law), so they do. A compiled frozen dataclass
cannot be unpickled the default way (mypyc's __setstate__ assigns fields, which frozen forbids), so
the ones that cross a process (study runs, vetting workers) are rebuilt from their fields.
"""

from __future__ import annotations

import copyreg
import dataclasses
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")

try:
    from mypy_extensions import mypyc_attr
except ImportError:  # a plain-Python install without mypy: the mark only matters to mypyc

    def mypyc_attr(*attrs: str, **kwattrs: object) -> Callable[[T], T]:
        def mark(cls: T) -> T:
            return cls

        return mark


def _by_fields(obj: Any) -> tuple[type, tuple[object, ...]]:
    return type(obj), tuple(getattr(obj, f.name) for f in dataclasses.fields(obj) if f.init)


def picklable(*classes: type) -> None:
    """Let pickle and copy rebuild these frozen dataclasses by calling them with their init fields, in order."""
    for cls in classes:
        copyreg.pickle(cls, _by_fields)


__all__ = ["mypyc_attr", "picklable"]
