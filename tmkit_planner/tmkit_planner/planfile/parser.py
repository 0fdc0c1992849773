r"""The exact TMKit plan-file parser (the grammar of TMKit's lexer ``src/planfile.l``), and reading
plan files from strings, streams and paths.

The grammar is TMKit's lexer (``src/planfile.l``), line by line:

* ``[ \t]*`` then ``#...`` or nothing: a comment or blank line.
* ``[ \t]*`` then one of ``a m p r`` then ``[ \t]+`` starts a statement.
* ``a``: the text up to the first ``#`` (which starts a comment), trimmed; it
  must not be empty.
* ``m``: names ``[!-~]+`` separated by blanks; a name cannot start with ``#``
  (there ``#`` starts a comment), but may contain it (``m j#1 j2``).
* ``p``: numbers separated by blanks; ``#`` anywhere starts a comment.
* ``r``: exactly two names ``[!-~]+`` (here ``#`` is part of a name, even at its
  start); after them a comment, or another statement on the same line.

Extensions (input TMKit rejects, read here): CRLF line ends, the number
spellings ``+1``, ``.5``, ``1E5``, ``1e+5``, and trailing blanks or a comment on a
last line without a line end.  Deliberately
stricter than TMKit: an action must have text, a motion plan at least one
variable and one waypoint, every waypoint one finite value per variable, and no
control character (other than tab) may appear anywhere, comments included.
"""

from __future__ import annotations

import math
import os
import re
from typing import IO, Any

import numpy as np

from .. import files as _files
from . import kernels as _kernels
from .bulk import BULK_CHUNK, read_block
from .plan import Action, MotionPlan, Op, Plan, PlanFileError, Reparent
from .syntax import BAD_CHAR, BLANKS, NAME, NUMBER, TOKEN, char_name

#: A parse stops collecting errors after this many (the first is always raised).
MAX_REPORTED_ERRORS = 100


#: A line that is not a plain waypoint line (used to find blocks of ``p`` lines).
_NOT_P_LINE = re.compile(r"\n(?!p )")


