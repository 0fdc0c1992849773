"""Continuous joints: one angle per joint outside, Pinocchio's (cos, sin) only at its boundary.

A URDF ``continuous`` joint (a revolute joint without limits) is, in Pinocchio, a
*revolute unbounded* joint (``JointModelRUBX/RUBY/RUBZ``,
``JointModelRevoluteUnboundedUnaligned``) with two configuration entries, ``(cos q, sin q)``,
and one velocity entry: its model has ``nq != nv``.  Everything this project exchanges
(plan files' ``p`` lines, ``JointState`` and ``JointTrajectory`` messages, the world, the
timing's per-joint limits, the certifier's ``|dq|`` bounds) has one number per joint, and
for a continuous joint that number is its angle, unbounded (what ros2_control's
``joint_trajectory_controller`` and TMKit mean by a position).

So a scene's Pinocchio model (:func:`angle_model`) replaces every revolute unbounded joint by
the revolute joint about the same axis with no position limits (``-inf``/``inf``): its
forward kinematics at angle ``q`` are those of the URDF's model at ``(cos q, sin q)``, and
the model has ``nq == nv ==`` the number of joints.  Differences and interpolation between
configurations are then the straight way in angle, the motion a controller streams; a
planner that wants the shortest way picks its goal within half a turn of the start
(:func:`nearest_turn`).  :func:`to_pinocchio` and :func:`from_pinocchio` convert to and from
the configuration vector of the URDF's own Pinocchio model (for code that holds one),
and :func:`unwrap` turns wrapped angles (a recording of ``atan2`` values) back into a
continuous path.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

__all__ = [
    "SAMPLE_HALF_RANGE",
    "angle_model",
    "continuous_mask",
    "from_pinocchio",
    "is_unbounded",
    "nearest_turn",
    "to_pinocchio",
    "unwrap",
]

#: Half the interval (rad) random samples of a continuous joint are drawn from (one turn).
SAMPLE_HALF_RANGE = math.pi

_UNBOUNDED = {
    "JointModelRUBX": pin.JointModelRX,
    "JointModelRUBY": pin.JointModelRY,
    "JointModelRUBZ": pin.JointModelRZ,
}


def is_unbounded(jm) -> bool:
    """True for a Pinocchio revolute unbounded joint model (a URDF ``continuous`` joint)."""
    return jm.shortname() in _UNBOUNDED or jm.shortname() == "JointModelRevoluteUnboundedUnaligned"


def _bounded(jm):
    name = jm.shortname()
    if name in _UNBOUNDED:
        return _UNBOUNDED[name]()
    return pin.JointModelRevoluteUnaligned(np.asarray(jm.extract().axis, dtype=np.float64).copy())


def angle_model(model: pin.Model) -> tuple[pin.Model, np.ndarray]:
    """``model`` with its continuous joints as unlimited revolute joints, and which joints they are.

    Returns ``(angle_model, mask)``: ``mask[k]`` is True when joint ``k`` (configuration index
    of the new model, one per joint) is continuous.  A model without continuous joints is
    returned as it is.  Joint and frame indices, names, placements, inertias and the
    velocity-sized limits are those of ``model``; the continuous joints' position limits are
    ``-inf``/``inf``.  (Reference configurations, which URDFs do not carry, are not copied.)
    """
    if not any(is_unbounded(model.joints[j]) for j in range(1, model.njoints)):
        return model, np.zeros(model.nq, dtype=bool)
    out = pin.Model()
    out.name = model.name
    out.gravity = model.gravity
    mask = np.zeros(model.nv, dtype=bool)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        iq, nq, iv, nv = jm.idx_q, jm.nq, jm.idx_v, jm.nv
        unbounded = is_unbounded(jm)
        if unbounded:
            new = _bounded(jm)
            lo, hi = np.array([-np.inf]), np.array([np.inf])
            margin = np.zeros(1)
            mask[iv] = True
        else:
            new = jm
            lo = np.array(model.lowerPositionLimit[iq : iq + nq])
            hi = np.array(model.upperPositionLimit[iq : iq + nq])
            margin = np.array(model.positionLimitMargin[iq : iq + nq])
        v = slice(iv, iv + nv)
        jid = out.addJoint(
            int(model.parents[j]),
            new,
            model.jointPlacements[j],
            model.names[j],
            np.array(model.lowerEffortLimit[v]),
            np.array(model.upperEffortLimit[v]),
            np.array(model.lowerVelocityLimit[v]),
            np.array(model.upperVelocityLimit[v]),
            lo,
            hi,
            margin,
            np.array(model.lowerDryFrictionLimit[v]),
            np.array(model.upperDryFrictionLimit[v]),
            np.array(model.damping[v]),
        )
        if jid != j:  # joints are added in the model's own (depth-first) order
            raise ValueError(f"cannot rebuild the model: joint {model.names[j]!r} got index {jid}, not {j}")
        out.inertias[j] = model.inertias[j]
    for f in list(model.frames)[1:]:
        out.addFrame(pin.Frame(f), False)
    out.armature = np.array(model.armature)
    out.rotorInertia = np.array(model.rotorInertia)
    out.rotorGearRatio = np.array(model.rotorGearRatio)
    return out, mask


def continuous_mask(model: pin.Model) -> np.ndarray:
    """``(nv,)``: True at the velocity index of every continuous joint of a URDF's model."""
    mask = np.zeros(model.nv, dtype=bool)
    for j in range(1, model.njoints):
        if is_unbounded(model.joints[j]):
            mask[model.joints[j].idx_v] = True
    return mask


