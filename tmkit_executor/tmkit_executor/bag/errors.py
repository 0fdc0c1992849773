"""The one error type of the bag package."""

from __future__ import annotations

__all__ = ["BagError"]


class BagError(RuntimeError):
    """A bag cannot be written, read or recovered; the message says why."""
