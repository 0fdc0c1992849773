"""Bounded reads of the files the planner and the command line are given (ROS-free).

Every input file (PDDL domain and problem, scene, start world, plan file) is read
through :func:`read_bytes` or :func:`read_text`:

* The file is opened with ``O_NONBLOCK``, so opening a FIFO never waits for a
  writer, and ``fstat`` of the open descriptor (not of the name, which could be
  swapped in between) must show a **regular file**: devices (``/dev/zero``),
  FIFOs, sockets and directories are refused before anything is read.
* Its size must be within the **limit of its kind** (:data:`LIMITS`), checked
  before reading; reading stops one byte past the limit, so a file that grows
  while it is read is refused too, never read to the end.
* Text must be UTF-8; the first invalid byte is reported as ``file:line:col``.

A refusal is a :class:`FileRefused` (a ``ValueError``) whose message names the
file; a file that cannot be opened at all (missing, no permission) is the
``OSError`` of ``open`` (:func:`read_input` makes it a :class:`FileRefused` too).

:func:`cache_dir` is where tmkit keeps what outlives a process (the PDDL parser's
grammar tables, the checker's kernels compiled ahead of time), and only there.
"""

from __future__ import annotations

import os
import stat

__all__ = [
    "LIMITS",
    "MAX_PDDL_BYTES",
    "MAX_PLAN_BYTES",
    "MAX_SCENE_BYTES",
    "MAX_WORLD_BYTES",
    "FileRefused",
    "cache_dir",
    "check_bag",
    "check_regular",
    "read_bytes",
    "read_input",
    "read_text",
]

#: A PDDL domain or problem file (the same bound as PDDL text sent in a request).
MAX_PDDL_BYTES = 1024 * 1024
#: A scene YAML file.
MAX_SCENE_BYTES = 4 * 1024 * 1024
#: A start-world JSON file.
MAX_WORLD_BYTES = 16 * 1024 * 1024
#: A TMKit plan file.
MAX_PLAN_BYTES = 256 * 1024 * 1024
#: A bag's ``metadata.yaml``.
MAX_BAG_METADATA_BYTES = 16 * 1024 * 1024
#: A robray scene file, a semantics script.
MAX_SOURCE_BYTES = 16 * 1024 * 1024

#: Size limit of each kind of input file, bytes (documented in the README, "Limits of requests").
LIMITS: dict[str, int] = {
    "PDDL domain": MAX_PDDL_BYTES,
    "PDDL problem": MAX_PDDL_BYTES,
    "scene": MAX_SCENE_BYTES,
    "start world": MAX_WORLD_BYTES,
    "plan file": MAX_PLAN_BYTES,
    "robray file": MAX_SOURCE_BYTES,
    "script": MAX_SOURCE_BYTES,
    "bag metadata": MAX_BAG_METADATA_BYTES,
}


class FileRefused(ValueError):
    """A file that is not read: not a regular file, over its size limit, or not UTF-8 text.

    ``path``, ``line`` and ``column`` (1-based; line 1, column 1 when the whole file is
    meant) and ``reason`` (the message without the place).
    """

    def __init__(self, path: str, reason: str, line: int = 0, column: int = 0):
        self.path = path
        self.reason = reason
        self.line = line
        self.column = column
        where = f"{path}:{line}:{column}" if line else path
        super().__init__(f"{where}: {reason}")


def _limit(kind: str, limit: int | None) -> int:
    if limit is not None:
        return int(limit)
    return LIMITS.get(kind, MAX_PDDL_BYTES)


def check_regular(fd: int, path: str, kind: str = "file", limit: int | None = None) -> int:
    """The size of the open file ``fd``; :class:`FileRefused` when it is not a regular file or too large."""
    st = os.fstat(fd)
    if stat.S_ISDIR(st.st_mode):
        raise FileRefused(path, f"not a regular file: a directory (a {kind} must be a file)")
    if not stat.S_ISREG(st.st_mode):
        raise FileRefused(path, f"not a regular file (a {kind} must be one; devices, FIFOs and sockets are refused)")
    lim = _limit(kind, limit)
    if st.st_size > lim:
        raise FileRefused(path, f"larger than the maximum of {lim} bytes for a {kind} ({st.st_size} bytes)")
    return st.st_size


