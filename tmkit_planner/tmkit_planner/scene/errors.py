"""The errors of scene reading and scene queries, and the bounded repr their messages use."""

from __future__ import annotations

import reprlib
from typing import Any

_short_repr = reprlib.Repr()
_short_repr.maxstring = 60
_short_repr.maxother = 60
_short_repr.maxlong = 40


def short_repr(v: Any) -> str:
    """A bounded repr for error messages (huge or deeply nested values stay short)."""
    try:
        return _short_repr.repr(v)
    except (RecursionError, ValueError):
        return f"<{type(v).__name__}>"


class FileRefused(Exception):
    """A scene names a file outside the places this reader may read (see ``allow``)."""


class SceneError(ValueError):
    """A scene file (or scene specification) is invalid.

    ``filename`` is the scene file, ``key`` the dotted path of the offending
    entry (``frames[2].geometry.size``; ``""`` for the file as a whole) and
    ``message`` says what is wrong and what is expected.
    """

    def __init__(self, filename: str, key: str, message: str):
        self.filename = filename
        self.key = key
        self.message = message
        where = f"{filename}: {key}" if key else filename
        super().__init__(f"{where}: {message}")


class ConfigurationError(ValueError):
    """A configuration names unknown variables or has the wrong shape."""


class ReparentError(ValueError):
    """A reparent names an unknown frame or parent, a fixed frame, or makes a cycle."""


#: The one answer to a file a request may not read (whether or not it exists).
REFUSED_MESSAGE = "this file is outside the directories the planner may read (parameter 'allowed_roots')"
