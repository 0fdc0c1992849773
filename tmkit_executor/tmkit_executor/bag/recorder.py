"""Recording from any thread: :class:`BagRecorder`, a queue in front of one writer thread."""

from __future__ import annotations

import os
import queue
import threading
import time
from contextlib import suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .definitions import MessageDefinitions
from .errors import BagError
from .writer import BagWriter, TopicSpec

__all__ = ["BagRecorder", "RecordingSummary"]


@dataclass
class RecordingSummary:
    """What a :class:`BagRecorder` wrote."""

    path: Path
    storage: str
    counts: dict[str, int]
    duration_s: float
    bytes: int
    max_queue: int

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def lines(self) -> list[str]:
        """One line per topic, for logs."""
        width = max((len(t) for t in self.counts), default=5)
        out = [f"{t:<{width}}  {n:>9d} msgs" for t, n in sorted(self.counts.items())]
        out.append(f"{'total':<{width}}  {self.total:>9d} msgs in {self.duration_s:.1f} s -> {self.path}")
        return out


_ADD = object()
_STOP = object()
_FLUSH = object()
_CUSTOM = object()


class BagRecorder:
    """A :class:`BagWriter` fed through a queue by any thread, written by one thread.

    :meth:`put` is the hot path of a subscription callback: it only appends the raw
    bytes and the receive time to a queue.  The writer thread drains the queue,
    writes, and every ``flush_period`` seconds makes the data crash-safe
    (:meth:`BagWriter.flush`).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        storage: str = "mcap",
        *,
        overwrite: bool = False,
        flush_period: float = 0.5,
        definitions: MessageDefinitions | None = None,
    ) -> None:
        if not flush_period > 0:
            raise BagError(f"flush_period must be positive, got {flush_period}")
        self.path = Path(path)
        self.storage = storage
        self.flush_period = float(flush_period)
        self._q: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._names: list[str] = []
        self._lock = threading.Lock()
        self._error: BaseException | None = None
        self._started = time.monotonic()
        self._max_queue = 0
        self._bag: BagWriter | None = None
        self._counts: dict[str, int] = {}
        self._stop_mode = "close"
        opened = threading.Event()

        def open_and_run() -> None:
            # the bag is opened by the thread that writes it (sqlite3 connections are per thread)
            try:
                self._bag = BagWriter(path, storage, overwrite=overwrite, definitions=definitions)
            except BaseException as e:
                self._error = e
                return
            finally:
                opened.set()
            self._run()

        self._thread = threading.Thread(target=open_and_run, name="tmkit-bag-writer", daemon=True)
        self._thread.start()
        opened.wait()
        if self._error is not None:
            self._thread.join()
            raise self._error
        #: the hot-path enqueue function: ``put((topic_id, timestamp_ns, data))``
        self.put_item = self._q.put

    def add_topic(self, spec: TopicSpec) -> int:
        """Register a topic (written before any of its messages); returns its id."""
        with self._lock:
            tid = len(self._names)
            self._names.append(spec.name)
            self._q.put((_ADD, tid, spec))
        return tid

    def set_custom(self, key: str, value: str) -> None:
        """A ``custom_data`` entry of the bag (thread-safe; the last value set for a key wins)."""
        self._q.put((_CUSTOM, key, value))

    @property
    def topics(self) -> list[str]:
        return list(self._names)

    def put(self, topic_id: int, timestamp_ns: int, data: bytes) -> None:
        """Queue one message (thread-safe, never blocks)."""
        self._q.put((topic_id, timestamp_ns, data))

    def _run(self) -> None:
        q = self._q
        bag = self._bag
        assert bag is not None
        next_flush = time.monotonic() + self.flush_period
        next_meta = time.monotonic() + 5.0
        try:
            while True:
                timeout = max(0.0, next_flush - time.monotonic())
                try:
                    item = q.get(timeout=timeout)
                except queue.Empty:
                    item = None
                if item is not None:
                    tid = item[0]
                    if tid is _STOP:
                        self._stop_mode = item[1]
                        break
                    if tid is _ADD:
                        bag.add_topic(item[2])
                    elif tid is _CUSTOM:
                        bag.set_custom(item[1], item[2])
                    elif tid is _FLUSH:
                        bag.flush(metadata=True)
                        item[1].set()
                    else:
                        bag.write(tid, item[1], item[2])
                    backlog = q.qsize()
                    if backlog > self._max_queue:
                        self._max_queue = backlog
                now = time.monotonic()
                if now >= next_flush:
                    meta = now >= next_meta
                    bag.flush(metadata=meta)
                    if meta:
                        next_meta = now + 5.0
                    next_flush = now + self.flush_period
            if self._stop_mode == "close":
                self._counts = bag.close()
            else:
                bag.flush()
                bag.abort()
        except BaseException as e:
            self._error = e
            with suppress(Exception):
                bag.abort()

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic (lags the queue)."""
        return self._bag.counts if self._bag is not None else {}

    @property
    def backlog(self) -> int:
        """Messages queued but not yet written."""
        return self._q.qsize()

    def flush(self, timeout: float = 10.0) -> bool:
        """Write what is queued so far and make it crash-safe now; False on timeout."""
        done = threading.Event()
        self._q.put((_FLUSH, done))
        return done.wait(timeout) if self._thread.is_alive() else False

    def _stop(self, mode: str) -> None:
        if self._thread.is_alive():
            self._q.put((_STOP, mode))
            self._thread.join()

    def close(self) -> RecordingSummary:
        """Write everything queued, finish the bag and return what was recorded."""
        self._stop("close")
        if self._error is not None:
            raise BagError(f"writing {self.path} failed: {self._error}") from self._error
        counts = dict(self._counts)
        for name in self._names:
            counts.setdefault(name, 0)
        size = sum(f.stat().st_size for f in self.path.iterdir() if f.is_file())
        return RecordingSummary(
            self.path, self.storage, counts, time.monotonic() - self._started, size, self._max_queue
        )

    def abort(self) -> None:
        """Stop after a last flush without finishing the bag: what a hard kill leaves."""
        self._stop("abort")
