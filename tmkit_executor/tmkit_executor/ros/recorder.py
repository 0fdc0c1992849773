"""Recording from inside another program: :class:`Recorder` runs a
:class:`~tmkit_executor.ros.recorder_node.RecorderNode` in a ROS context, executor and
thread of its own (``tmkit replay --record`` and the demo), so the caller needs no ROS setup."""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from tmkit_executor.bag import RecordingSummary

from .recorder_node import DEFAULT_TOPICS, RecorderConfig, RecorderNode
from .recording import spin

__all__ = ["Recorder"]


class Recorder:
    """Record topics from inside another program (``tmkit replay --record``, the demo).

    It runs its own ROS context, node and executor in a background thread, so the
    caller needs no ROS setup and may use rclpy itself::

        with Recorder("run1", topics=["/joint_states", "/tmkit/*"]) as rec:
            rec.wait_for_topics(["/joint_states"], timeout=5)
            ...  # execute
        print(rec.summary.counts)
    """

    def __init__(
        self,
        output: str | Path,
        topics: Sequence[str] = DEFAULT_TOPICS,
        storage: str = "mcap",
        *,
        overwrite: bool = False,
        discovery_period: float = 0.1,
        flush_period: float = 0.5,
        queue_depth: int = 1000,
        domain_id: int | None = None,
    ) -> None:
        self.config = RecorderConfig(
            str(output),
            tuple(topics) or DEFAULT_TOPICS,
            storage,
            discovery_period,
            flush_period,
            overwrite,
            queue_depth,
        )
        self.domain_id = domain_id
        self.summary: RecordingSummary | None = None
        self._context: Context | None = None
        self._node: RecorderNode | None = None
        self._executor: SingleThreadedExecutor | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    def start(self) -> Recorder:
        """Open the bag and start recording; raises :class:`BagError` (e.g. output exists)."""
        if self._thread is not None:
            raise RuntimeError("recorder already started")
        ctx = Context()
        rclpy.init(context=ctx, domain_id=self.domain_id, signal_handler_options=SignalHandlerOptions.NO)
        try:
            self._node = RecorderNode(context=ctx, parameter_overrides=self.config.overrides())
        except BaseException:
            ctx.try_shutdown()
            raise
        self._context = ctx
        self._executor = SingleThreadedExecutor(context=ctx)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(
            target=spin, args=(self._executor, self._node, self._stop), name="tmkit-recorder", daemon=True
        )
        self._thread.start()
        return self

    @property
    def path(self) -> Path:
        return Path(self.config.output)

    @property
    def subscribed_topics(self) -> list[str]:
        return self._node.subscribed_topics if self._node else []

    def wait_for_topics(self, topics: Sequence[str], timeout: float = 10.0) -> bool:
        """Wait until all ``topics`` are subscribed; False on timeout."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if set(topics) <= set(self.subscribed_topics):
                return True
            time.sleep(0.02)
        return False

    def counts(self) -> dict[str, int]:
        """Messages received so far, per topic."""
        node = self._node
        if node is None:
            return dict(self.summary.counts) if self.summary else {}
        return dict(zip(node.subscribed_topics, node.received, strict=True))

    def stop(self) -> RecordingSummary:
        """Stop recording and finish the bag; returns what was written."""
        if self.summary is not None:
            return self.summary
        if self._thread is None or self._node is None:
            raise RuntimeError("recorder not started")
        self._stop.set()
        self._thread.join()
        try:
            self.summary = self._node.finish()
        finally:
            assert self._executor is not None and self._context is not None
            self._executor.shutdown(timeout_sec=0.2)
            self._node.destroy_node()
            self._context.try_shutdown()
            self._node = None
        return self.summary

    def __enter__(self) -> Recorder:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()
