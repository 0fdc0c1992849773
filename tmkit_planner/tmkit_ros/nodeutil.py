"""What every tmkit node shares besides its parameters (:mod:`.params`): spinning until shutdown.

* :func:`spin_until_shutdown` spins until the first SIGINT/SIGTERM, runs the
  node's clean-up once and makes sure the process ends within about 2 s even
  when a callback (a planning call, a stream) is still busy.
* :func:`node_main` runs a node's ``main`` so that SIGINT/SIGTERM before it spins
  (importing, loading its scene, creating its node) ends it at once, with status 0;
  :func:`guard_startup` installs that from the process's first line (``tmkit node`` calls
  it before it imports the node).
* :func:`start_parameter` reads the ``start`` parameter of the executor and the
  monitor (a one-waypoint plan file) as the scene's configuration vector.

It imports rclpy and the scene code only where they are used, so that the start-up
guard costs nothing before the node's own imports.
"""

from __future__ import annotations

import atexit
import contextlib
import faulthandler
import os
import signal
import sys
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, NoReturn

if TYPE_CHECKING:
    from rclpy.executors import Executor
    from rclpy.node import Node

    from tmkit_planner.scene import SceneModel

__all__ = [
    "EXIT_DEADLINE",
    "PublisherSources",
    "destroy_node",
    "guard_startup",
    "init_rclpy",
    "node_main",
    "publisher_names",
    "spin_until_shutdown",
    "start_parameter",
]

#: Seconds from the shutdown signal to the end of the process at the latest.
EXIT_DEADLINE = 1.8
#: Seconds after :data:`EXIT_DEADLINE` at which a watchdog that needs no Python thread ends the
#: process when the clean-up is stuck with the interpreter's lock held (or in the interpreter's
#: own finalization, where a Python timer thread is no longer run); it prints every thread's
#: stack on stderr first, and exits with status 1.
WATCHDOG_MARGIN = 0.15


_armed = threading.Event()


def _hard_exit_after(seconds: float, code: int) -> None:
    # once per process: the first stop request's deadline holds
    if _armed.is_set():
        return
    _armed.set()
    # faulthandler's watchdog is a C thread: it runs even when no Python thread can (a native
    # call stuck with the GIL held, or the interpreter finalizing, which ends daemon threads)
    with contextlib.suppress(AttributeError, ValueError, RuntimeError, OSError):  # no stderr: the timer alone
        faulthandler.dump_traceback_later(seconds + WATCHDOG_MARGIN, exit=True, file=sys.__stderr__)

    def run() -> None:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)

    t = threading.Timer(seconds, run)
    t.daemon = True
    t.start()


#: set by a stop signal that came while the node was starting (:func:`guard_startup`)
_STARTUP_STOP = threading.Event()
#: set once :func:`init_rclpy` made the process's DDS participant
_initialised = threading.Event()
_startup_name = ["tmkit"]


def _stop_starting(signum, frame) -> None:
    if _STARTUP_STOP.is_set():
        return
    _STARTUP_STOP.set()
    print(f"{_startup_name[0]}: stopped during start-up ({signal.Signals(signum).name})", file=sys.stderr, flush=True)
    # The node is not serving yet: nothing runs that a clean stop would finish.  Its DDS
    # participant, if it has one, leaves the graph (rclpy shut down), then the process ends,
    # without going back into the start-up (under load, making a node can take seconds);
    # a shutdown that hangs (a lock the interrupted start-up holds) is cut at the deadline.
    _hard_exit_after(EXIT_DEADLINE, 0)
    if _initialised.is_set():
        # threads the start-up began (a sim's physics, a pool) fail once the context is gone;
        # the process ends in a moment, so what they would print is noise: stderr goes quiet
        with contextlib.suppress(OSError, ValueError):
            sys.stderr.flush()
            os.dup2(os.open(os.devnull, os.O_WRONLY), 2)
        with contextlib.suppress(Exception):
            import rclpy

            rclpy.try_shutdown()
    _end_process(0)


