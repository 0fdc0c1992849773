"""What every ``tmkit`` client command shares: a node in the chosen namespace, waits
that are bounded, notice of a server that leaves the graph, and Ctrl-C.

* ``tmkit --namespace /r1 ...`` (or ``TMKIT_NAMESPACE``) puts the client node in
  that namespace; relative names (``tmkit/plan_task``) resolve under it.
* :func:`wait_future` spins until a future is done, raising :class:`ClientError`
  at the deadline or within about a second of the server leaving the graph.
* :func:`client_session` turns Ctrl-C into exit status 130 with one line and no
  traceback, and any :class:`ClientError` into exit status 2 with its message.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable, Iterator

import click

__all__ = ["ClientError", "client_session", "namespace", "wait_for_server", "wait_future"]

#: Seconds a client waits for its server in silence before it says what it waits for.
SAY_WAITING_AFTER = 1.0
#: Seconds a server may be missing from the graph before a waiting client gives up.
GONE_AFTER = 1.0


class ClientError(RuntimeError):
    """A client cannot go on (no server, server gone, deadline); the message says which."""


def namespace() -> str:
    ns = os.environ.get("TMKIT_NAMESPACE", "").strip()
    if ns and not ns.startswith("/"):
        ns = "/" + ns
    return ns.rstrip("/") if ns not in ("", "/") else ""


@contextlib.contextmanager
def client_session(name: str) -> Iterator:
    """An rclpy node ``name`` in :func:`namespace`; Ctrl-C exits 130, ClientError exits 2."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    node = None
    code = 0
    try:  # a Ctrl-C at any point from here on, even inside rclpy.init, ends in the finally below
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)  # Ctrl-C stays a KeyboardInterrupt here
        node = rclpy.create_node(name, namespace=namespace() or None)
        yield node
    except KeyboardInterrupt:
        click.echo("tmkit: interrupted", err=True)
        code = 130
    except ClientError as e:
        click.echo(f"error: {e}", err=True)
        code = 2
    finally:
        with contextlib.suppress(Exception, KeyboardInterrupt):
            if node is not None:
                from tmkit_ros.nodeutil import destroy_node

                destroy_node(node)  # with its action clients: it leaves the DDS graph at once
            rclpy.try_shutdown()
    if code:
        sys.stderr.flush()
        raise SystemExit(code)


def wait_for_server(node, ready: Callable[[], bool], what: str, wait: float) -> None:
    """Spin until ``ready()``; ClientError after ``wait`` s naming ``what``."""
    import rclpy

    start = time.monotonic()
    said = False
    while not ready():
        if time.monotonic() - start > wait:
            raise ClientError(f"no {what} (waited {wait:g} s)")
        rclpy.spin_once(node, timeout_sec=0.05)
        if not said and time.monotonic() - start > SAY_WAITING_AFTER and not ready():
            click.echo(f"tmkit: waiting up to {wait:g} s until a {what} ...", err=True)
            said = True


def wait_future(
    node, future, timeout: float, alive: Callable[[], bool], what: str, on_spin: Callable[[], None] | None = None
) -> object:
    """The result of ``future``; ClientError at ``timeout`` s or when ``alive()`` stays
    False for :data:`GONE_AFTER` s (the server left the graph)."""
    import rclpy

    deadline = time.monotonic() + timeout
    gone_since: float | None = None
    while not future.done():
        rclpy.spin_once(node, timeout_sec=0.05)
        if on_spin is not None:
            on_spin()
        now = time.monotonic()
        if alive():
            gone_since = None
        elif gone_since is None:
            gone_since = now
        elif now - gone_since > GONE_AFTER:
            raise ClientError(f"{what} left the ROS graph before answering (did it crash or stop?)")
        if now > deadline:
            raise ClientError(f"{what} did not answer within {timeout:g} s")
    return future.result()
