"""An action client whose requests cannot lose their answers to the spinning thread.

rclpy 7.1's (Jazzy's) ``ActionClient.send_goal_async`` sends the goal request and only
then registers the future that the response completes; likewise the cancel and result
requests.  When the node spins on another thread (every tmkit client does: a command's
main thread waits while an executor spins, the executor node streams from a thread of its
own), a fast server's response can be taken and handled in between: rclpy logs "Ignoring
unexpected goal response. There may be more than one action server" and the future never
completes (ros2/rclpy#1123; seen here as a test waiting for a goal response that the
executor had sent within milliseconds).

:class:`ActionClient` is rclpy's with one lock: sending a request and registering its
future are one step, and handling responses waits for a step in progress to finish.  The
lock is never held while callbacks run, so a feedback callback may send requests too.
"""

from __future__ import annotations

import threading
from typing import Any

from rclpy.action import ActionClient as _RclpyActionClient

__all__ = ["ActionClient"]


class ActionClient(_RclpyActionClient):
    """rclpy's ``ActionClient``, safe to send from a thread other than the spinning one."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._register_lock = threading.RLock()

    def send_goal_async(self, *args: Any, **kwargs: Any):
        with self._register_lock:
            return super().send_goal_async(*args, **kwargs)

    def _cancel_goal_async(self, goal_handle):
        with self._register_lock:
            return super()._cancel_goal_async(goal_handle)

    def _get_result_async(self, goal_handle):
        with self._register_lock:
            return super()._get_result_async(goal_handle)

    async def execute(self, taken_data):
        # a response can only follow its request, which is sent under the lock: once the lock
        # is free, the request's future is registered
        with self._register_lock:
            pass
        return await super().execute(taken_data)
