"""Planning in worker processes (ROS-free): concurrent requests in parallel, each one contained.

A planning call holds a CPU core for its whole duration (Python, Pinocchio,
OMPL, Z3 or Fast Downward), so threads do not help.  :class:`PlanningPool`
keeps ``workers`` processes, each with its own
:class:`~tmkit_planner.service.PlanningService` built from the same settings
(scene cache, domain, semantics, options); requests are handed to the next
free worker, first come first served, and their answers come back as
:class:`~tmkit_planner.service.PlanAnswer` (without the scene model, which
stays in the worker).  Each request carries its own seed, and OMPL's
process-wide seed is per worker process, so an answer does not depend on
which worker planned it nor on what else runs.

**Containment.**  Each worker has its own pipe; nothing is shared between
workers, so one request can only ever cost itself:

* an exception in a worker, from any request, is an answer with
  ``success=False`` for that request (status ``error``, its type and message);
* a worker that dies while planning (killed, a segfault in a native library,
  ``os._exit``) costs only its own request, which is answered (status
  ``error``, naming the signal or exit code); a new worker takes its place,
  and the other requests in flight go on in their own workers;
* the pool itself never restarts.

**Deadlines.**  A request's ``timeout`` (or the pool's default, the service
setting ``timeout``) counts from the moment it is submitted and covers
everything: waiting for a free worker, reading its files, loading its scene
and planning.  A request that is still queued at its deadline is answered
``timeout`` without running; a running one is told to stop (its worker gets
the time it has left as its planning timeout, and is canceled at the
deadline), answered ``timeout`` at its deadline at the latest, and its worker
is killed and replaced when it has not stopped :data:`KILL_GRACE` seconds
later.

Progress events and cancellation cross the process boundary: ``progress`` is
called in the submitting thread for each event the worker reports, and
``cancel`` is polled there; when it turns true the worker's planning call is
told to stop (it answers ``canceled``).

Workers start with the ``spawn`` method (a fresh interpreter: no inherited
threads or DDS state), with single-threaded BLAS/OpenMP (the pool is the
parallelism), and load the default scene once, in the background.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing as mp
import os
import queue
import signal
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from multiprocessing.connection import wait as _wait
from typing import Any

from .requests import PlanAnswer, TaskRequest

__all__ = ["KILL_GRACE", "Job", "PlanningPool", "default_workers"]

#: Thread-count variables set to 1 in the workers.
_SINGLE_THREADED = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: Seconds a worker may take to stop after its request's deadline before it is killed and replaced.
KILL_GRACE = 2.0
#: Seconds :meth:`PlanningPool.close` waits for its idle workers (together) before it terminates them.
CLOSE_GRACE = 0.5
#: Longest sleep of the dispatcher between looks at deadlines and cancel requests (s).
_TICK = 0.05


def default_workers() -> int:
    """The number of CPU cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _die_with_parent() -> None:
    """Linux: get SIGTERM when the parent process dies (no orphaned workers)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass


# ---------------------------------------------------------------------- worker side
_service: Any = None


def _plan(req: TaskRequest, progress: Callable | None = None, cancel: Callable | None = None) -> PlanAnswer:
    ans = _service.plan(req, progress=progress, cancel=cancel)
    ans.scene = None  # stays here: the caller needs the plan, not the model
    return ans


def _error_answer(message: str, status: str = "error", elapsed: float = 0.0) -> PlanAnswer:
    return PlanAnswer(False, status, message, planning_time=elapsed)


def _worker_main(conn: Any, cancel_flag: Any, kwargs: dict[str, Any]) -> None:
    """A worker: build the service, warm the default scene, then serve jobs from ``conn`` one at a time."""
    global _service
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when a worker stops
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the parent's death ends it (no handler of the node's)
    os.environ.update({k: "1" for k in _SINGLE_THREADED})  # before numpy and friends are imported
    from . import PlanningService

    _service = PlanningService(**kwargs)
    with contextlib.suppress(Exception):  # a bad default scene is reported per request, not here
        _service.scene("")
    conn.send(("ready", os.getpid()))
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        job_id, fn, args, is_plan = msg
        t0 = time.perf_counter()
        try:
            if is_plan:

                def progress(kind: str, info: dict, _id: int = job_id) -> None:
                    conn.send(("progress", _id, kind, dict(info)))

                out = fn(*args, progress=progress, cancel=cancel_flag.is_set)
            else:
                out = fn(*args)
            reply = ("answer", job_id, out)
        except BaseException as e:  # any failure is this request's answer, not the end of the worker
            reply = ("failed", job_id, f"{type(e).__name__}: {e}", time.perf_counter() - t0)
        try:
            conn.send(reply)
        except Exception as e:  # an answer that does not pickle
            conn.send(("failed", job_id, f"the answer cannot be sent back: {type(e).__name__}: {e}", 0.0))


# ---------------------------------------------------------------------- parent side
class Job:
    """One submitted request: ``future`` (its answer), ``started`` (set when a worker takes it; ``pid``: which)."""

    def __init__(self, job_id: int, fn: Callable, args: tuple, is_plan: bool, deadline: float | None):
        self.id = job_id
        self.fn = fn
        self.args = args
        self.is_plan = is_plan
        self.deadline = deadline  # time.monotonic() value, or None
        self.future: Future = Future()
        self.events: queue.SimpleQueue = queue.SimpleQueue()  # progress events for the submitting thread
        self.started = threading.Event()
        self.pid: int | None = None
        self.cancel_requested = False
        self.t_submit = time.monotonic()
        self._done_lock = threading.Lock()

    def _finish(self, value: Any) -> bool:
        with self._done_lock:
            if self.future.done():
                return False
            self.future.set_result(value)
        self.events.put(None)  # wake the submitting thread
        return True


class _Worker:
    def __init__(self, proc: Any, conn: Any, cancel_flag: Any):
        self.proc = proc
        self.conn = conn
        self.cancel_flag = cancel_flag
        self.pid: int | None = proc.pid
        self.ready = False
        self.job: Job | None = None
        self.kill_at: float | None = None  # abandoned job: kill when it has not stopped by then


def _death_reason(code: int | None) -> str:
    if code is None:
        return "it stopped answering"
    if code < 0:
        try:
            return f"it was killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"it was killed by signal {-code}"
    return f"it exited with code {code}"


class PlanningPool:
    """``workers`` planning processes sharing nothing but their settings.

    ``service_kwargs``: the :class:`PlanningService` arguments every worker
    uses (``timeout`` is also the default deadline of a request that gives none).
    :meth:`plan` blocks the calling thread until its answer is back (call it
    from several threads to plan concurrently); :meth:`submit` returns a
    future; :meth:`start` a :class:`Job`.  :meth:`close` stops the workers.
    """

    def __init__(self, workers: int, **service_kwargs: Any):
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        from .. import defaults

        self.workers = int(workers)
        self.default_timeout = float(service_kwargs.get("timeout", defaults.TIMEOUT))
        self._kwargs = service_kwargs
        self._ctx = mp.get_context("spawn")
        self._lock = threading.Lock()
        self._queue: deque[Job] = deque()
        self._ids = itertools.count(1)
        self._closed = False
        self._ready_cv = threading.Condition(self._lock)
        self._wake_r, self._wake_w = self._ctx.Pipe(duplex=False)
        self._workers: list[_Worker] = []
        #: workers that died or were killed and replaced (for diagnostics)
        self.replaced = 0
        self._start_failures = 0
        # the dispatcher thread starts (and replaces) every worker: a worker's parent-death
        # signal follows the thread that started it, and this one lives as long as the pool
        self._thread = threading.Thread(target=self._dispatch, name="tmkit-pool", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ public
    def wait_ready(self, timeout: float | None = None) -> list[int]:
        """Wait until every worker has started and loaded the default scene; their process ids."""
        end = None if timeout is None else time.monotonic() + timeout
        with self._ready_cv:
            while len(self._workers) < self.workers or not all(w.ready for w in self._workers):
                left = None if end is None else end - time.monotonic()
                if left is not None and left <= 0:
                    raise TimeoutError(f"the planning workers did not start within {timeout:g} s")
                self._ready_cv.wait(timeout=left if left is None else min(left, 1.0))
            return [w.pid for w in self._workers]  # type: ignore[misc]

    def pids(self) -> list[int]:
        """Process ids of the current workers."""
        with self._lock:
            return [w.pid for w in self._workers if w.pid is not None]

    def start(self, req: TaskRequest) -> Job:
        """Queue ``req`` for the next free worker; its :class:`Job`."""
        timeout = req.timeout if req.timeout and req.timeout > 0 else self.default_timeout
        return self._submit(_plan, (req,), True, time.monotonic() + timeout)

    def submit(self, req: TaskRequest) -> Future:
        """Plan ``req`` in a worker; a future of its :class:`PlanAnswer`."""
        return self.start(req).future

    def start_call(self, fn: Callable, *args: Any, timeout: float | None = None) -> Job:
        """Queue the module-level function ``fn(*args)`` for a worker (a request that is not a
        plan, e.g. a maintenance task); its :class:`Job`, whose future holds the result, or an
        object with a ``message`` when it raised, timed out or its worker died."""
        return self._submit(fn, args, False, None if timeout is None else time.monotonic() + timeout)

    def wait_replaced(self, count: int, timeout: float | None = None) -> bool:
        """Wait until ``count`` workers in all have been replaced (:attr:`replaced`); False on timeout."""
        with self._ready_cv:
            return self._ready_cv.wait_for(lambda: self.replaced >= count, timeout=timeout)

    def call(self, fn: Callable, *args: Any, timeout: float | None = None) -> Any:
        """Run the module-level function ``fn(*args)`` in a worker; its result (an exception becomes RuntimeError)."""
        job = self._submit(fn, args, False, None if timeout is None else time.monotonic() + timeout)
        out = job.future.result()
        if isinstance(out, _Failure):
            raise RuntimeError(out.message)
        return out

    def plan(
        self,
        req: TaskRequest,
        progress: Callable[[str, dict], None] | None = None,
        cancel: Callable[[], bool] | None = None,
        poll: float = _TICK,
    ) -> PlanAnswer:
        """Plan ``req`` in a worker and wait for the answer (see the module
        docstring for ``progress``, ``cancel`` and the deadline)."""
        job = self.start(req)
        while True:
            try:
                ev = job.events.get(timeout=poll)
            except queue.Empty:
                ev = None
            if ev is not None and progress is not None:
                with contextlib.suppress(Exception):  # a caller's progress callback failing does not end planning
                    progress(*ev)
            if job.future.done():
                while progress is not None:  # events that came before the answer
                    try:
                        ev = job.events.get_nowait()
                    except queue.Empty:
                        break
                    if ev is not None:
                        with contextlib.suppress(Exception):
                            progress(*ev)
                return job.future.result()
            if cancel is not None and not job.cancel_requested:
                try:
                    stop = bool(cancel())
                except Exception:
                    stop = False
                if stop:
                    job.cancel_requested = True
                    self._poke()

    def close(self) -> None:
        """Stop the workers (planning calls in progress are abandoned and answered ``canceled``)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            workers = list(self._workers)
            queued = list(self._queue)
            self._queue.clear()
        self._poke()
        self._thread.join(timeout=5)
        for w in workers:
            if w.job is not None or not w.ready or w.kill_at is not None:
                # busy (planning, starting, or a job it was told to drop): it reads no message
                # until that ends, so it is stopped now rather than waited for
                if w.job is not None:
                    w.job._finish(_error_answer("the planner is shutting down", "canceled"))
                with contextlib.suppress(Exception):
                    w.proc.terminate()
                continue
            with contextlib.suppress(Exception):
                w.conn.send(None)
        for job in queued:
            job._finish(_error_answer("the planner is shutting down", "canceled"))
        end = time.monotonic() + CLOSE_GRACE  # idle workers end on their message, all in one grace
        for w in workers:
            w.proc.join(timeout=max(0.0, end - time.monotonic()))
            if w.proc.is_alive():
                w.proc.terminate()
        for w in workers:
            w.proc.join(timeout=5)
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join(timeout=5)
            with contextlib.suppress(Exception):
                w.conn.close()
            # its cancel flag's semaphores are followed by multiprocessing's resource tracker:
            # dropping the last reference unlinks them now; left to interpreter exit, which a
            # node's hard exit (os._exit) skips, the tracker warns of leaked semaphores
            w.cancel_flag = None
        with contextlib.suppress(Exception):
            self._wake_r.close()
            self._wake_w.close()

    def __enter__(self) -> PlanningPool:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ------------------------------------------------------------------ internals
    def _spawn(self) -> _Worker:
        parent, child = self._ctx.Pipe(duplex=True)
        flag = self._ctx.Event()
        proc = self._ctx.Process(target=_worker_main, args=(child, flag, self._kwargs), daemon=True)
        proc.start()
        child.close()
        return _Worker(proc, parent, flag)

    def _submit(self, fn: Callable, args: tuple, is_plan: bool, deadline: float | None) -> Job:
        job = Job(next(self._ids), fn, args, is_plan, deadline)
        with self._lock:
            if self._closed:
                job._finish(
                    _error_answer("the planner is shutting down", "canceled") if is_plan else _Failure("closed")
                )
                return job
            self._queue.append(job)
        self._poke()
        return job

    def _poke(self) -> None:
        with contextlib.suppress(Exception):
            self._wake_w.send_bytes(b"!")

    def _answer_for(self, job: Job, status: str, message: str) -> Any:
        if not job.is_plan:
            return _Failure(message)
        return _error_answer(message, status, time.monotonic() - job.t_submit)

    def _dispatch(self) -> None:
        with self._ready_cv:
            self._workers = [self._spawn() for _ in range(self.workers)]
            self._ready_cv.notify_all()
        while True:
            with self._lock:
                if self._closed:
                    return
                self._assign()
                workers = list(self._workers)
            waitables: list[Any] = [self._wake_r]
            for w in workers:
                waitables.append(w.conn)
                waitables.append(w.proc.sentinel)
            try:
                ready = _wait(waitables, timeout=self._next_timeout(workers))
            except OSError:
                ready = []
            for obj in ready:
                if obj is self._wake_r:
                    with contextlib.suppress(Exception):
                        while self._wake_r.poll():
                            self._wake_r.recv_bytes()
            for w in workers:
                open_ = self._drain(w) if w.conn in ready else True
                if not open_ or w.proc.sentinel in ready or not w.proc.is_alive():
                    if open_:
                        self._drain(w)  # what it sent before it ended
                    w.proc.join(timeout=2.0)  # its pipes close a moment before its exit status is there
                    self._replace(w, _death_reason(w.proc.exitcode))
            self._deadlines()

    def _next_timeout(self, workers: list[_Worker]) -> float:
        now = time.monotonic()
        t = _TICK
        with self._lock:
            for job in self._queue:
                if job.deadline is not None:
                    t = min(t, job.deadline - now)
        for w in workers:
            if w.job is not None and w.job.deadline is not None:
                t = min(t, w.job.deadline - now)
        return max(0.0, t)

    def _assign(self) -> None:
        """Hand queued jobs to idle workers (called with the lock held)."""
        for w in self._workers:
            if not self._queue:
                return
            if not w.ready or w.job is not None or w.kill_at is not None:
                continue
            job = None
            while self._queue:
                cand = self._queue.popleft()
                if not cand.future.done():
                    job = cand
                    break
            if job is None:
                return
            args = job.args
            if job.is_plan and job.deadline is not None:
                import dataclasses

                req = args[0]
                left = job.deadline - time.monotonic()
                if left <= 0:
                    job._finish(self._answer_for(job, "timeout", _queued_timeout(job)))
                    continue
                args = (dataclasses.replace(req, timeout=left),)
            w.cancel_flag.clear()
            try:
                w.conn.send((job.id, job.fn, args, job.is_plan))
            except Exception as e:
                job._finish(self._answer_for(job, "error", f"the request cannot be sent to a worker: {e}"))
                continue
            w.job = job
            job.pid = w.pid
            job.started.set()

    def _drain(self, w: _Worker) -> bool:
        """Handle what ``w`` sent; False when its pipe is closed (it ended)."""
        while True:
            try:
                if not w.conn.poll():
                    return True
                msg = w.conn.recv()
            except (EOFError, OSError):
                return False
            except Exception as e:  # an answer that does not unpickle here
                if w.job is not None:
                    w.job._finish(self._answer_for(w.job, "error", f"the worker's answer is unreadable: {e}"))
                    w.job = None
                continue
            kind = msg[0]
            if kind == "ready":
                with self._ready_cv:
                    w.pid = msg[1]
                    w.ready = True
                    self._start_failures = 0
                    self._ready_cv.notify_all()
                continue
            job = w.job
            if job is None or msg[1] != job.id:
                if kind in ("answer", "failed") and w.kill_at is not None:  # an abandoned job stopped in time
                    w.kill_at = None
                continue
            if kind == "progress":
                job.events.put((msg[2], msg[3]))
            elif kind == "answer":
                job._finish(msg[2])
                w.job = None
            elif kind == "failed":
                if job.is_plan:
                    job._finish(_error_answer(f"planning failed in the worker: {msg[2]}", "error", msg[3]))
                else:
                    job._finish(_Failure(msg[2]))
                w.job = None

    def _replace(self, w: _Worker, reason: str) -> None:
        job = w.job
        if job is not None:
            job._finish(
                self._answer_for(
                    job,
                    "error",
                    f"the planning worker (pid {w.pid}) ended while planning this request: {reason}; "
                    "the other requests are not affected",
                )
            )
        with contextlib.suppress(Exception):
            w.conn.close()
        with contextlib.suppress(Exception):
            w.proc.join(timeout=0.1)
        with self._lock:
            if self._closed:
                return
            i = self._workers.index(w)
            if not w.ready:
                self._start_failures += 1
                if self._start_failures > 3 * self.workers:  # the settings themselves fail: stop trying
                    del self._workers[i]
                    return
            self._workers[i] = self._spawn()
            self.replaced += 1
            self._ready_cv.notify_all()

    def _deadlines(self) -> None:
        now = time.monotonic()
        with self._lock:
            queued = list(self._queue)
            workers = list(self._workers)
        for job in queued:
            if job.future.done():
                continue
            if job.deadline is not None and now >= job.deadline:
                job._finish(self._answer_for(job, "timeout", _queued_timeout(job)))
            elif job.cancel_requested:
                job._finish(self._answer_for(job, "canceled", "planning was canceled"))
        for w in workers:
            job = w.job
            if job is not None:
                if job.cancel_requested and not w.cancel_flag.is_set():
                    w.cancel_flag.set()  # the worker answers "canceled" at its next step
                if job.deadline is not None and now >= job.deadline:
                    w.cancel_flag.set()
                    job._finish(
                        self._answer_for(
                            job,
                            "timeout",
                            f"no plan within the request's timeout of {job.deadline - job.t_submit:g} s "
                            "(it counts from the request's arrival: waiting, loading and planning)",
                        )
                    )
                    w.job = None
                    w.kill_at = now + KILL_GRACE
            elif w.kill_at is not None and now >= w.kill_at:
                with contextlib.suppress(Exception):
                    w.proc.kill()
                w.kill_at = None
                self._replace(w, "it did not stop at its request's deadline")


class _Failure:
    """The outcome of a :meth:`PlanningPool.call` that raised (carried back as a value)."""

    def __init__(self, message: str):
        self.message = message


def _queued_timeout(job: Job) -> str:
    return (
        f"no worker became free within the request's timeout of {job.deadline - job.t_submit:g} s "  # type: ignore[operator]
        "(every worker was busy); send it again later or with a longer timeout"
    )