class Parser:
    """TMKit's grammar, line by line, with a bulk path for blocks of plain ``p`` lines.

    The bulk path only ever takes a block when every line in it is ``p`` followed
    by numbers in JSON's number syntax separated by single spaces (a subset of
    the exact grammar, read to the same values); any other block goes line by line.
    """

    def __init__(self, filename: str, max_errors: int = MAX_REPORTED_ERRORS, kernel: Any = None):
        self.filename = filename
        #: the compiled waypoint kernel (:func:`.kernels.load`; ``kernel`` False: none, a function:
        #: that one), or None: the NumPy/orjson bulk path
        self.kernel = kernel if callable(kernel) else _kernels.load() if kernel is None or kernel else None
        if kernel is True and self.kernel is None:
            raise RuntimeError(f"no plan-file kernel: {_kernels.origin()}")
        self.max_errors = max_errors
        self.errors: list[PlanFileError] = []
        self.ops: list[Op] = []
        # open motion plan: variables, line number of its 'm', collected rows
        self.m_vars: tuple[str, ...] | None = None
        self.m_line = 0
        self.m_col = 1
        self.m_blocks: list[np.ndarray] = []
        self.m_rows: list[list[float]] = []
        self.m_bad = False  # the open motion plan already had an error
        # the kernel path's rows of the open motion plan: out[:used], out of room for more
        self.out: np.ndarray | None = None
        self.used = 0

    # -- error handling
    def error(self, line: int, col: int, msg: str) -> None:
        if len(self.errors) < self.max_errors:
            self.errors.append(PlanFileError(self.filename, line, col, msg))

    @property
    def full(self) -> bool:
        return len(self.errors) >= self.max_errors

    # -- motion plan assembly
    def _flush_rows(self) -> None:
        if self.m_rows:
            self.m_blocks.append(np.array(self.m_rows, dtype=np.float64).reshape(-1, len(self.m_vars)))
            self.m_rows = []

    def close_motion(self) -> None:
        if self.m_vars is None:
            return
        if self.out is not None:
            if self.used:
                w = self.out[: self.used]
                if 2 * self.used < len(self.out):
                    w = w.copy()  # not a view of a buffer mostly unused
                self.m_blocks.append(w.reshape(-1, len(self.m_vars)))
            self.out, self.used = None, 0
        self._flush_rows()
        if not self.m_blocks:
            if not self.m_bad:
                self.error(self.m_line, self.m_col, "motion plan 'm' is not followed by any waypoint 'p' line")
        elif not self.m_bad:
            w = self.m_blocks[0] if len(self.m_blocks) == 1 else np.concatenate(self.m_blocks)
            mp = MotionPlan.__new__(MotionPlan)
            w.flags.writeable = False
            mp.variables = self.m_vars
            mp.waypoints = w
            self.ops.append(mp)
        self.m_vars = None
        self.m_blocks = []
        self.m_rows = []
        self.m_bad = False

    # -- main loop
    def parse(self, text: str) -> Plan:
        if self.kernel is not None:
            self._parse_kernel(text)
        else:
            self._parse_bulk(text)
        self.close_motion()
        if self.errors:
            first_error = self.errors[0]
            first_error.errors = list(self.errors)
            raise first_error
        return Plan(self.ops)

    def _parse_kernel(self, text: str) -> None:
        """Every line through :meth:`statement`, but for the runs of waypoint lines the compiled
        kernel reads (:mod:`.kernels_jit`: it stops at any line it does not prove valid and
        read exactly, which then goes through :meth:`statement`)."""
        # ASCII text (what a plan file nearly always is) encodes as a copy; the error handler
        # alone makes encode take 8x longer, so it is asked for only where it matters
        data = text.encode() if text.isascii() else text.encode("utf-8", "surrogatepass")
        buf = np.frombuffer(data, np.uint8)
        n = len(data)
        cur, lineno = 0, 1
        kernel = self.kernel
        while cur < n and not self.full:
            if data[cur] == 112 and self.m_vars is not None and not self.m_bad:  # a "p" line
                k = len(self.m_vars)
                if self.out is None:
                    # room for every waypoint the rest could hold ("p" and k values of at least
                    # " d" each a line): pages never written are never mapped, and what is read
                    # is copied out of a buffer mostly unused (close_motion); counting the lines
                    # to size it exactly cost more than that copy
                    self.out, self.used = np.empty(((n - cur) // (2 * k + 2) + 1) * k), 0
                    self._flush_rows()
                rows, cur = kernel(buf, cur, k, self.out, self.used)
                self.used += rows * k
                lineno += rows
                if cur >= n:
                    break
            e = data.find(b"\n", cur)
            if e < 0:
                e = n
            self.statement(lineno, data[cur:e].decode("utf-8", "surrogatepass"))
            if self.m_rows and self.out is not None:  # a waypoint the exact parser read
                row = self.m_rows.pop()
                k = len(row)
                if self.used + k > len(self.out):
                    self.out = np.concatenate([self.out[: self.used], np.empty(max(self.used, 64 * k))])
                self.out[self.used : self.used + k] = row
                self.used += k
            lineno += 1
            cur = e + 1

    def _parse_bulk(self, text: str) -> None:
        n = len(text)
        cur, lineno = 0, 1
        starts = _NOT_P_LINE.finditer(text)
        first = 0 if not text.startswith("p ") else None
        while not self.full:
            if first is not None:
                s, first = first, None
            else:
                m = next(starts, None)
                s = n if m is None else m.end()
            if s > cur:  # text[cur:s] is a run of lines that all start with "p "
                lineno = self.p_lines(text, cur, s, lineno)
                if self.full:
                    break
            if s >= n:
                break
            e = text.find("\n", s)
            if e < 0:
                e = n
            self.statement(lineno, text[s:e])
            lineno += 1
            cur = e + 1

    def p_lines(self, text: str, start: int, end: int, lineno: int) -> int:
        """Parse the ``p`` lines of ``text[start:end]`` (which ends at a line end); return the next line number."""
        while start < end and not self.full:
            stop = end
            if end - start > BULK_CHUNK:
                stop = text.find("\n", start + BULK_CHUNK, end) + 1 or end
            block = text[start:stop]
            rows = block.count("\n") + (0 if block.endswith("\n") else 1)
            if not (self.m_vars is not None and not self.m_bad and self._bulk(block, rows)):
                lines = block.split("\n")
                if block.endswith("\n"):
                    lines.pop()
                for k, line in enumerate(lines):
                    self.statement(lineno + k, line)
                    if self.full:
                        break
            lineno += rows
            start = stop
        return lineno

    def _bulk(self, block: str, rows: int) -> bool:
        """Read a block of canonical waypoint lines at once (:func:`.bulk.read_block`); False when it is not one."""
        arr = read_block(block, rows, len(self.m_vars))  # type: ignore[arg-type]
        if arr is None:
            return False
        self._flush_rows()
        self.m_blocks.append(arr)
        return True

    # -- one line
    def statement(self, lineno: int, raw: str) -> None:
        line = raw[:-1] if raw.endswith("\r") else raw
        bad = BAD_CHAR.search(line)
        if bad is not None:
            c = bad.group()
            if c == "\r":
                msg = "carriage return not followed by a line feed (line ends are LF or CRLF)"
            elif "\ud800" <= c <= "\udfff":
                msg = f"lone surrogate {char_name(c)} is not a character (a plan file is UTF-8 text)"
            else:
                msg = f"control character {char_name(c)} is not allowed in a plan file"
            self.error(lineno, bad.start() + 1, msg)
            if self.m_vars is not None:
                self.m_bad = True
            return
        self._statement(lineno, line, 0)

    def _statement(self, lineno: int, line: str, i: int) -> None:
        n = len(line)
        while i < n and line[i] in BLANKS:
            i += 1
        if i >= n or line[i] == "#":
            return  # blank or comment
        letter = line[i]
        if i + 1 < n and line[i + 1] not in BLANKS:
            word = TOKEN.match(line, i).group()
            self.error(lineno, i + 1, f"unknown statement {word!r}; expected 'a', 'r', 'm', 'p' or '#'")
            return
        if letter == "p":
            self.waypoint(lineno, line, i)
            return
        if letter not in "arm":
            self.error(lineno, i + 1, f"unknown statement {letter!r}; expected 'a', 'r', 'm', 'p' or '#'")
            return
        self.close_motion()
        if letter == "a":
            hash_at = line.find("#", i + 1)
            text = line[i + 1 : n if hash_at < 0 else hash_at].strip(BLANKS)
            if not text:
                self.error(lineno, i + 1, "action 'a' has no text (TMKit's plan files have no empty action)")
                return
            self.ops.append(Action(text))
        elif letter == "r":
            self.reparent(lineno, line, i)
        else:
            self.motion(lineno, line, i)

    def _names(self, lineno: int, line: str, tokens: list[re.Match]) -> bool:
        ok = True
        for t in tokens:
            if not NAME.fullmatch(t.group()):
                off = next(k for k, c in enumerate(t.group()) if not ("!" <= c <= "~"))
                c = t.group()[off]
                self.error(
                    lineno,
                    t.start() + off + 1,
                    f"character {char_name(c)} is not allowed in a name (names are printable ASCII without blanks)",
                )
                ok = False
        return ok

    def reparent(self, lineno: int, line: str, i: int) -> None:
        tokens = []
        pos = i + 1
        for t in TOKEN.finditer(line, pos):
            tokens.append(t)
            if len(tokens) == 2:
                break
        if len(tokens) != 2:
            self.error(lineno, i + 1, f"reparent 'r' needs exactly two names (FRAME NEW_PARENT), got {len(tokens)}")
            return
        if not self._names(lineno, line, tokens):
            return
        self.ops.append(Reparent(tokens[0].group(), tokens[1].group()))
        rest = tokens[1].end()
        tail = TOKEN.search(line, rest)
        if tail is None or tail.group().startswith("#"):
            return
        if tail.group() in ("a", "r", "m", "p"):
            self._statement(lineno, line, rest)  # as in TMKit, another statement may follow
            return
        self.error(
            lineno,
            tail.start() + 1,
            f"unexpected {tail.group()!r} after the two names of reparent 'r' "
            "(expected a comment or the end of the line)",
        )

    def motion(self, lineno: int, line: str, i: int) -> None:
        tokens = []
        for t in TOKEN.finditer(line, i + 1):
            if t.group().startswith("#"):
                break  # a comment
            tokens.append(t)
        self.m_line, self.m_col = lineno, i + 1
        self.m_vars = tuple(t.group() for t in tokens)
        self.m_blocks, self.m_rows, self.m_bad = [], [], False
        self.out, self.used = None, 0
        if not tokens:
            self.error(lineno, i + 1, "motion plan 'm' needs at least one variable name")
            self.m_bad = True
            return
        if not self._names(lineno, line, tokens):
            self.m_bad = True
        seen: set[str] = set()
        for t in tokens:
            name = t.group()
            if name in seen:
                self.error(lineno, t.start() + 1, f"variable {name!r} named twice in motion plan 'm'")
                self.m_bad = True
            seen.add(name)

    def waypoint(self, lineno: int, line: str, i: int) -> None:
        if self.m_vars is None:
            self.error(
                lineno,
                i + 1,
                "waypoint 'p' does not follow a motion plan 'm' line or another 'p' line",
            )
            return
        hash_at = line.find("#", i + 1)
        end = len(line) if hash_at < 0 else hash_at
        toks = list(TOKEN.finditer(line, i + 1, end))
        k = len(self.m_vars)
        row: list[float] = []
        ok = True
        for t in toks:
            tok = t.group()
            if not NUMBER.fullmatch(tok):
                self.error(lineno, t.start() + 1, f"malformed number {tok!r}")
                ok = False
                continue
            x = float(tok)
            if not math.isfinite(x):
                self.error(lineno, t.start() + 1, f"number {tok!r} is out of range; waypoints must be finite")
                ok = False
                continue
            row.append(x)
        if ok and len(toks) != k:
            self.error(
                lineno,
                i + 1,
                f"waypoint has {len(toks)} values but the motion plan 'm' on line {self.m_line} has {k} variables",
            )
            ok = False
        if not ok:
            self.m_bad = True
        elif not self.m_bad:
            self.m_rows.append(row)


#: Largest plan file :func:`parse_file` and :func:`parse_stream` read (bytes).
MAX_FILE_BYTES = 256 * 1024 * 1024


def parse_string(text: str, filename: str = "<string>") -> Plan:
    """Parse plan-file text.  Raises :class:`PlanFileError` on bad input."""
    if not isinstance(text, str):
        raise TypeError(f"plan-file text must be str, got {type(text).__name__}")
    return Parser(filename).parse(text)


def _too_big(name: str) -> PlanFileError:
    return PlanFileError(
        name, 1, 1, f"plan file is larger than the maximum of {MAX_FILE_BYTES} bytes (planfile.MAX_FILE_BYTES)"
    )


def parse_stream(stream: IO, filename: str | None = None) -> Plan:
    """Parse a plan file from an open stream, text or binary (at most :data:`MAX_FILE_BYTES`)."""
    name = str(filename or getattr(stream, "name", None) or "<stream>")
    data = stream.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        raise _too_big(name)
    if isinstance(data, bytes):
        data = decode(data, name)
    return parse_string(data, filename=name)


def decode(data: bytes, filename: str) -> str:
    """Plan-file bytes as text; bytes that are not UTF-8 are a located PlanFileError."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        col = len(data[data.rfind(b"\n", 0, e.start) + 1 : e.start].decode("utf-8", "replace")) + 1
        raise PlanFileError(filename, line, col, "file is not UTF-8 text") from None


def read_bytes(path: str | os.PathLike[str], limit: int | None = None) -> bytes:
    """The bytes of a regular file of at most ``limit`` (default :data:`MAX_FILE_BYTES`) bytes.

    Devices, FIFOs, sockets and directories are refused at once (the file is opened
    without blocking and checked before anything is read, :mod:`tmkit_planner.files`);
    so is a file that is or grows larger than the limit: :class:`PlanFileError` at
    ``path:1:1``.  A file that cannot be opened (missing, no permission) is the
    ``OSError`` of ``open``.
    """
    p = os.fspath(path)
    try:
        return _files.read_bytes(p, "plan file", MAX_FILE_BYTES if limit is None else limit)
    except _files.FileRefused as e:
        raise PlanFileError(p, 1, 1, e.reason) from None


def parse_file(path: str | os.PathLike[str]) -> Plan:
    """Parse a plan file from a path (a regular file of at most :data:`MAX_FILE_BYTES` bytes).

    Too large, not a regular file or not UTF-8 is a PlanFileError; a file that cannot
    be opened is an ``OSError``.
    """
    p = os.fspath(path)
    return parse_string(decode(read_bytes(p), p), filename=p)
