"""How a node serves planning and checking requests, free of ROS: bounds, order, deadlines.

A :class:`RequestQueue` stands between a node's callbacks (each on a thread of its own)
and the planning service:

* What can be refused without planning is refused at once
  (:meth:`PlanningService.precheck`), never queued behind planning.
* Beyond ``max_in_flight`` planning requests at once, more are answered "busy" at once.
* The rest is planned in a free worker process of the pool (:mod:`.pool`: a worker that
  fails or dies costs only its own request), or without a pool one at a time behind one
  lock; either way within the request's timeout, counted from its arrival.
* A check is run on one of ``check_workers`` threads of its own, not queued behind
  planning; beyond ``max_checks_in_flight`` at once, more are answered "busy" at once.
* :meth:`stop` cancels what runs (at its next step) and answers what arrives "canceled".
"""

from __future__ import annotations

import dataclasses
import os
import threading
import time
from collections.abc import Callable, Mapping
from concurrent.futures import CancelledError, ThreadPoolExecutor
from typing import TYPE_CHECKING, Protocol

from .. import planfile
from . import PlanningService
from .requests import CheckAnswer, PlanAnswer, TaskRequest

if TYPE_CHECKING:
    from .pool import PlanningPool

__all__ = ["CHECK_WORKERS", "MAX_CHECKS_IN_FLIGHT", "CheckFailed", "Log", "RequestQueue"]

#: Threads that run checks (each holds a CPU core while it checks); further checks wait
#: for one, without holding up planning.
CHECK_WORKERS = 2
#: Check requests in flight at once (checking or waiting for a check thread); more are
#: answered "busy" at once.
MAX_CHECKS_IN_FLIGHT = 8


class Log(Protocol):
    """Where the queue logs (a node's logger, or :mod:`logging`'s)."""

    def info(self, text: str) -> object: ...

    def warning(self, text: str) -> object: ...

    def error(self, text: str) -> object: ...


class CheckFailed(Exception):
    """A check that gave no report: the node is stopping, or the check raised (the message says)."""


