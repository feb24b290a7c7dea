"""Short excerpts of refused inputs: an error message never echoes more than this."""

from __future__ import annotations

from typing import Any

EXCERPT_CHARS = 60
"""An error message shows at most this much of the input it refuses."""


def excerpt(value: Any, limit: int = EXCERPT_CHARS) -> str:
    """``repr(value)`` cut to ``limit`` characters (a 4 MB input is not echoed back)."""
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # e.g. an int of more than 4300 digits
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."