def to_pinocchio(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """The configuration vector ``(..., model.nq)`` of the URDF's model ``model`` for
    per-joint values ``q`` ``(..., model.nv)``: ``(cos, sin)`` of a continuous joint's angle."""
    a = np.asarray(q, dtype=np.float64)
    if a.shape[-1] != model.nv:
        raise ValueError(f"{model.nv} joint values needed, got {a.shape[-1]}")
    out = np.empty((*a.shape[:-1], model.nq))
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if is_unbounded(jm):
            out[..., jm.idx_q] = np.cos(a[..., jm.idx_v])
            out[..., jm.idx_q + 1] = np.sin(a[..., jm.idx_v])
        else:
            out[..., jm.idx_q : jm.idx_q + jm.nq] = a[..., jm.idx_v : jm.idx_v + jm.nv]
    return out


def from_pinocchio(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Per-joint values ``(..., model.nv)`` of configuration vectors of the URDF's model:
    a continuous joint's angle is ``atan2(sin, cos)``, in ``(-pi, pi]`` (see :func:`unwrap`)."""
    a = np.asarray(q, dtype=np.float64)
    if a.shape[-1] != model.nq:
        raise ValueError(f"{model.nq} configuration entries needed, got {a.shape[-1]}")
    out = np.empty((*a.shape[:-1], model.nv))
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if is_unbounded(jm):
            out[..., jm.idx_v] = np.arctan2(a[..., jm.idx_q + 1], a[..., jm.idx_q])
        else:
            out[..., jm.idx_v : jm.idx_v + jm.nv] = a[..., jm.idx_q : jm.idx_q + jm.nq]
    return out


def nearest_turn(q: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``q`` with each continuous joint (``mask``) moved by whole turns to within half a turn
    of ``ref``: the same pose, reached from ``ref`` the shortest way.  Returns a new array."""
    out = np.array(q, dtype=np.float64)
    if mask.any():
        r = np.broadcast_to(np.asarray(ref, dtype=np.float64), out.shape)
        d = out[..., mask] - r[..., mask]
        out[..., mask] -= 2.0 * math.pi * np.round(d / (2.0 * math.pi))
    return out


def unwrap(path: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Rows of ``path`` ``(n, joints)`` with the continuous joints (``mask``) unwrapped: each
    step of such a joint is the shortest way (at most half a turn), starting from the first
    row's angle.  Returns a new array."""
    out = np.array(path, dtype=np.float64)
    if mask.any() and out.shape[0] > 1:
        out[:, mask] = np.unwrap(out[:, mask], axis=0)
    return out