def init_rclpy(args: list[str] | None) -> None:
    """``rclpy.init`` for a node's process: without rclpy's own signal handlers (they would
    shut the context down under the node being made, which then fails with "context is
    invalid"; :func:`guard_startup` and :func:`spin_until_shutdown` handle the signals)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    _initialised.set()


def guard_startup(name: str) -> None:
    """From now until node ``name`` spins, SIGINT and SIGTERM end its process at once (its DDS
    participant, if made, leaves the graph first), and at the latest :data:`EXIT_DEADLINE` s
    after the signal; status 0.  Only in the main thread (elsewhere it does nothing)."""
    _startup_name[0] = name
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, _stop_starting)


def node_main(name: str, main: Callable[[], int]) -> int:
    """Run ``main`` (a node's start-up, then :func:`spin_until_shutdown`) under
    :func:`guard_startup`; ``main`` initialises rclpy with :func:`init_rclpy`.  In the main
    thread the process then ends with ``main``'s status (:func:`_end_process`), as it does after
    :func:`spin_until_shutdown`: a node with its own loop (the recorder) ends the same way."""
    guard_startup(name)
    code = main()
    if threading.current_thread() is threading.main_thread():
        _end_process(code)
    return code


def _end_process(code: int) -> NoReturn:
    """End the process with ``code`` after the exit handlers, without the interpreter's
    finalization: that destroys what is left of rclpy and DDS (the context, its participant)
    in no particular order and was seen to hang there, where no Python thread runs any more
    (the deadline's timer included).  What the interpreter would run at exit runs first
    (multiprocessing's clean-up, for one)."""
    try:
        atexit._run_exitfuncs()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def destroy_node(node: Node) -> None:
    """Destroy ``node`` with its waitables, so that the node leaves the DDS graph at once.

    ``Node.destroy_node`` leaves the node's waitables (action servers and clients, event
    handlers) alive, and an action server keeps the node's handle in use: the node is
    never finalized, the process ends without the DDS participant saying it leaves, and
    every other participant keeps it (its action server "ready") until its liveliness
    lease (20 s) runs out.
    """
    for waitable in list(node.waitables):
        destroy = getattr(waitable, "destroy", None)
        if destroy is not None:
            destroy()
    node.destroy_node()


def spin_until_shutdown(
    node: Node, executor: Executor, on_exit: Callable[[], None] | None = None, stop: Callable[[], None] | None = None
) -> None:
    """Spin ``node`` on ``executor`` until SIGINT/SIGTERM or shutdown, then clean up once.

    The executor spins on a thread of its own while the main thread waits for the
    signal with Python's own handlers (they replace rclpy's): a main thread blocked
    inside a DDS wait could miss a signal, so the node would keep spinning.
    ``stop`` (optional) is called first and should ask running work to end (cancel a
    stream or a planning call); ``on_exit`` then runs (e.g. a final summary), the
    executor shuts down, the node is destroyed with its waitables (:func:`destroy_node`:
    it leaves the DDS graph at once) and rclpy shut down.  Clean-up that
    is still busy after :data:`EXIT_DEADLINE` seconds (a callback that does not
    return) ends the process anyway, so the first signal always stops the node.
    A second signal during the clean-up is ignored.  Called from the main thread, it
    ends the process itself once the clean-up is done (status 0; the interpreter's
    finalization is skipped, see the end of the function) and does not return.
    """
    from rclpy.executors import ExternalShutdownException

    stop_requested = threading.Event()

    def on_signal(signum, frame) -> None:
        stop_requested.set()

    in_main = threading.current_thread() is threading.main_thread()
    if in_main:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, on_signal)
    executor.add_node(node)
    name = node.get_name()  # for the messages below: a node being destroyed no longer says its name

    def spin() -> None:
        try:
            executor.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except Exception as e:  # a failing callback ends the node, with its reason
            if not stop_requested.is_set():  # once stopping, the executor's entities go away under it
                print(f"{name}: {type(e).__name__}: {e}", file=sys.stderr, flush=True)
        finally:
            stop_requested.set()

    spinner = threading.Thread(target=spin, name="tmkit-spin", daemon=True)
    spinner.start()
    try:
        while not stop_requested.wait(0.2):
            pass
    except KeyboardInterrupt:
        pass
    if in_main:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
    _hard_exit_after(EXIT_DEADLINE, 0)
    try:
        if stop is not None:
            stop()
        if on_exit is not None:
            on_exit()
        executor.shutdown(timeout_sec=0.5)
        spinner.join(timeout=0.5)  # out of its last spin before the node's entities are destroyed
        destroy_node(node)
        import rclpy

        rclpy.try_shutdown()
    except KeyboardInterrupt:
        pass
    except Exception as e:  # the context may already be gone; never a traceback on the way out
        print(f"{name}: during shutdown: {type(e).__name__}: {e}", file=sys.stderr, flush=True)
    spinner.join(timeout=0.5)
    if not in_main:
        return
    _end_process(0)  # here, not in the interpreter's finalization


class PublisherSources:
    """Tells when messages on one topic come from more than one publisher at a time.

    Every message comes with its publisher (its GID, :mod:`.sourced`).  Two publishers
    heard within ``window`` seconds of each other interleave: their states are not one
    robot's motion.  The conflict starts with the first message of the second one (before
    it is judged) and lasts until only one has been heard for ``window`` seconds.  A
    publisher that replaces another (a restarted node: seconds pass while it starts) is
    no conflict.
    """

    def __init__(self, window: float = 1.0):
        self.window = window
        self.heard: dict[str, float] = {}  # publisher -> when it was last heard
        self._last: str | None = None  # the publisher of the message before

    def see(self, source: str, now: float, alive: Callable[[str], bool] | None = None) -> bool:
        """Note a message of ``source`` at ``now``; True while another was heard within the window.

        ``alive(publisher)``: whether the graph still has that publisher. A new publisher whose
        predecessor was not heard within the window but is still alive (stalled, on a loaded
        machine) does not replace it: that is a conflict too. Asked only when a publisher appears."""
        new = source not in self.heard
        prev, self._last = self._last, source
        self.heard[source] = now
        for k in [k for k, t in self.heard.items() if now - t >= self.window]:
            del self.heard[k]
        if new and prev is not None and prev != source and prev not in self.heard and alive is not None and alive(prev):
            self.heard[prev] = now
        return len(self.heard) > 1


def publisher_names(node: Node, topic: str) -> list[str]:
    """``/ns/node`` of every publisher on ``topic`` (as the graph knows them now)."""
    out = []
    for info in node.get_publishers_info_by_topic(node.resolve_topic_name(topic)):
        ns = info.node_namespace.rstrip("/")
        out.append(f"{ns}/{info.node_name}")
    return sorted(out)


def start_parameter(scene: SceneModel, path: str):
    """The configuration of the ``start`` parameter: the scene's start when ``path`` is empty,
    else the one waypoint of that plan file (the scene's start for joints it does not name).
    Raises :class:`ConfigurationError` naming the parameter and the file."""
    from tmkit_planner import planfile
    from tmkit_planner.scene import ConfigurationError

    if not path:
        return scene.start_q.copy()
    try:
        return scene.q_from_dict(planfile.parse_file(path).configuration())
    except (OSError, ValueError) as e:
        raise ConfigurationError(f"parameter start: {path}: {e}") from None
