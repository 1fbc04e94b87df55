"""The project's two exceptions, one home each: every layer raises them, none defines its own."""

from __future__ import annotations

# Longest message an error carries: an echoed input (a 50 MB string, an anchor bomb's expansion) is cut.
MAX_MESSAGE = 2000


def one_line(text: str, limit: int = MAX_MESSAGE) -> str:
    """text on one line, cut to limit characters (an echoed input must not flood a terminal or a log)."""
    flat = " ".join(str(text).split())
    return flat if len(flat) <= limit else flat[: limit - 3] + "..."


def _cut(text: str, limit: int = MAX_MESSAGE) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


class ConfigError(ValueError):
    """A parameter is missing, of the wrong type or out of its allowed range.

    ``field`` names the offending parameter so that callers can point at it. The message is cut to
    MAX_MESSAGE characters.
    """

    def __init__(self, field: str, message: str) -> None:
        field = _cut(str(field), 200)
        super().__init__(_cut(f"{field}: {message}"))
        self.field = field


class GoalRefused(ValueError):
    """A goal that cannot or should not be attempted; the message says why (cut to MAX_MESSAGE characters).
    rollouts: how many the planner spent before it refused (0 when it did not plan)."""

    def __init__(self, reason: str = "", rollouts: int = 0) -> None:
        super().__init__(_cut(str(reason)))
        self.rollouts = rollouts
