"""Certifying a span of waiting states in one step (ROS-free): how a monitor that is behind
catches up.

When the oldest state waiting in the monitor's inbox has waited
:data:`~tmkit_executor.monitoring.CATCH_UP_LAG_S` or more, the span from the last checked
state to the newest waiting one (a run of states of one stream, no reparent or world
between them) is certified in one step: the states inside it are *skipped* (their limits
and velocities are still checked; their collisions are covered by the span's certificate).
A span that cannot be certified is checked state by state.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from tmkit_planner.checker import MotionCertifier
from tmkit_planner.scene import SceneModel, SceneState

__all__ = ["MAX_SPAN", "Span", "longest_span"]

#: Most states one span covers.
MAX_SPAN = 1024


@dataclass
class Span:
    """The longest span certified: its first ``taken`` states (0: none), their full
    configurations ``qs`` and stamps (of every state configured, also past the span's end)
    and the span's certificate ``gap``."""

    taken: int = 0
    qs: list[np.ndarray] = field(default_factory=list)
    stamps: list[int] = field(default_factory=list)
    gap: object | None = None


def longest_span(
    start: tuple[int, np.ndarray, SceneState],
    before: tuple[int, np.ndarray] | None,
    items: Sequence[tuple],
    configure: Callable[[Sequence[float], int], np.ndarray | None],
    same_state: Callable[[], bool],
    scene: SceneModel,
    certifier: MotionCertifier,
    vmax: np.ndarray,
    alim: np.ndarray,
) -> Span:
    """Certify the span from the last checked state ``start`` ((stamp, q, state); ``before``:
    the checked state before it) to one of the waiting ``items`` ((names, positions, stamp,
    source) each) in one step: two states ahead, then four, eight, ... while each is certified
    (the cost follows the span taken).  Each state is configured with ``configure(positions,
    stamp)`` (its full configuration, None when it is ignored) and checked against the joint
    limits, the velocity limits ``vmax`` and, with the two states before it, the acceleration
    limits ``alim`` (no span reaches into the time of states that imply more).  The search
    stops when ``same_state()`` is False (the scene state changed since ``start``)."""
    run = len(items)
    qs: list[np.ndarray] = []
    stamps: list[int] = []
    proven: list[tuple[int, object]] = []  # (span length, its certificate), growing
    limit = run  # the longest span the states' accelerations allow
    k = 2
    while k <= min(run, limit) and same_state():
        ok = True
        while len(qs) < k:  # configure the states up to the candidate end, checking each
            it = items[len(qs)]
            t = int(it[2])
            last_t, last_q = (stamps[-1], qs[-1]) if qs else (start[0], start[1])
            q = None if t <= last_t else configure(it[1], t)
            if q is None:
                ok = False
                break
            dt = (t - last_t) * 1e-9
            if not (
                np.isfinite(q).all()
                and ((scene.lower <= q) & (scene.upper >= q)).all()
                and (np.abs(q - last_q) <= vmax * dt).all()
            ):
                ok = False
                break
            prior = (stamps[-2], qs[-2]) if len(qs) >= 2 else (start[0], start[1]) if qs else before
            if prior is not None:  # the acceleration the last three states imply, between them
                d0, d1 = (last_t - prior[0]) * 1e-9, dt
                acc = 2.0 * ((q - last_q) / d1 - (last_q - prior[1]) / d0) / (d0 + d1)
                if d0 > 0 and not (np.abs(acc) <= alim).all():
                    limit = len(qs) - 1  # no span may reach into the time of those states
                    ok = False
                    break
            qs.append(q)
            stamps.append(t)
        if not ok:
            break
        g = certifier.certify_gap(start[1], qs[k - 1], (stamps[k - 1] - start[0]) * 1e-9, vmax, start[2], alim)
        if not g.certified:
            break
        proven.append((k, g))
        k = min(2 * k, run) if k < run else run + 1
    fit = [(n, g) for n, g in proven if n <= limit]
    taken, gap = fit[-1] if fit else (0, None)
    return Span(taken, qs, stamps, gap)