class RequestQueue:
    """Serves the requests of one node on ``service`` (planning in ``pool`` when given);
    see the module docstring.  ``output_dir``: write each plan file there ("" = not)."""

    def __init__(
        self,
        service: PlanningService,
        pool: PlanningPool | None,
        log: Log,
        *,
        max_in_flight: int,
        check_workers: int = CHECK_WORKERS,
        max_checks_in_flight: int = MAX_CHECKS_IN_FLIGHT,
        output_dir: str = "",
    ) -> None:
        self.service = service
        self.pool = pool
        self.log = log
        self.max_in_flight = int(max_in_flight)
        self.max_checks_in_flight = int(max_checks_in_flight)
        self.output_dir = output_dir
        self.stopping = threading.Event()
        self._in_flight = 0
        self._checks_in_flight = 0
        self._plan_lock = threading.Lock()
        self._count_lock = threading.Lock()
        self._count = 0
        self._checks = ThreadPoolExecutor(max_workers=check_workers, thread_name_prefix="tmkit-check")

    def stop(self) -> None:
        """Cancel a running planning call or check at its next step; answer later ones "canceled"."""
        self.stopping.set()
        self._checks.shutdown(wait=False, cancel_futures=True)

    # ------------------------------------------------------------------ planning
    def plan(self, req: TaskRequest, progress=None, cancel: Callable[[], bool] | None = None) -> PlanAnswer:
        """Answer ``req``: refused at once, "busy", or planned (``cancel``: the client gave up)."""
        t_arrival = time.monotonic()  # the request's timeout counts from here, its checks included

        def stop() -> bool:
            return self.stopping.is_set() or (cancel is not None and cancel())

        if self.stopping.is_set():
            return PlanAnswer(False, "canceled", "the planner is shutting down")
        # what can be refused without planning is answered now, not queued behind planning
        pre = self.service.precheck(req)
        if pre is not None:
            self.log.warning(f"refused ({pre.status}): {pre.message}")
            return pre
        with self._count_lock:
            busy = self._in_flight >= self.max_in_flight
            if not busy:
                self._in_flight += 1
        if busy:
            return PlanAnswer(
                False,
                "error",
                f"the planner is busy ({self.max_in_flight} requests in flight); send the request again later",
            )
        try:
            ans = self._plan_now(req, progress, stop, t_arrival)
        finally:
            with self._count_lock:
                self._in_flight -= 1
        return ans

    def _plan_now(self, req: TaskRequest, progress, stop, t_arrival: float) -> PlanAnswer:
        where = f"world version {req.world.version}" if req.world is not None else "the scene file's start"
        self.log.info(
            f"planning: goal {req.goal or '<from problem>'} on scene "
            f"'{req.scene or self.service.default_scene}' from {where}"
        )
        if self.pool is not None:  # in a free worker process (queued when all are busy)
            # the workers were started with the defaults of that time: send today's
            timeout = req.timeout or self.service.default_timeout
            left = timeout - (time.monotonic() - t_arrival)
            if left <= 0:
                return PlanAnswer(False, "timeout", f"no plan within the request's timeout of {timeout:g} s")
            req = dataclasses.replace(
                req,
                timeout=left,
                seed=req.seed if req.seed >= 0 else self.service.default_seed,
            )
            try:  # a worker that fails or dies costs only this request (the pool answers it)
                ans = self.pool.plan(req, progress=progress, cancel=stop)
            except Exception as e:  # the pool is closing
                if self.stopping.is_set():
                    return PlanAnswer(False, "canceled", "the planner is shutting down")
                return PlanAnswer(False, "error", f"planning failed: {type(e).__name__}: {e}")
        else:  # one planning call at a time; others wait here (queued), within their timeout
            timeout = req.timeout or self.service.default_timeout
            if not self._plan_lock.acquire(timeout=max(0.0, timeout - (time.monotonic() - t_arrival))):
                return PlanAnswer(
                    False, "timeout", f"the planner was busy for the request's whole timeout ({timeout:g} s)"
                )
            try:
                left = timeout - (time.monotonic() - t_arrival)
                ans = self.service.plan(
                    dataclasses.replace(req, timeout=max(left, 1e-3)), progress=progress, cancel=stop
                )
            finally:
                self._plan_lock.release()
        if ans.success:
            with self._count_lock:
                self._count += 1
                n = self._count
            self.log.info(ans.message)
            if self.output_dir:
                try:
                    os.makedirs(self.output_dir, exist_ok=True)
                    path = os.path.join(self.output_dir, time.strftime("plan-%Y%m%d-%H%M%S") + f"-{n}.tmp")
                    planfile.write_file(ans.file_plan, path, header=ans.header)
                    self.log.info(f"wrote {path}")
                except OSError as e:
                    self.log.error(f"cannot write the plan file to {self.output_dir}: {e}")
        else:
            self.log.warning(f"planning failed ({ans.status}): {ans.message}")
        return ans

    # ------------------------------------------------------------------ checking
    def check(
        self,
        plan_file: str,
        scene: str,
        start: Callable[[], Mapping[str, float] | None],
        resolution: float,
    ) -> CheckAnswer:
        """Check ``plan_file`` on ``scene`` from ``start()`` (read once the check is admitted) on
        a check thread; "busy" (no report) beyond ``max_checks_in_flight``.  Raises
        :class:`CheckFailed` when no report comes (stopping, or the check raised)."""
        with self._count_lock:
            busy = self._checks_in_flight >= self.max_checks_in_flight
            if not busy:
                self._checks_in_flight += 1
        if busy:
            return CheckAnswer(
                False,
                f"the planner is busy ({self.max_checks_in_flight} checks in flight); send the request again later",
            )
        try:
            name = "<request scene>" if "\n" in scene else (scene[:64] or self.service.default_scene)
            self.log.info(f"checking: a plan of {len(plan_file)} characters on scene '{name}'")
            # on a check thread: the caller's thread only waits (the check's CPU time is bounded)
            job = self._checks.submit(
                self.service.check, plan_file, scene, start(), resolution, cancel=self.stopping.is_set
            )
            return job.result()
        except (RuntimeError, CancelledError):  # the check threads are shut down: the node is stopping
            raise CheckFailed("the planner is shutting down") from None
        except Exception as e:
            raise CheckFailed(f"{type(e).__name__}: {e}") from e
        finally:
            with self._count_lock:
                self._checks_in_flight -= 1
