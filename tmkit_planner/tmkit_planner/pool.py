"""Planning in worker processes (ROS-free): concurrent requests in parallel.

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

Progress events and cancellation cross the process boundary: ``progress`` is
called in the submitting thread for each event the worker reports, and
``cancel`` is polled there; when it turns true the worker's planning call is
told to stop (it answers ``canceled``).

Workers start with the ``spawn`` method (a fresh interpreter: no inherited
threads or DDS state) and load the default scene once, in the background.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

from .service import PlanAnswer, PlanningService, PlanRequest

__all__ = ["PlanningPool", "default_workers"]

_service: PlanningService | None = None
#: Thread-count variables set to 1 in the workers.
_SINGLE_THREADED = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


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
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass


def _init(kwargs: dict[str, Any]) -> None:
    global _service
    _die_with_parent()
    _service = PlanningService(**kwargs)


def _warm(barrier: Any = None) -> int:
    assert _service is not None
    with contextlib.suppress(Exception):  # a bad default scene is reported per request, not here
        _service.scene("")
    if barrier is not None:  # hold this worker until every worker has a warm-up task
        with contextlib.suppress(Exception):
            barrier.wait(timeout=120)
    return os.getpid()


def _plan(req: PlanRequest, events: Any = None, cancel_flag: Any = None) -> PlanAnswer:
    assert _service is not None
    progress = None
    cancel = None
    if events is not None:

        def progress(kind: str, info: dict) -> None:
            events.put((kind, dict(info)))

    if cancel_flag is not None:
        cancel = cancel_flag.is_set
    ans = _service.plan(req, progress=progress, cancel=cancel)
    ans.scene = None  # stays here: the caller needs the plan, not the model
    return ans


class PlanningPool:
    """``workers`` planning processes sharing nothing but their settings.

    ``service_kwargs``: the :class:`PlanningService` arguments every worker
    uses.  :meth:`plan` blocks the calling thread until its answer is back
    (call it from several threads to plan concurrently); :meth:`submit`
    returns a future.  :meth:`close` stops the workers.
    """

    def __init__(self, workers: int, **service_kwargs: Any):
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        self.workers = int(workers)
        self._ctx = mp.get_context("spawn")
        self._exec = ProcessPoolExecutor(
            max_workers=self.workers, mp_context=self._ctx, initializer=_init, initargs=(service_kwargs,)
        )
        self._manager: Any = None
        self._manager_lock = threading.Lock()
        # start every worker and load the default scene now, without waiting for it
        # (a barrier makes each warm-up task run in its own worker).  Workers are
        # spawned by these submits; they get single-threaded BLAS/OpenMP, since
        # the pool is the parallelism (BLAS threads of several workers would
        # fight over the same cores)
        barrier = self._mgr().Barrier(self.workers) if self.workers > 1 else None
        saved = {k: os.environ.get(k) for k in _SINGLE_THREADED}
        os.environ.update({k: "1" for k in _SINGLE_THREADED})
        try:
            self._warmup = [self._exec.submit(_warm, barrier) for _ in range(self.workers)]
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v

    def wait_ready(self, timeout: float | None = None) -> list[int]:
        """Wait until every worker has started; their process ids."""
        return [f.result(timeout=timeout) for f in self._warmup]

    def submit(self, req: PlanRequest) -> Future:
        """Plan ``req`` in a worker; a future of its :class:`PlanAnswer`."""
        return self._exec.submit(_plan, req)

    def _mgr(self) -> Any:
        with self._manager_lock:
            if self._manager is None:
                self._manager = self._ctx.Manager()
            return self._manager

    def plan(
        self,
        req: PlanRequest,
        progress: Callable[[str, dict], None] | None = None,
        cancel: Callable[[], bool] | None = None,
        poll: float = 0.05,
    ) -> PlanAnswer:
        """Plan ``req`` in a worker and wait for the answer (see the module
        docstring for ``progress`` and ``cancel``)."""
        if progress is None and cancel is None:
            return self.submit(req).result()
        mgr = self._mgr()
        events = mgr.Queue() if progress is not None else None
        flag = mgr.Event() if cancel is not None else None
        fut = self._exec.submit(_plan, req, events, flag)
        while True:
            done = fut.done()
            if events is not None:
                while True:
                    try:
                        kind, info = events.get_nowait()
                    except queue.Empty:
                        break
                    progress(kind, info)  # type: ignore[misc]
            if done:
                return fut.result()
            if flag is not None and not flag.is_set() and cancel():  # type: ignore[misc]
                flag.set()
            try:
                fut.result(timeout=poll)
            except TimeoutError:
                pass
            except Exception:
                pass  # raised again by fut.result() above on the next turn

    def close(self) -> None:
        """Stop the workers (a planning call in progress is abandoned)."""
        procs = list(getattr(self._exec, "_processes", {}).values())
        self._exec.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)
        if self._manager is not None:
            self._manager.shutdown()
            self._manager = None

    def __enter__(self) -> PlanningPool:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
