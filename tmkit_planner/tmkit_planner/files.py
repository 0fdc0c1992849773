"""Bounded reads of the files the planner and the command line are given (ROS-free).

Every input file (PDDL domain and problem, scene, start world, plan file, URDF) is read
through :func:`read_bytes` or :func:`read_text` (a URDF through :func:`read_urdf`, the one
reader of URDF files: the scene, ``scene init``, the sim, TF and ``robot_description``):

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

import contextlib
import errno
import os
import stat
import warnings
from typing import Any

__all__ = [
    "LIMITS",
    "MAX_PDDL_BYTES",
    "MAX_PLAN_BYTES",
    "MAX_SCENE_BYTES",
    "MAX_WORLD_BYTES",
    "CacheWarning",
    "FileRefused",
    "UntrustedPath",
    "cache_dir",
    "check_bag",
    "check_regular",
    "open_trusted",
    "open_trusted_dir",
    "read_bytes",
    "read_cache",
    "read_input",
    "read_text",
    "read_urdf",
    "warn_untrusted",
    "write_cache",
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
#: A cache file (a grammar's tables).
MAX_CACHE_BYTES = 64 * 1024 * 1024
#: A robray scene file, a semantics script, a URDF.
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
    "URDF": MAX_SOURCE_BYTES,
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


def read_urdf(path: str | os.PathLike[str], shown: str | None = None) -> tuple[str, Any]:
    """The text of a URDF and its parsed root element ``<robot>`` (``xml.etree``).

    The one reader of URDF files (tests/test_layers.py holds every other module to it). It reads
    as :func:`read_input` does (a regular file within the limit of a ``URDF``, UTF-8) and raises
    :class:`FileRefused`: at ``file:line:col`` for XML that does not parse, and for a root that is
    not ``<robot>``. ``shown`` is the name errors give (default: ``path``).
    """
    import xml.etree.ElementTree as ET

    p = os.fspath(path)
    name = p if shown is None else shown
    try:
        text = read_text(p, "URDF")
    except FileRefused as e:
        raise FileRefused(name, e.reason, e.line, e.column) from None
    except OSError as e:
        raise FileRefused(name, f"cannot read the URDF: {e.strerror or e}") from None
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        line, col = e.position
        raise FileRefused(name, f"not a readable URDF: {str(e.msg).split(':')[0]}", line, col + 1) from None
    if root.tag != "robot":
        raise FileRefused(name, f"not a URDF: the root element is <{root.tag}>, not <robot>")
    return text, root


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


class CacheWarning(UserWarning):
    """A cache file or directory that is not used (not trusted): what it holds is rebuilt in memory."""


class UntrustedPath(ValueError):
    """A path tmkit does not load code or data from: ``path`` and ``reason``."""

    def __init__(self, path: str, reason: str):
        self.path = path
        self.reason = reason
        super().__init__(f"{path}: {reason}")


_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
_FILE_FLAGS = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOCTTY", 0)


def _open_component(name: str, dir_fd: int | None, shown: str) -> int:
    try:
        return os.open(name, _DIR_FLAGS, dir_fd=dir_fd)
    except OSError as e:
        if e.errno in (errno.ELOOP, errno.ENOTDIR) and dir_fd is not None:
            with contextlib.suppress(OSError):
                if stat.S_ISLNK(os.lstat(name, dir_fd=dir_fd).st_mode):
                    raise UntrustedPath(shown, "a symbolic link (none is followed on the way to a cache)") from None
        raise


def open_trusted_dir(path: str | os.PathLike[str]) -> int:
    """A descriptor of the directory ``path``, opened one component at a time from ``/``
    without following a symbolic link, each directory on the way owned by this user or root
    and writable by neither group nor others (a world-writable directory refuses, sticky or
    not), the last one this user's own.  :class:`UntrustedPath` otherwise; the ``OSError`` of
    a missing one.  The caller closes the descriptor."""
    p = os.path.abspath(os.fspath(path))
    uid = os.getuid()
    fd = os.open("/", _DIR_FLAGS)
    try:
        shown = "/"
        parts = [c for c in p.split("/") if c]
        for i in range(len(parts) + 1):
            st = os.fstat(fd)
            last = i == len(parts)
            if st.st_uid not in (uid, 0) or (last and st.st_uid != uid):
                raise UntrustedPath(shown, f"owned by another user (uid {st.st_uid})")
            if st.st_mode & 0o022:
                who = "others" if st.st_mode & 0o002 else "its group"
                raise UntrustedPath(shown, f"{who} may write to it (mode {stat.S_IMODE(st.st_mode):04o})")
            if last:
                return fd
            shown = os.path.join(shown, parts[i])
            nxt = _open_component(parts[i], fd, shown)
            os.close(fd)
            fd = nxt
    except BaseException:
        os.close(fd)
        raise
    raise AssertionError("unreachable")


def open_trusted(path: str | os.PathLike[str]) -> int:
    """A read-only descriptor of the file ``path`` that tmkit may load code or pickled data from:
    its directory passes :func:`open_trusted_dir`, the file itself is no symbolic link (opened
    with ``O_NOFOLLOW``) and its open descriptor (``fstat``: what is then read is what was
    checked) shows a regular file of this user's own that neither group nor others may write to.
    :class:`UntrustedPath` otherwise; the ``OSError`` of a missing one (``FileNotFoundError``)."""
    p = os.fspath(path)
    dfd = open_trusted_dir(os.path.dirname(os.path.abspath(p)))
    try:
        try:
            fd = os.open(os.path.basename(p), _FILE_FLAGS, dir_fd=dfd)
        except OSError as e:
            if e.errno == errno.ELOOP:
                raise UntrustedPath(p, "a symbolic link (none is followed on the way to a cache)") from None
            raise
    finally:
        os.close(dfd)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise UntrustedPath(p, "not a regular file")
        if st.st_uid != os.getuid():
            raise UntrustedPath(p, f"owned by another user (uid {st.st_uid})")
        if st.st_mode & 0o022:
            who = "others" if st.st_mode & 0o002 else "its group"
            raise UntrustedPath(p, f"{who} may write to it (mode {stat.S_IMODE(st.st_mode):04o})")
    except BaseException:
        os.close(fd)
        raise
    return fd


def warn_untrusted(e: UntrustedPath, what: str) -> None:
    """The one warning of a cache not used: ``what`` is rebuilt in memory."""
    warnings.warn(f"{e}: not used for {what}, which is rebuilt in memory", CacheWarning, stacklevel=3)


def read_cache(name: str, what: str, limit: int = MAX_CACHE_BYTES) -> bytes | None:
    """The bytes of the file ``name`` in :func:`cache_dir` when it is there and trusted
    (:func:`open_trusted`) and within ``limit``; None when there is no cache, no such file, or
    (with a :class:`CacheWarning` naming the file) one that is not trusted."""
    d = cache_dir()
    if d is None:
        return None
    path = os.path.join(d, name)
    try:
        fd = open_trusted(path)
    except FileNotFoundError:
        return None
    except UntrustedPath as e:
        warn_untrusted(e, what)
        return None
    except OSError:
        return None
    try:
        if os.fstat(fd).st_size > limit:
            return None
        chunks = []
        while chunk := os.read(fd, 1 << 20):
            chunks.append(chunk)
        return b"".join(chunks)
    finally:
        os.close(fd)


def write_cache(name: str, data: bytes) -> bool:
    """Write ``data`` as the file ``name`` of :func:`cache_dir` (mode 0600, all or nothing: a
    reader sees the old file or the new one); False when there is no cache or it fails."""
    d = cache_dir()
    if d is None:
        return False
    import tempfile  # only when a cache is written: not on every process's start

    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.", dir=d)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, os.path.join(d, name))
        except BaseException:
            with contextlib.suppress(OSError):
                os.remove(tmp)
            raise
    except OSError:
        return False
    return True


def cache_dir() -> str | None:
    """The directory of tmkit's caches that outlive a process: ``$TMKIT_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/tmkit``, else ``~/.cache/tmkit``; created on first use (mode 0700).
    None when ``TMKIT_CACHE_DIR`` is empty, when it cannot be created or written, and (with a
    :class:`CacheWarning`) when it fails :func:`open_trusted_dir`: a symbolic link on the way,
    a directory on the way that another user owns or others may write to (caches hold pickled
    or compiled code: what would be read from them is rebuilt in memory instead)."""
    d = os.environ.get("TMKIT_CACHE_DIR")
    if d is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        d = os.path.join(base, "tmkit")
    if not d:
        return None
    d = os.path.abspath(d)
    try:
        if not os.path.lexists(d):
            os.makedirs(d, mode=0o700, exist_ok=True)
        fd = open_trusted_dir(d)
    except UntrustedPath as e:
        warn_untrusted(e, "what tmkit caches")
        return None
    except OSError:
        return None
    os.close(fd)
    return d if os.access(d, os.W_OK) else None
