"""Whole-plan checking: walk a plan (reparents applied) and check every state; the report."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import defaults
from ..planfile import MotionPlan, Plan, Reparent
from ..planfile.start import start_header
from ..scene.assumed import world_mismatches
from ..scene.errors import ConfigurationError
from ..scene.model import SceneModel
from ..scene.state import SceneState
from ..scene.world import WorldState
from .certify import MotionCertifier
from .core import Checker
from .results import DEFAULT_JUMP_TOLERANCE, Clearance, check_clearance_mode
from .walk import WalkError, walk


@dataclass
class PlanCheckReport:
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
    resolution: float = defaults.CHECK_RESOLUTION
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
    resolution: float = defaults.CHECK_RESOLUTION,
    jump_tolerance: float = DEFAULT_JUMP_TOLERANCE,
    clearance: str = "waypoints",
    certify: bool = True,
    certifier: MotionCertifier | None = None,
    check_motions: bool = True,
    world: WorldState | None = None,
) -> PlanCheckReport:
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
    does on its schedule).  Every reparent is judged by geometry (the walker's rule:
    a grasp only where the object is in the hand, a release only where it ends
    supported).  ``world``: the world the plan says it was made for (its
    ``tmkit-world`` header, :mod:`tmkit_planner.scene.assumed`); a frame of it that is
    not where ``state`` has it makes the plan invalid at its start.
    """
    check_clearance_mode(clearance)
    if certifier is None and certify:
        certifier = MotionCertifier.for_checker(checker)
    run = _PlanCheck(checker, plan, certifier, resolution, jump_tolerance, clearance, check_motions)
    st = checker.scene.initial_state if state is None else state
    q = start_configuration(checker.scene, start)
    if world is not None:
        off = world_mismatches(world, checker.scene, st)
        if off:
            run.q, run.st = q, st
            made = f"world version {world.version}" if world.version else "the scene file's start"
            return run.report(
                False, None, None, None, [f"the plan was made for another world ({made}): {x}" for x in off], None
            )
    return run.walk(q, st)


class _PlanCheck:
    """One walk of :func:`check_plan_with`: its running counts and the first violation."""

    def __init__(self, checker, plan, certifier, resolution, jump_tolerance, clearance, check_motions):
        self.checker, self.plan, self.certifier = checker, plan, certifier
        self.resolution, self.jump_tolerance, self.clearance = resolution, jump_tolerance, clearance
        self.check_motions = check_motions
        self.want = clearance != "none" and certifier is None  # state clearances (sampled mode only)
        self.n_motions = 0
        self.total = 0
        self.best = Clearance(math.inf, None)
        self.cert_best: tuple[float, tuple[str, str], tuple[int, int, float]] | None = None
        self.q: np.ndarray = np.zeros(0)
        self.st: SceneState | None = None

    def report(
        self, ok: bool, op: int | None, wp: int | None, t: float | None, viol: list[str], qv: np.ndarray | None
    ) -> PlanCheckReport:
        scene = self.checker.scene
        certified = self.certifier is not None
        cb = self.cert_best
        if certified:
            md, pair, where = (None, None, None) if cb is None else cb
        else:
            md = self.best.distance if self.best.pair is not None else None
            pair, where = self.best.pair, None
        return PlanCheckReport(
            ok=ok,
            op_index=op,
            waypoint_index=wp,
            parameter=t,
            violations=viol,
            states_checked=self.total,
            min_distance=md,
            motions=self.n_motions,
            closest_pair=pair,
            configuration=None if qv is None else scene.q_to_dict(qv),
            ops=len(self.plan.ops),
            resolution=self.resolution,
            certified=certified,
            clearance_at=where,
            final_q=self.q.copy(),
            final_state=self.st,
        )

    def _state(self, op: int | None, label: str) -> PlanCheckReport | None:
        """Check the current configuration in the current scene state."""
        sc = self.checker.check(self.q, distance=self.want)
        self.total += 1
        if not sc.ok:
            return self.report(False, op, None, None, [f"{label}: {v}" for v in sc.violations], self.q)
        if sc.min_distance is not None and sc.closest_pair is not None and sc.min_distance < self.best.distance:
            self.best = Clearance(sc.min_distance, sc.closest_pair)
        return None

    def _motion(self, i: int, op: MotionPlan) -> PlanCheckReport | None:
        checker, q = self.checker, self.q
        if not self.check_motions or self.certifier is not None:
            bad = checker.motion_start_violation(op, q, self.jump_tolerance)
            if bad is not None:
                return self.report(False, i, bad.waypoint_index, bad.parameter, bad.violations, bad.q_violation)
        if not self.check_motions:
            return None
        if self.certifier is not None:
            cert = self.certifier.certify_motion(op, q, self.st)
            self.total += cert.evaluations
            if not cert.ok:
                rep = self.report(False, i, cert.segment, cert.fraction, [cert.violation], cert.q)
                rep.collision_pair, rep.depth = cert.pair, cert.depth
                return rep
            m = cert.min_clearance
            if m is not None and cert.closest_pair is not None and (self.cert_best is None or m < self.cert_best[0]):
                seg, frac = cert.closest_at or (0, 0.0)
                self.cert_best = (m, cert.closest_pair, (i, seg, frac))
            return None
        mc = checker.check_motion(
            op, q, resolution=self.resolution, jump_tolerance=self.jump_tolerance, clearance=self.clearance
        )
        self.total += mc.states_checked
        if mc.min_distance is not None and mc.closest_pair is not None and mc.min_distance < self.best.distance:
            self.best = Clearance(mc.min_distance, mc.closest_pair)
        if not mc.ok:
            return self.report(False, i, mc.waypoint_index, mc.parameter, mc.violations, mc.q_violation)
        return None

    def walk(self, q: np.ndarray, st: SceneState) -> PlanCheckReport:
        checker = self.checker
        self.q, self.st = q, st
        checker.set_state(st)
        bad = self._state(None, "start configuration")
        if bad is not None:
            bad.op_index = None
            return bad
        steps = walk(checker.scene, self.plan, start_q=q, start_state=st, checker=checker)
        while True:
            try:
                step = next(steps, None)
            except WalkError as e:  # a reparent of an unknown or fixed frame, unknown motion variables
                msg = str(e.error if e.error is not None else e.message)
                return self.report(False, e.op_index, None, None, [msg], None)
            if step is None:
                return self.report(True, None, None, None, [], None)
            i, op = step.index, step.op
            if isinstance(op, Reparent):
                self.st = step.state_after
                checker.set_state(self.st)
                bad = self._state(i, "after reparent")
            elif isinstance(op, MotionPlan):
                bad = self._motion(i, op)
                if bad is None:
                    # a start header (a leading one-waypoint motion) is where the plan starts, not a motion
                    self.n_motions += 0 if (i == 0 and start_header(self.plan) is not None) else 1
                    self.q = step.q_after
            else:
                bad = None
            if bad is not None:
                return bad


def check_plan(
    scene: SceneModel,
    plan: Plan,
    start: Any = None,
    resolution: float = defaults.CHECK_RESOLUTION,
    jump_tolerance: float = DEFAULT_JUMP_TOLERANCE,
    clearance: str = "waypoints",
    certify: bool = True,
    world: WorldState | None = None,
) -> PlanCheckReport:
    """Check ``plan`` with a fresh :class:`Checker` (see :func:`check_plan_with`)."""
    return check_plan_with(
        Checker(scene),
        plan,
        start=start,
        resolution=resolution,
        jump_tolerance=jump_tolerance,
        clearance=clearance,
        certify=certify,
        world=world,
    )
