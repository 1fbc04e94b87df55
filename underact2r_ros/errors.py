"""The project's two exceptions, one home each: every layer raises them, none defines its own."""

from __future__ import annotations


class ConfigError(ValueError):
    """A parameter is missing, of the wrong type or out of its allowed range.

    ``field`` names the offending parameter so that callers can point at it.
    """

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


class GoalRefused(ValueError):
    """A goal that cannot or should not be attempted; the message says why."""
