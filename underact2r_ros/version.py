"""The installed package's version, for every command's --version."""

from __future__ import annotations


def package_version() -> str:
    try:
        from importlib.metadata import version

        number = version("underact2r_ros")
    except Exception:  # run from a source tree that was never installed
        number = "unknown (not installed)"
    from underact2r_ros.compiled import implementation

    return f"{number}, {implementation()}"
