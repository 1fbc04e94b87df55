"""The installed package's version, for every command's --version."""

from __future__ import annotations


def package_version() -> str:
    try:
        from importlib.metadata import version

        return version("underact2r_ros")
    except Exception:  # run from a source tree that was never installed
        return "unknown (not installed)"
