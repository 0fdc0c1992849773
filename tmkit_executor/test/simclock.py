"""A simulated monotonic clock for the stream: only ``sleep`` advances it, so a plan streams at
once with the stamps real time would give (:func:`~tmkit_executor.stream.run_stream` and
:class:`~tmkit_executor.execution.Executor` take its ``now_ns`` and ``sleep``)."""

from __future__ import annotations

import threading


class SimClock:
    """Monotonic nanoseconds that only :meth:`sleep` advances.

    ``hold_from`` > 0: that sleep (counted from 1) and the later ones wait for :meth:`release`,
    so a test can hold the stream between two states as long as it needs.
    """

    def __init__(self, hold_from: int = 0) -> None:
        self.t = 5_000_000_000
        self.sleeps = 0
        self.hold_from = hold_from
        self._go = threading.Event()

    def now_ns(self) -> int:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.sleeps += 1
        if self.hold_from and self.sleeps >= self.hold_from:
            assert self._go.wait(60), "the stream stayed held"
        self.t += max(int(round(seconds * 1e9)), 0)

    def release(self) -> None:
        self._go.set()
