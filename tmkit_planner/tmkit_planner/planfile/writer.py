"""Writing plans: canonical, lossless plan-file text (shortest round-trip numbers), files written atomically."""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Iterable
from typing import IO

import numpy as np
import orjson

from .plan import Action, MotionPlan, Plan, Reparent
from .syntax import BAD_CHAR


def _waypoint_text(w: np.ndarray) -> str:
    """``p`` lines of a waypoint block, shortest round-trip float text."""
    body = orjson.dumps(np.ascontiguousarray(w, dtype=np.float64), option=orjson.OPT_SERIALIZE_NUMPY).decode()
    # body is "[[x,y],[z,w]]"; TMKit's numbers have no "+" in the exponent
    return "p " + body[2:-2].replace("],[", "\np ").replace(",", " ").replace("e+", "e") + "\n"


def _chunks(plan: Plan, header: str | None) -> Iterable[str]:
    if header:
        for hl in header.split("\n"):
            hl = hl[:-1] if hl.endswith("\r") else hl
            if BAD_CHAR.search(hl):
                raise ValueError(f"header line {hl!r} holds a control character; a plan file cannot")
            yield f"# {hl}\n" if hl else "#\n"
    for op in plan.ops:
        if isinstance(op, Action):
            yield f"a {op.text}\n"
        elif isinstance(op, Reparent):
            yield f"r {op.frame} {op.new_parent}\n"
        elif isinstance(op, MotionPlan):
            yield "m " + " ".join(op.variables) + "\n"
            yield _waypoint_text(op.waypoints)
        else:  # pragma: no cover - Plan validates its ops
            raise ValueError(f"not a plan op: {op!r}")


def write(plan: Plan, stream: IO[str], header: str | None = None) -> None:
    """Write ``plan`` to a text stream; ``header`` becomes leading ``#`` comment lines."""
    for chunk in _chunks(plan, header):
        stream.write(chunk)


def dumps(plan: Plan, header: str | None = None) -> str:
    """The canonical plan-file text of ``plan``."""
    return "".join(_chunks(plan, header))


_tmp_counter = 0
_tmp_lock = threading.Lock()


def write_file(plan: Plan, path: str | os.PathLike[str], header: str | None = None) -> None:
    """Write ``plan`` to ``path`` atomically (a temporary file renamed into place).

    On any failure the temporary file is removed and ``path`` is left as it was.
    """
    global _tmp_counter
    p = os.fspath(path)
    with _tmp_lock:
        _tmp_counter += 1
        tmp = f"{p}.tmp-{os.getpid()}-{_tmp_counter}"
    try:
        with open(tmp, "x", encoding="utf-8", newline="\n") as f:
            write(plan, f, header=header)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
