"""Bookkeeping of the dispatcher node: several planners behind one service, without ROS.

The dispatcher (:mod:`tmkit_planner.ros.dispatcher_node`) forwards each planning
request to one of N planner namespaces.  What it decides lives here, so that it can be
tested without a graph:

* :func:`parse_planners` reads the ``planners`` parameter (``/p1,/p2,/p3``);
* :class:`Dispatch` knows which planners serve now and which requests each one has
  outstanding; :meth:`Dispatch.choose` picks the serving planner with the fewest
  outstanding requests (ties: the one sent the fewest so far, then the order given), and
  :meth:`Dispatch.set_serving` says which requests to send again when a planner leaves;
* :func:`call_bound` is how long one forwarded call may take (the request's own
  ``timeout``, the planners' default when it gives 0, plus a grace period);
* :func:`planner_stopped` tells an answer that a planner gave because it was shutting
  down (send the request again elsewhere) from a real answer (forward it unchanged);
* :func:`no_planner_message` is the error a request gets when no planner is left.

Times are plain floats given by the caller (a monotonic clock), so the logic is
deterministic.
"""

from __future__ import annotations

import re
import threading
from dataclasses import dataclass, field

__all__ = [
    "Dispatch",
    "call_bound",
    "no_planner_message",
    "parse_planners",
    "planner_stopped",
]

_SEGMENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

#: What a planner answers to a request it was planning when it was told to shut down
#: (a PlanTask service call cannot be canceled by its client, so from a planner these
#: mean the planner stopped, not that the request was bad).
STOPPED_MESSAGES = ("planning was canceled", "the planner is shutting down")


def parse_planners(text: str, *, own_namespace: str = "") -> list[str]:
    """The planner namespaces of the ``planners`` parameter: comma-separated ROS namespaces,
    made absolute (``p1`` -> ``/p1``), in the order given.

    Raises ValueError naming the parameter and the bad entry: an empty list, an invalid
    name, a namespace given twice, or the dispatcher's own namespace (it would send each
    request to itself).
    """
    entries = [e.strip() for e in str(text).split(",")]
    if not any(entries):
        raise ValueError("parameter planners: no planner namespace given (e.g. -p planners:=/p1,/p2,/p3)")
    out: list[str] = []
    for e in entries:
        if not e:
            raise ValueError(f"parameter planners: empty entry in {text!r}")
        segments = e.strip("/").split("/")
        if e.strip("/") == "" or not all(_SEGMENT.match(s) for s in segments):
            raise ValueError(
                f"parameter planners: {e!r} is not a ROS namespace "
                "(segments of letters, digits and '_', not starting with a digit)"
            )
        ns = "/" + "/".join(segments)
        if ns in out:
            raise ValueError(f"parameter planners: {ns} is given twice")
        out.append(ns)
    own = "/" + own_namespace.strip("/")
    if own in out:
        raise ValueError(
            f"parameter planners: {own} is the dispatcher's own namespace "
            "(run the dispatcher in another namespace than its planners)"
        )
    return out


def call_bound(timeout: float, default_timeout: float, grace: float) -> float:
    """Seconds one forwarded call may take: the request's planning limit (``default_timeout``,
    the planners' default, when the request gives 0 or less) plus ``grace`` for loading,
    timing, checking and the trip over DDS."""
    limit = float(timeout) if timeout and float(timeout) > 0 else float(default_timeout)
    return limit + float(grace)


def planner_stopped(*, success: bool, message: str, status: str = "", cancel_requested: bool = False) -> bool:
    """Whether an answer means its planner stopped under the request (send it again elsewhere).

    A planner that shuts down answers its running requests "canceled".  The client's
    own cancel (an action goal's ``cancel_requested``) is a real answer; any other
    "canceled" from a planner is the planner leaving.
    """
    if success or cancel_requested:
        return False
    return status == "canceled" or any(m in message for m in STOPPED_MESSAGES)


def no_planner_message(planners: list[str], service: str, waited: float, failed: dict[str, str] | None = None) -> str:
    """The error of a request that no planner is left to serve."""
    names = ", ".join(planners)
    text = f"no planner left to serve this request: none of {names} serves {service}"
    text += f" (waited {waited:g} s)"
    if failed:
        text += "; failed for this request: " + "; ".join(f"{p}: {why}" for p, why in failed.items())
    return text


@dataclass
class _Planner:
    name: str
    serving: bool = False
    outstanding: set[int] = field(default_factory=set)
    sent: int = 0
    answered: int = 0


class Dispatch:
    """Which planners serve and what each has outstanding (thread-safe).

    Requests are integers chosen by the caller (:meth:`new_request`).  A request is
    outstanding on at most one planner at a time.
    """

    def __init__(self, planners: list[str]):
        if not planners:
            raise ValueError("no planners")
        self._planners = {n: _Planner(n) for n in planners}
        self._order = list(planners)
        self._where: dict[int, str] = {}
        self._lock = threading.Lock()
        self._next = 0

    @property
    def planners(self) -> list[str]:
        return list(self._order)

    def new_request(self) -> int:
        with self._lock:
            self._next += 1
            return self._next

    def serving(self) -> list[str]:
        """The planners that serve now, in the order given."""
        with self._lock:
            return [n for n in self._order if self._planners[n].serving]

    def outstanding(self) -> dict[str, int]:
        """Outstanding requests per planner."""
        with self._lock:
            return {n: len(self._planners[n].outstanding) for n in self._order}

    def counts(self) -> dict[str, dict[str, int]]:
        """Per planner: requests sent, answered and outstanding."""
        with self._lock:
            return {
                n: {"sent": p.sent, "answered": p.answered, "outstanding": len(p.outstanding)}
                for n, p in ((n, self._planners[n]) for n in self._order)
            }

    def where(self, request: int) -> str | None:
        """The planner a request is outstanding on, if any."""
        with self._lock:
            return self._where.get(request)

    def set_serving(self, planner: str, serving: bool) -> list[int]:
        """Record whether ``planner`` serves now.  When it stops serving, its outstanding
        requests are no longer on it: they are returned (in the order sent) to be sent again."""
        with self._lock:
            p = self._planners[planner]
            p.serving = bool(serving)
            if serving:
                return []
            orphans = sorted(p.outstanding)
            for r in orphans:
                del self._where[r]
            p.outstanding.clear()
            return orphans

    def choose(self, request: int, exclude: set[str] | frozenset[str] = frozenset()) -> str | None:
        """Send ``request`` to the serving planner (not in ``exclude``) with the fewest
        outstanding requests; ties go to the one sent the fewest so far, then to the order
        given.  Returns its name, or None when no planner is left."""
        with self._lock:
            if request in self._where:
                raise ValueError(f"request {request} is already outstanding on {self._where[request]}")
            candidates = [
                (len(p.outstanding), p.sent, i, p)
                for i, p in enumerate(self._planners[n] for n in self._order)
                if p.serving and p.name not in exclude
            ]
            if not candidates:
                return None
            p = min(candidates, key=lambda c: c[:3])[3]
            p.outstanding.add(request)
            p.sent += 1
            self._where[request] = p.name
            return p.name

    def release(self, request: int, *, answered: bool) -> str | None:
        """``request`` is no longer outstanding (its planner answered, or the call was given
        up); returns the planner it was on, or None when it was on none (its planner left)."""
        with self._lock:
            name = self._where.pop(request, None)
            if name is None:
                return None
            p = self._planners[name]
            p.outstanding.discard(request)
            if answered:
                p.answered += 1
            return name
