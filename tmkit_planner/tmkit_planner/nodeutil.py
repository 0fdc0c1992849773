"""What every tmkit node's ``main`` shares: spin until shutdown, then clean up once."""

from __future__ import annotations

from typing import Callable

import rclpy
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node


def spin_until_shutdown(node: Node, executor: Executor, on_exit: Callable[[], None] | None = None) -> None:
    """Spin ``node`` on ``executor`` until SIGINT/SIGTERM or shutdown, then run
    ``on_exit`` (e.g. a final summary), shut the executor down, destroy the node
    and shut rclpy down.  A second signal during the clean-up is ignored."""
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        try:
            if on_exit is not None:
                on_exit()
            executor.shutdown(timeout_sec=1.0)
            node.destroy_node()
            rclpy.try_shutdown()
        except KeyboardInterrupt:
            pass