def read_bytes(path: str | os.PathLike[str], kind: str = "file", limit: int | None = None) -> bytes:
    """The bytes of the regular file ``path`` of at most ``limit`` bytes (default: the limit of ``kind``).

    Raises :class:`FileRefused` (not regular, too large) or the ``OSError`` of opening it.
    """
    p = os.fspath(path)
    lim = _limit(kind, limit)
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOCTTY", 0)
    fd = os.open(p, flags)
    try:
        check_regular(fd, p, kind, lim)
        chunks = []
        total = 0
        while True:
            chunk = os.read(fd, min(1 << 24, lim + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > lim:
                raise FileRefused(p, f"larger than the maximum of {lim} bytes for a {kind} (it grew while read)")
        return b"".join(chunks)
    finally:
        os.close(fd)


def decode(data: bytes, path: str, kind: str = "file") -> str:
    """``data`` as UTF-8 text; :class:`FileRefused` at the line and column of the first invalid byte."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        col = len(data[data.rfind(b"\n", 0, e.start) + 1 : e.start].decode("utf-8", "replace")) + 1
        raise FileRefused(
            path, f"not UTF-8 text (byte 0x{data[e.start]:02x}); a {kind} must be UTF-8", line, col
        ) from None


def read_text(path: str | os.PathLike[str], kind: str = "file", limit: int | None = None) -> str:
    """The UTF-8 text of a regular file within its limit (see :func:`read_bytes` and :func:`decode`)."""
    p = os.fspath(path)
    return decode(read_bytes(p, kind, limit), p, kind)


def read_input(path: str | os.PathLike[str], kind: str = "file", limit: int | None = None) -> str:
    """:func:`read_text`, with a file that cannot be opened a :class:`FileRefused` too (one error type)."""
    p = os.fspath(path)
    try:
        return read_text(p, kind, limit)
    except FileRefused:
        raise
    except OSError as e:
        raise FileRefused(p, f"cannot read the {kind}: {e.strerror or e}") from None


def check_bag(path: str | os.PathLike[str]) -> None:
    """A bag (a rosbag2 directory, or one ``.mcap``/``.db3`` file) whose every file is a regular
    file, and whose ``metadata.yaml`` is within :data:`MAX_BAG_METADATA_BYTES`: nothing in it can
    make a reader block (a FIFO) or read forever (a device).  :class:`FileRefused` otherwise; a
    missing path is left to the bag reader to report."""
    p = os.fspath(path)
    try:
        st = os.stat(p)
    except OSError:
        return
    if stat.S_ISDIR(st.st_mode):
        try:
            names = sorted(os.listdir(p))
        except OSError as e:
            raise FileRefused(p, f"cannot list the bag directory: {e.strerror or e}") from None
        for name in names:
            q = os.path.join(p, name)
            try:
                sq = os.stat(q)
            except OSError:
                continue  # a dangling link: the reader reports what it misses
            if stat.S_ISDIR(sq.st_mode):
                continue
            if not stat.S_ISREG(sq.st_mode):
                raise FileRefused(
                    q, "not a regular file (a bag holds files only; devices, FIFOs and sockets are refused)"
                )
            if name == "metadata.yaml" and sq.st_size > MAX_BAG_METADATA_BYTES:
                raise FileRefused(
                    q,
                    f"larger than the maximum of {MAX_BAG_METADATA_BYTES} bytes for a bag's metadata ({sq.st_size})",
                )
    elif not stat.S_ISREG(st.st_mode):
        raise FileRefused(p, "not a regular file or directory (a bag is a directory or one file)")


def cache_dir() -> str | None:
    """The directory of tmkit's caches that outlive a process: ``$TMKIT_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/tmkit``, else ``~/.cache/tmkit``; created on first use (mode 0700).
    None when it cannot be created or written, when ``TMKIT_CACHE_DIR`` is empty, or when it is
    not this user's own or others may write to it (caches are read with pickle, and the
    checker's kernels loaded as native code): then nothing is cached."""
    d = os.environ.get("TMKIT_CACHE_DIR")
    if d is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        d = os.path.join(base, "tmkit")
    if not d:
        return None
    try:
        os.makedirs(d, mode=0o700, exist_ok=True)
        st = os.stat(d)
    except OSError:
        return None
    # read with pickle and loaded as native code: only from a directory no one else can write to
    if st.st_uid != os.getuid() or st.st_mode & 0o022 or not os.access(d, os.W_OK):
        return None
    return d
