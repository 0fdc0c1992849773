"""Checks of paths and motions: interpolation at a resolution, the first invalid state located."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .. import defaults
from ..planfile import MotionPlan
from ..scene.errors import ConfigurationError
from ..scene.state import SceneState
from .results import (
    DEFAULT_JUMP_TOLERANCE,
    FIRST_CHUNK,
    Clearance,
    MotionCheck,
    check_clearance_mode,
)


class MotionChecks:
    """The motion queries of :class:`~.core.Checker` (a base class: they use its scratch data)."""

    def check_path(
        self,
        states: np.ndarray,
        state: SceneState | None = None,
        resolution: float = defaults.CHECK_RESOLUTION,
        clearance: str = "none",
    ) -> MotionCheck:
        """Check full configurations ``states`` ``(n, nq)`` as a piecewise-linear path.

        Each segment is split so that no joint moves more than ``resolution``
        between checked states; the first invalid state is reported.
        ``clearance`` is where the minimum distance is computed: ``"none"``,
        ``"waypoints"`` or ``"states"`` (every checked state; distances cost
        about 100x a boolean check with full meshes).
        """
        if state is not None:
            self.set_state(state)
        check_clearance_mode(clearance)
        at_states = clearance == "states"
        at_waypoints = clearance == "waypoints"
        if not (resolution > 0 and math.isfinite(resolution)):
            raise ValueError(f"resolution must be a positive number, got {resolution!r}")
        W = np.asarray(states, dtype=np.float64)
        if W.ndim != 2 or W.shape[1] != self.scene.nq or W.shape[0] == 0:
            raise ConfigurationError(f"path needs shape (n, {self.scene.nq}), got {W.shape}")
        lower, upper = self.scene.lower, self.scene.upper
        model, data, bp = self.model, self.data, self._broadphase
        best = Clearance(math.inf, None)
        n_checked = 0
        static_bad = bool(self._static_collisions)
        flt = self._filter
        fast = flt is not None and clearance == "none"

        def fail(i: int, t: float, q: np.ndarray) -> MotionCheck:
            sc = self.check(q)
            viol = sc.violations or ["invalid state (no violation found on re-check)"]
            md = best.distance if best.pair is not None else None
            return MotionCheck(False, i, t, viol, n_checked, md, best.pair, None, q.copy())

        for i in range(W.shape[0]):
            a = W[i]
            if i == 0:
                seg = a[None, :]
                ts = np.zeros(1)
                base_i = 0
            else:
                prev = W[i - 1]
                d = float(np.max(np.abs(a - prev)))
                steps = max(1, int(math.ceil(d / resolution - 1e-12)))
                ts = np.arange(1, steps + 1, dtype=np.float64) / steps
                seg = prev[None, :] + ts[:, None] * (a - prev)[None, :]
                seg[-1] = a
                base_i = i - 1
            bad = np.flatnonzero(((seg < lower) | (seg > upper)).any(axis=1))
            first_bad = int(bad[0]) if bad.size else seg.shape[0]
            if fast and not static_bad:
                # the filter passes most states and names the pairs it cannot pass in the
                # others: only those get the exact check, state by state in order
                seg = np.ascontiguousarray(seg)
                hit = self._rows_valid(seg[:first_bad], stop=True, first=FIRST_CHUNK * 4) if first_bad else 0
                if hit < seg.shape[0]:
                    n_checked += hit + 1
                    t = float(ts[hit])
                    if t >= 1.0:
                        return fail(i, 0.0, seg[hit])
                    return fail(base_i, t, seg[hit])
                n_checked += seg.shape[0]
                continue
            for k in range(seg.shape[0]):
                q = seg[k]
                n_checked += 1
                if static_bad or k == first_bad or pin.computeCollisions(model, data, bp, q, True):
                    t = float(ts[k])
                    if t >= 1.0:
                        return fail(i, 0.0, q)
                    return fail(base_i, t, q)
                if at_states or (at_waypoints and k == seg.shape[0] - 1):
                    c = self.clearance(q)
                    if c.distance < best.distance:
                        best = c
        md = best.distance if best.pair is not None else None
        return MotionCheck(True, None, None, [], n_checked, md, best.pair, W[-1].copy())

    def check_motion(
        self,
        motion: MotionPlan,
        q_current: np.ndarray | None = None,
        state: SceneState | None = None,
        resolution: float = defaults.CHECK_RESOLUTION,
        jump_tolerance: float = DEFAULT_JUMP_TOLERANCE,
        clearance: str = "none",
    ) -> MotionCheck:
        """Check one motion plan starting from ``q_current`` (default: scene start).

        Joints the motion does not name keep their value in ``q_current``.  A
        first waypoint farther than ``jump_tolerance`` from ``q_current`` (in
        any named joint) is a violation at waypoint 0; variables not in the
        robot are a violation naming them.  ``clearance``: see :meth:`check_path`.
        """
        if state is not None:
            self.set_state(state)
        bad = self.motion_start_violation(motion, q_current, jump_tolerance)
        if bad is not None:
            return bad
        scene = self.scene
        q0 = scene.start_q if q_current is None else scene.check_q(q_current)
        states = scene.motion_states(motion.variables, motion.waypoints, q0)
        return self.check_path(states, resolution=resolution, clearance=clearance)

    def motion_start_violation(
        self,
        motion: MotionPlan,
        q_current: np.ndarray | None = None,
        jump_tolerance: float = DEFAULT_JUMP_TOLERANCE,
    ) -> MotionCheck | None:
        """None when ``motion`` names robot joints only and starts where ``q_current``
        is (within ``jump_tolerance``), else the failed :class:`MotionCheck` (at waypoint 0)."""
        scene = self.scene
        q0 = scene.start_q if q_current is None else scene.check_q(q_current)
        try:
            idx = scene.variable_indices(motion.variables)
        except ConfigurationError as e:
            return MotionCheck(False, None, None, [str(e)], 0, None, None, None)
        jump = np.abs(motion.waypoints[0] - q0[idx])
        bad = np.flatnonzero(jump > jump_tolerance)
        if bad.size:
            viol = [
                f"jump: {motion.variables[j]} starts at {motion.waypoints[0][j]:.6g} but the current "
                f"value is {q0[idx[j]]:.6g} (|difference| {jump[j]:.3g} > {jump_tolerance:g})"
                for j in bad
            ]
            return MotionCheck(
                False,
                0,
                0.0,
                viol,
                0,
                None,
                None,
                None,
                scene.motion_states(motion.variables, motion.waypoints[:1], q0)[0],
            )
        return None
