"""YAML as rcl reads it, for params files, -p values and study files: one reader, bounded.

rcl's parser types a scalar as a bool, an integer or a double (strtod) before a string, so ``1e-4``, ``1.0e1`` and
``1.0e308`` are doubles to it; PyYAML's YAML 1.1 rules read them as strings. rcl refuses anchors and aliases; a
duplicated key is a mistake whichever copy would win. So this reader: types such numbers as floats, refuses
anchors, aliases and duplicate keys (naming the key), and bounds the file's size and the nesting depth, so that a
hostile file costs neither minutes nor gigabytes nor a RecursionError. Every problem is a ConfigError.
"""

from __future__ import annotations

import os
import re
from typing import Any

import yaml

from underact2r_ros.errors import ConfigError

MAX_FILE_BYTES = 1 << 20  # 1 MiB: a params or study file is a few kB
MAX_DEPTH = 32            # mappings and lists inside one another
# A number rcl's strtod reads but YAML 1.1 does not: an exponent without a dot, or without a signed exponent.
_FLOAT = re.compile(r"^[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+|[0-9]+)(?:[eE][-+]?[0-9]+)$|^[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+)$")


class _Loader(yaml.SafeLoader):
    """SafeLoader with rcl's number typing, no anchors or aliases, no duplicate keys, bounded depth."""

    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise ConfigError(self._field, f"{self._where} uses a YAML anchor or alias ({_mark(event)}): ROS "
                                           f"params files do not allow them; write the value out")
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise ConfigError(self._field, f"{self._where} is nested deeper than {MAX_DEPTH} levels "
                                               f"({_mark(event)})")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, (list, dict)):
                raise ConfigError(self._field, f"{self._where} has a list or mapping as a key ({_mark(key_node)})")
            if key in seen:
                raise ConfigError(str(key), f"appears twice in the same mapping of {self._where} "
                                            f"({_mark(key_node)}); keep one")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)

    _where = "the YAML"
    _field = "yaml"


_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))


def _mark(thing: Any) -> str:
    mark = getattr(thing, "start_mark", None)
    return f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "here"


def parse(text: str, where: str, field: str = "yaml") -> Any:
    """The YAML document in text; where names it in errors (a path), field is the error's field."""
    loader = _Loader(text)
    loader._where, loader._field = where, field
    try:
        return loader.get_single_data()
    except yaml.YAMLError as exc:
        raise ConfigError(field, f"{where} is not valid YAML: {' '.join(str(exc).split())}") from None
    finally:
        loader.dispose()


def load(path: str, what: str = "params_file") -> Any:
    """The YAML document in the file at path; what names the file's role in errors."""
    return parse(read_text(path, what), repr(path), what)


def read_text(path: str, what: str) -> str:
    """The file's text, at most MAX_FILE_BYTES of UTF-8; what names the file's role in errors."""
    try:
        size = os.stat(path).st_size
        if size > MAX_FILE_BYTES:
            raise ConfigError(what, f"{path!r} is {size} bytes; at most {MAX_FILE_BYTES} are read")
        with open(path, encoding="utf-8") as f:
            text = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(what, f"cannot read {path!r}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(what, f"{path!r} is not UTF-8 text: {exc.reason}") from None
    return text
