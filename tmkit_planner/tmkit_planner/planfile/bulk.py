"""The bulk fast path: blocks of plain ``p`` lines read at once with orjson, widths checked in numpy.

It only ever takes a block when every line in it is ``p`` followed by numbers in
JSON's number syntax separated by single spaces (a subset of the exact grammar,
read to the same values); any other block goes line by line through the parser."""

from __future__ import annotations

import numpy as np
import orjson

#: Bytes a bulk block of waypoint lines may hold.
_BULK_BYTES = b"p 0123456789.-+eE\n"
#: A waypoint block as one JSON array: each row's ``p`` becomes a 0 marker, blanks and line ends commas.
_TO_JSON = bytes.maketrans(b"p \n", b"0,,")
#: Waypoint blocks are parsed in bulk in pieces of about this many characters.
BULK_CHUNK = 1 << 20


def read_block(block: str, rows: int, k: int) -> np.ndarray | None:
    """The ``rows x k`` waypoints of a block of canonical waypoint lines; None when it is not one.

    Every row becomes a marker followed by its numbers in one flat JSON array;
    the markers must then fall exactly at every (k+1)-th place, which checks
    the width of every row without a Python loop over rows.
    """
    if not block.isascii():
        return None  # other characters (lone surrogates included): the exact path reports or reads them
    b = block.encode("ascii")
    if b.translate(None, _BULK_BYTES):
        return None  # other characters: the exact path reports or reads them
    if b.endswith(b"\n"):
        b = b[:-1]
    if b.count(b"p") != rows:
        return None
    # Fast form: every "p" a 0 marker.  Blanks other than single spaces and empty
    # rows are invalid JSON.  When the only zeros are the rows' markers and they
    # sit at every (k+1)-th place, every row has exactly k values.
    try:
        flat = np.array(orjson.loads(b"[" + b.translate(_TO_JSON) + b"]"), dtype=np.float64)
    except (orjson.JSONDecodeError, ValueError, TypeError, OverflowError):
        return None
    if flat.shape == (rows * (k + 1),) and np.count_nonzero(flat == 0.0) == rows:
        grid = flat.reshape(rows, k + 1)
        if not grid[:, 0].any() and np.isfinite(grid).all():
            return np.ascontiguousarray(grid[:, 1:])
        return None
    # Values that are zero: null markers instead (JSON's integer -0 is +0, so -0 goes the exact way).
    j = b"[" + b[2:].replace(b"\np ", b",null,").replace(b" ", b",") + b",null]"
    if b"-0," in j:
        return None  # JSON's integer -0 is +0; the exact path keeps the sign
    try:
        flat = np.array(orjson.loads(j), dtype=np.float64)
    except (orjson.JSONDecodeError, ValueError, TypeError, OverflowError):
        return None
    if flat.shape != (rows * (k + 1),):
        return None
    grid = flat.reshape(rows, k + 1)
    arr = grid[:, :k]
    if not np.isnan(grid[:, k]).all() or not np.isfinite(arr).all():
        return None
    return np.ascontiguousarray(arr)
