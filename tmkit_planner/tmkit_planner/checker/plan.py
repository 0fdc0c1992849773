"""Whole-plan checking: walk a plan (reparents applied) and check every state; the report."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..planfile import Action, MotionPlan, Plan, Reparent
from ..scene.errors import ConfigurationError
from ..scene.model import SceneModel
from ..scene.state import SceneState
from ..walk import WalkError, walk
from .certify import MotionCertifier
from .core import Checker
from .results import DEFAULT_JUMP_TOLERANCE, DEFAULT_RESOLUTION, Clearance, _check_clearance_mode


@dataclass
class CheckReport:
    """Result of checking a whole plan (first violation only).

    ``op_index`` is the index of the failing op in ``Plan.ops`` (None when the
    plan is valid, or when the start configuration itself is invalid);
    ``waypoint_index``/``parameter`` locate the state inside a motion (see
    :class:`MotionCheck`; for a timed motion ``parameter`` is the fraction of the
    segment's duration).  ``certified``: every motion was proven collision-free
    between its samples (:mod:`.certify`); then ``min_distance`` is the certified
    clearance (a lower bound over every motion, None where no pair must keep
    apart), ``closest_pair`` its pair and ``clearance_at`` ``(op, segment,
    fraction)`` where it was smallest.  Without certification (a model whose
    joints the certifier cannot bound) the motions were sampled at
    ``resolution`` and ``min_distance`` is the smallest distance computed at the
    states the ``clearance`` mode names.  On a collision ``collision_pair`` and
    ``depth`` (m) say what collided.  ``states_checked`` counts the
    configurations evaluated.  ``final_q`` and ``final_state`` are where the walk
    stopped.
    """

    ok: bool
    op_index: int | None
    waypoint_index: int | None
    parameter: float | None
    violations: list[str]
    states_checked: int
    min_distance: float | None
    motions: int
    closest_pair: tuple[str, str] | None = None
    configuration: dict[str, float] | None = None
    ops: int = 0
    resolution: float = DEFAULT_RESOLUTION
    certified: bool = False
    clearance_at: tuple[int, int, float] | None = None
    collision_pair: tuple[str, str] | None = None
    depth: float | None = None
    final_q: np.ndarray | None = field(default=None, repr=False)
    final_state: SceneState | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (``min_distance`` is None when not computed)."""
        md = self.min_distance
        return {
            "ok": self.ok,
            "op_index": self.op_index,
            "waypoint_index": self.waypoint_index,
            "parameter": self.parameter,
            "violations": list(self.violations),
            "states_checked": self.states_checked,
            "motions": self.motions,
            "ops": self.ops,
            "min_distance": None if md is None or not math.isfinite(md) else md,
            "closest_pair": list(self.closest_pair) if self.closest_pair else None,
            "configuration": self.configuration,
            "resolution": self.resolution,
            "certified": self.certified,
            "clearance_at": None
            if self.clearance_at is None
            else {"op": self.clearance_at[0], "segment": self.clearance_at[1], "fraction": self.clearance_at[2]},
            "collision_pair": list(self.collision_pair) if self.collision_pair else None,
            "depth": self.depth,
        }

    def summary(self) -> str:
        """One human-readable paragraph."""
        md = (
            "n/a" if self.min_distance is None or not math.isfinite(self.min_distance) else f"{self.min_distance:.4f} m"
        )
        if self.ok:
            pair = f" ({self.closest_pair[0]} <-> {self.closest_pair[1]})" if self.closest_pair else ""
            if self.certified:
                where = ""
                if self.clearance_at is not None:
                    op, seg, frac = self.clearance_at
                    where = f" at op {op}, {frac:.3f} of the way from waypoint {seg} to {seg + 1}"
                clear = (
                    "no pair to keep apart"
                    if self.min_distance is None
                    else f"certified clearance >= {self.min_distance * 1e3:.3g} mm{pair}{where}"
                )
                return (
                    f"plan valid: {self.motions} motions certified collision-free between their waypoints "
                    f"({self.states_checked} configurations evaluated), {clear}"
                )
            return (
                f"plan valid: {self.motions} motions, {self.states_checked} states sampled at "
                f"resolution {self.resolution:g} (not certified), minimum clearance {md}{pair}"
            )
        where = "start configuration" if self.op_index is None else f"op {self.op_index}"
        if self.waypoint_index is not None:
            where += f", waypoint {self.waypoint_index}"
            if self.parameter:
                where += f" + {self.parameter:.6f} of the way to waypoint {self.waypoint_index + 1}"
        lines = [f"plan invalid at {where}:"] + [f"  {v}" for v in self.violations]
        what = "configurations evaluated" if self.certified else "states checked"
        lines.append(f"({self.states_checked} {what}, {self.motions} motions before the violation)")
        return "\n".join(lines)


def start_configuration(scene: SceneModel, start: Any = None) -> np.ndarray:
    """The full start configuration from None (the scene's), a vector,
    ``{joint: value}`` or a one-waypoint :class:`Plan` (TMKit's ``q0.tmp``).

    Joints a dict or plan does not name keep the scene's start value.
    Raises :class:`ConfigurationError`.
    """
    if start is None:
        return scene.start_q.copy()
    if isinstance(start, Plan):
        try:
            values = start.configuration()
        except ValueError as e:
            raise ConfigurationError(str(e)) from None
        return scene.q_from_dict(values)
    if isinstance(start, Mapping):
        return scene.q_from_dict(start)
    return scene.check_q(start).copy()


def check_plan_with(
    checker: Checker,
    plan: Plan,
    start: Any = None,
    state: SceneState | None = None,
    resolution: float = DEFAULT_RESOLUTION,
    jump_tolerance: float = DEFAULT_JUMP_TOLERANCE,
    clearance: str = "waypoints",
    certify: bool = True,
    certifier: MotionCertifier | None = None,
    check_motions: bool = True,
) -> CheckReport:
    """Walk ``plan`` from ``start`` (see :func:`start_configuration`) and ``state``
    (default: the scene's initial state) with ``checker``, applying reparents and
    checking every motion; stop at the first violation.

    ``clearance`` says where the reported minimum distance is computed:
    ``"waypoints"`` (default: the start, every waypoint and every state
    after a reparent), ``"states"`` (every checked state, slow with full
    meshes) or ``"none"``.  Collision checking itself always covers every
    interpolated state.

    Every motion is certified (:class:`MotionCertifier`: collision-free between its
    samples, proven; timed motions along ros2_control's interpolation): ``resolution``
    and ``clearance`` then apply only to the start and reparent states' clearance.
    ``certify=False``, or a model the certifier cannot bound, samples the motions at
    ``resolution`` instead (the documented fallback, not a proof).
    ``check_motions=False`` checks the start, the jumps and the reparent states only
    (for a caller that certifies the motions it will execute itself, as the executor
    does on its schedule).
    """
    _check_clearance_mode(clearance)
    scene = checker.scene
    if certifier is None and certify:
        certifier = MotionCertifier.for_checker(checker)
    cert_best: tuple[float, tuple[str, str], tuple[int, int, float]] | None = None
    q = start_configuration(scene, start)
    st = scene.initial_state if state is None else state
    checker.set_state(st)
    n_motions = 0
    total = 0
    best = Clearance(math.inf, None)

    def report(
        ok: bool, op: int | None, wp: int | None, t: float | None, viol: list[str], qv: np.ndarray | None
    ) -> CheckReport:
        md = best.distance if best.pair is not None else None
        if certifier is not None:
            return CheckReport(
                ok=ok,
                op_index=op,
                waypoint_index=wp,
                parameter=t,
                violations=viol,
                states_checked=total,
                min_distance=None if cert_best is None else cert_best[0],
                motions=n_motions,
                closest_pair=None if cert_best is None else cert_best[1],
                configuration=None if qv is None else scene.q_to_dict(qv),
                ops=len(plan.ops),
                resolution=resolution,
                certified=True,
                clearance_at=None if cert_best is None else cert_best[2],
                final_q=q.copy(),
                final_state=st,
            )
        return CheckReport(
            ok=ok,
            op_index=op,
            waypoint_index=wp,
            parameter=t,
            violations=viol,
            states_checked=total,
            min_distance=md,
            motions=n_motions,
            closest_pair=best.pair,
            configuration=None if qv is None else scene.q_to_dict(qv),
            ops=len(plan.ops),
            resolution=resolution,
            final_q=q.copy(),
            final_state=st,
        )

    def certified(op: MotionPlan, q: np.ndarray, st: SceneState, i: int) -> CheckReport | None:
        """Certify one motion: None when certified (the clearance noted), else the report."""
        nonlocal total, cert_best
        assert certifier is not None
        cert = certifier.certify_motion(op, q, st)
        total += cert.evaluations
        if not cert.ok:
            rep = report(False, i, cert.segment, cert.fraction, [cert.violation], cert.q)
            rep.collision_pair, rep.depth = cert.pair, cert.depth
            return rep
        mc_ = cert.min_clearance
        if mc_ is not None and cert.closest_pair is not None and (cert_best is None or mc_ < cert_best[0]):
            seg, frac = cert.closest_at or (0, 0.0)
            cert_best = (mc_, cert.closest_pair, (i, seg, frac))
        return None

    want = clearance != "none" and certifier is None
    sc = checker.check(q, distance=want)
    total += 1
    if not sc.ok:
        return report(False, None, None, None, [f"start configuration: {v}" for v in sc.violations], q)
    if sc.min_distance is not None and sc.closest_pair is not None:
        best = Clearance(sc.min_distance, sc.closest_pair)
    steps = walk(scene, plan, start_q=q, start_state=st, checker=checker)
    while True:
        try:
            step = next(steps, None)
        except WalkError as e:  # a reparent of an unknown or fixed frame, unknown motion variables
            return report(False, e.op_index, None, None, [str(e.error if e.error is not None else e.message)], None)
        if step is None:
            break
        i, op = step.index, step.op
        if isinstance(op, Action):
            continue
        if isinstance(op, Reparent):
            st = step.state_after
            checker.set_state(st)
            sc = checker.check(q, distance=want)
            total += 1
            if not sc.ok:
                return report(False, i, None, None, [f"after reparent: {v}" for v in sc.violations], q)
            if sc.min_distance is not None and sc.closest_pair is not None and sc.min_distance < best.distance:
                best = Clearance(sc.min_distance, sc.closest_pair)
            continue
        assert isinstance(op, MotionPlan)
        if not check_motions or certifier is not None:
            bad = checker.motion_start_violation(op, q, jump_tolerance)
            if bad is not None:
                return report(False, i, bad.waypoint_index, bad.parameter, bad.violations, bad.q_violation)
        if not check_motions:
            pass
        elif certifier is not None:
            failed = certified(op, q, st, i)
            if failed is not None:
                return failed
        else:
            mc = checker.check_motion(op, q, resolution=resolution, jump_tolerance=jump_tolerance, clearance=clearance)
            total += mc.states_checked
            if mc.min_distance is not None and mc.closest_pair is not None and mc.min_distance < best.distance:
                best = Clearance(mc.min_distance, mc.closest_pair)
            if not mc.ok:
                return report(False, i, mc.waypoint_index, mc.parameter, mc.violations, mc.q_violation)
        n_motions += 1
        q = step.q_after
    return report(True, None, None, None, [], None)


def check_plan(
    scene: SceneModel,
    plan: Plan,
    start: Any = None,
    resolution: float = DEFAULT_RESOLUTION,
    jump_tolerance: float = DEFAULT_JUMP_TOLERANCE,
    clearance: str = "waypoints",
    certify: bool = True,
) -> CheckReport:
    """Check ``plan`` with a fresh :class:`Checker` (see :func:`check_plan_with`)."""
    return check_plan_with(
        Checker(scene),
        plan,
        start=start,
        resolution=resolution,
        jump_tolerance=jump_tolerance,
        clearance=clearance,
        certify=certify,
    )
