"""The checker's compiled kernels, as numba compiles them when a process first calls them (ROS-free).

These are the loops of the bounding-volume prefilter (:mod:`.prefilter`: forward
kinematics, sphere and box tests of the covers) and of the certified walk
(:mod:`.certify`: a motion's polynomial pieces, the per-pair windows).  Callers never
import this module: they take the kernels from :func:`.kernels.load`, which gives the
same functions compiled ahead of time (a plain extension module that ``make setup``
builds from this file, loaded without numba) and falls back to these when there is none.

The tables the kernels read are laid out as :mod:`.kernels` describes (``IT``, ``FT``),
and every array argument is C-contiguous, of the dtype :data:`.kernels.SIGNATURES` names.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["candidates", "candidates_one", "lower_bounds", "poly_q", "run", "walk"]


@njit(cache=True, nogil=True, inline="always")
def _place_spheres(Q, n, IT, FT, R, P, C):  # pragma: no cover - compiled
    """Forward kinematics of row ``n`` of ``Q`` into ``R``/``P`` (joint frames), then the
    world centres of every sphere into ``C``."""
    nj, ns = IT[0], IT[1]
    o_par, o_iq, o_kind, o_sj = IT[6], IT[7], IT[8], IT[9]
    o_ax, o_R0, o_p0, o_sc = IT[18], IT[19], IT[20], IT[21]
    for i in range(3):
        for k in range(3):
            R[0, i, k] = 1.0 if i == k else 0.0
        P[0, i] = 0.0
    for j in range(1, nj):
        par = IT[o_par + j]
        q = Q[n, IT[o_iq + j]]
        ax = FT[o_ax + 3 * j]
        ay = FT[o_ax + 3 * j + 1]
        az = FT[o_ax + 3 * j + 2]
        r0 = o_R0 + 9 * j
        p0 = o_p0 + 3 * j
        if IT[o_kind + j] == 1:
            c = np.cos(q)
            s = np.sin(q)
            t = 1.0 - c
            m00 = c + ax * ax * t
            m01 = ax * ay * t - az * s
            m02 = ax * az * t + ay * s
            m10 = ay * ax * t + az * s
            m11 = c + ay * ay * t
            m12 = ay * az * t - ax * s
            m20 = az * ax * t - ay * s
            m21 = az * ay * t + ax * s
            m22 = c + az * az * t
        else:
            m00, m01, m02, m10, m11, m12, m20, m21, m22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
        for i in range(3):
            # row i of (parent rotation) x (placement rotation)
            a0 = R[par, i, 0] * FT[r0] + R[par, i, 1] * FT[r0 + 3] + R[par, i, 2] * FT[r0 + 6]
            a1 = R[par, i, 0] * FT[r0 + 1] + R[par, i, 1] * FT[r0 + 4] + R[par, i, 2] * FT[r0 + 7]
            a2 = R[par, i, 0] * FT[r0 + 2] + R[par, i, 1] * FT[r0 + 5] + R[par, i, 2] * FT[r0 + 8]
            P[j, i] = P[par, i] + R[par, i, 0] * FT[p0] + R[par, i, 1] * FT[p0 + 1] + R[par, i, 2] * FT[p0 + 2]
            if IT[o_kind + j] == 2:
                P[j, i] += (a0 * ax + a1 * ay + a2 * az) * q
            R[j, i, 0] = a0 * m00 + a1 * m10 + a2 * m20
            R[j, i, 1] = a0 * m01 + a1 * m11 + a2 * m21
            R[j, i, 2] = a0 * m02 + a1 * m12 + a2 * m22
    for si in range(ns):
        j = IT[o_sj + si]
        cx = FT[o_sc + 3 * si]
        cy = FT[o_sc + 3 * si + 1]
        cz = FT[o_sc + 3 * si + 2]
        for i in range(3):
            C[si, i] = R[j, i, 0] * cx + R[j, i, 1] * cy + R[j, i, 2] * cz + P[j, i]


@njit(cache=True, nogil=True, inline="always")
def _box_sq_distance(C, sa, FT, bp, r9, bh):  # pragma: no cover - compiled
    """Squared distance from the centre of sphere ``sa`` to the box at offsets ``bp``
    (centre), ``r9`` (rotation, row-major) and ``bh`` (half sizes) of ``FT``; 0 inside."""
    rx = C[sa, 0] - FT[bp]
    ry = C[sa, 1] - FT[bp + 1]
    rz = C[sa, 2] - FT[bp + 2]
    acc = 0.0
    for k in range(3):
        lk = rx * FT[r9 + k] + ry * FT[r9 + 3 + k] + rz * FT[r9 + 6 + k]
        e = abs(lk) - FT[bh + k]
        if e > 0.0:
            acc += e * e
    return acc


@njit(cache=True, nogil=True, inline="always")
def _box_pair_hit(pk, ca, cb, m, IT, FT, C):  # pragma: no cover - compiled
    """Sphere(s) against a box fixed in the world: the enclosing sphere ``ca`` first, then
    the fine spheres of side a."""
    o_a0, o_a1, o_mem = IT[6 + 7], IT[6 + 8], IT[6 + 11]
    o_r, o_bR, o_bp, o_bh = IT[18 + 4], IT[18 + 5], IT[18 + 6], IT[18 + 7]
    bp = o_bp + 3 * cb
    r9 = o_bR + 9 * cb
    bh = o_bh + 3 * cb
    u = -1
    end = IT[o_a1 + pk]
    first = True
    while True:
        if first:
            sa = ca
        else:
            u += 1
            if u >= end:
                return False
            sa = IT[o_mem + u]
        acc = _box_sq_distance(C, sa, FT, bp, r9, bh)
        t = FT[o_r + sa] + m
        ov = acc <= t * t
        if first:
            if not ov:
                return False
            first = False
            u = IT[o_a0 + pk] - 1
        elif ov:
            return True


@njit(cache=True, nogil=True, inline="always")
def _sphere_pair_hit(pk, ca, cb, m, IT, FT, C):  # pragma: no cover - compiled
    """Two sphere sets: enclosing spheres, then side a's fine spheres against side b's
    enclosing sphere, then against its fine spheres."""
    o_a0, o_a1, o_b0, o_b1, o_mem = IT[6 + 7], IT[6 + 8], IT[6 + 9], IT[6 + 10], IT[6 + 11]
    o_r = IT[18 + 4]
    dx = C[ca, 0] - C[cb, 0]
    dy = C[ca, 1] - C[cb, 1]
    dz = C[ca, 2] - C[cb, 2]
    t = FT[o_r + ca] + FT[o_r + cb] + m
    if dx * dx + dy * dy + dz * dz > t * t:
        return False
    rb = FT[o_r + cb]
    for u in range(IT[o_a0 + pk], IT[o_a1 + pk]):
        sa = IT[o_mem + u]
        ra = FT[o_r + sa]
        dx = C[sa, 0] - C[cb, 0]
        dy = C[sa, 1] - C[cb, 1]
        dz = C[sa, 2] - C[cb, 2]
        t = ra + rb + m
        if dx * dx + dy * dy + dz * dz > t * t:
            continue
        for v in range(IT[o_b0 + pk], IT[o_b1 + pk]):
            sb = IT[o_mem + v]
            dx = C[sa, 0] - C[sb, 0]
            dy = C[sa, 1] - C[sb, 1]
            dz = C[sa, 2] - C[sb, 2]
            t = ra + FT[o_r + sb] + m
            if dx * dx + dy * dy + dz * dz <= t * t:
                return True
    return False


@njit(cache=True, nogil=True)
def run(Q, IT, FT, out, counts, R, P, C, count):  # pragma: no cover - compiled
    """For each row of ``Q``: ``out[n]`` = some pair's covers overlap (stops at
    the first), or with ``count`` every pair's overlaps added to ``counts``."""
    npairs = IT[3]
    o_pk, o_ca, o_cb = IT[6 + 4], IT[6 + 5], IT[6 + 6]
    o_m = IT[18 + 8]
    for n in range(Q.shape[0]):
        _place_spheres(Q, n, IT, FT, R, P, C)
        any_hit = False
        for pk in range(npairs):
            m = FT[o_m + pk]
            ca = IT[o_ca + pk]
            cb = IT[o_cb + pk]
            if IT[o_pk + pk] == 1:
                hit = _box_pair_hit(pk, ca, cb, m, IT, FT, C)
            else:
                hit = _sphere_pair_hit(pk, ca, cb, m, IT, FT, C)
            if hit:
                any_hit = True
                if count:
                    counts[pk] += 1
                else:
                    break
        out[n] = any_hit
    return out


@njit(cache=True, nogil=True)
def lower_bounds(q, IT, FT, out, R, P, C, coarse_above):  # pragma: no cover - compiled
    """For configuration ``q`` ``(1, nq)``: ``out[pk]`` = a lower bound of the distance
    between the two geometries of pair ``pk`` (the covers' separation; negative where
    they overlap).  Where the enclosing spheres are farther apart than
    ``coarse_above`` their separation is the bound, else the fine covers'."""
    npairs = IT[3]
    o_pk, o_ca, o_cb = IT[6 + 4], IT[6 + 5], IT[6 + 6]
    o_a0, o_a1, o_b0, o_b1, o_mem = IT[6 + 7], IT[6 + 8], IT[6 + 9], IT[6 + 10], IT[6 + 11]
    o_r, o_bR, o_bp, o_bh = IT[18 + 4], IT[18 + 5], IT[18 + 6], IT[18 + 7]
    _place_spheres(q, 0, IT, FT, R, P, C)
    for pk in range(npairs):
        ca = IT[o_ca + pk]
        cb = IT[o_cb + pk]
        if IT[o_pk + pk] == 1:
            bp = o_bp + 3 * cb
            r9 = o_bR + 9 * cb
            bh = o_bh + 3 * cb
            best = 1e300
            first = True
            u = IT[o_a0 + pk] - 1
            while True:
                if first:
                    sa = ca
                else:
                    u += 1
                    if u >= IT[o_a1 + pk]:
                        break
                    sa = IT[o_mem + u]
                d = np.sqrt(_box_sq_distance(C, sa, FT, bp, r9, bh)) - FT[o_r + sa]
                if first:
                    first = False
                    if d > coarse_above:
                        best = d
                        break
                elif d < best:
                    best = d
            out[pk] = best
        else:
            dx = C[ca, 0] - C[cb, 0]
            dy = C[ca, 1] - C[cb, 1]
            dz = C[ca, 2] - C[cb, 2]
            d = np.sqrt(dx * dx + dy * dy + dz * dz) - FT[o_r + ca] - FT[o_r + cb]
            if d > coarse_above:
                out[pk] = d
                continue
            best = 1e300
            for u in range(IT[o_a0 + pk], IT[o_a1 + pk]):
                sa = IT[o_mem + u]
                for v in range(IT[o_b0 + pk], IT[o_b1 + pk]):
                    sb = IT[o_mem + v]
                    dx = C[sa, 0] - C[sb, 0]
                    dy = C[sa, 1] - C[sb, 1]
                    dz = C[sa, 2] - C[sb, 2]
                    d = np.sqrt(dx * dx + dy * dy + dz * dz) - FT[o_r + sa] - FT[o_r + sb]
                    if d < best:
                        best = d
            out[pk] = best
    return out


@njit(cache=True, nogil=True)
def poly_q(coef, p, tau, out):  # pragma: no cover - compiled
    """``out`` = the polynomial ``coef[p]`` at ``tau`` (Horner, every coordinate)."""
    nq = coef.shape[2]
    for j in range(nq):
        acc = coef[p, 5, j]
        for i in range(4, -1, -1):
            acc = acc * tau + coef[p, i, j]
        out[j] = acc


@njit(cache=True, nogil=True)
def _advance(p, u, g, keep, D, U, due):  # pragma: no cover - compiled
    """Advance the walk from piece ``p``, offset ``u``, as far as every pair's window
    allows (``g``: guaranteed distances, reduced in place by the travel bound ``D``).
    Returns ``(p, u, found)``: ``found`` with ``due`` marking the pairs whose window
    ends at ``(p, u)``; not found at the end of the motion."""
    P, n = D.shape
    while p < P:
        h = np.inf
        for k in range(n):
            d = D[p, k]
            if d > 0.0:
                w = (g[k] - keep[k]) / d
                if w < h:
                    h = w
        rem = U[p] - u
        if h >= rem:
            for k in range(n):
                g[k] -= D[p, k] * rem
            p += 1
            u = 0.0
            continue
        if h < 0.0:
            h = 0.0
        u += h
        thr = h * (1.0 + 1e-9) + 1e-15
        for k in range(n):
            d = D[p, k]
            if d > 0.0:
                due[k] = (g[k] - keep[k]) / d <= thr
            else:
                due[k] = False
            g[k] -= d * h
        return p, u, True
    return p, 0.0, False


@njit(cache=True, nogil=True)
def walk(
    p, u, g, keep, D, U, due, coef, u0, IT, FT, R, P, C, coarse, lb, q, off, exact_below, floor, kf, clear, best, count
):  # pragma: no cover - compiled
    """The walk's inner loop: advance to the next window end, evaluate the covers there and
    go on while the sphere bounds suffice.  Returns ``(p, u, status)``: status 0 at the end of
    the motion; 1 where a due pair's sphere bound is below ``exact_below`` (``q`` holds the
    configuration, ``lb`` the bounds with ``off`` added, ``due`` the pairs).  ``best``:
    (lowest proven distance of a ``clear`` pair, its index, piece, u) so far; ``count[0]``
    counts evaluations."""
    n = g.shape[0]
    while True:
        p, u, found = _advance(p, u, g, keep, D, U, due)
        if not found:
            return p, u, 0
        for k in range(n):
            if due[k] and clear[k] and g[k] < best[0]:
                best[0] = g[k]
                best[1] = k
                best[2] = p
                best[3] = u
        poly_q(coef, p, u0[p] + u, q[0])
        lower_bounds(q, IT, FT, lb, R, P, C, coarse)
        count[0] += 1
        need = False
        for k in range(n):
            if due[k] and lb[k] < exact_below:
                need = True
            lb[k] += off[k]
        if need:
            return p, u, 1
        for k in range(n):
            if due[k]:
                g[k] = lb[k]
                keep[k] = max(0.5 * floor, kf * lb[k])
            elif lb[k] > g[k]:
                g[k] = lb[k]


@njit(cache=True, nogil=True, inline="always")
def _world_box_hit(pk, ca, cb, m, IT, FT, C, lim, o_ext):  # pragma: no cover - compiled
    """:func:`_box_pair_hit` behind a cheaper test: the enclosing sphere ``ca`` against the
    world-axis bounds of box ``cb`` (its half extents along the world axes at ``o_ext`` of
    ``lim``), which contain the box."""
    bp = IT[18 + 6] + 3 * cb
    r = FT[IT[18 + 4] + ca] + m
    e = o_ext + 3 * cb
    for i in range(3):
        d = C[ca, i] - FT[bp + i]
        t = lim[e + i] + r
        if d > t or d < -t:
            return False
    return _box_pair_hit(pk, ca, cb, m, IT, FT, C)


@njit(cache=True, nogil=True, inline="always")
def _candidates_row(Q, n, IT, FT, lim, keys, R, P, C, cand, at):  # pragma: no cover - compiled
    """Row ``n`` of ``Q``: -1 where a coordinate is outside ``[lim[:nq], lim[nq:2 nq]]``, else
    the number of pairs whose covers overlap, their keys (``keys[pair]``, the filter's order)
    written to ``cand`` from ``at`` on.  ``lim`` holds the lower limits, the upper limits,
    then the half extents along the world axes of each box fixed in the world (3 per box,
    the order of ``IT``'s boxes); what follows is not read here."""
    nq = Q.shape[1]
    for i in range(nq):
        x = Q[n, i]
        if x < lim[i] or x > lim[nq + i]:
            return -1
    npairs = IT[3]
    if npairs == 0:
        return 0
    o_pk, o_ca, o_cb = IT[6 + 4], IT[6 + 5], IT[6 + 6]
    o_m = IT[18 + 8]
    _place_spheres(Q, n, IT, FT, R, P, C)
    c = 0
    for pk in range(npairs):
        m = FT[o_m + pk]
        ca = IT[o_ca + pk]
        cb = IT[o_cb + pk]
        if IT[o_pk + pk] == 1:
            hit = _world_box_hit(pk, ca, cb, m, IT, FT, C, lim, 2 * nq)
        else:
            hit = _sphere_pair_hit(pk, ca, cb, m, IT, FT, C)
        if hit:
            cand[at + c] = keys[pk]
            c += 1
    return c


@njit(cache=True, nogil=True, inline="always")
def _scratch(IT, X):  # pragma: no cover - compiled
    """The scratch arrays ``(R, P, C)`` (joint rotations, joint positions, sphere centres) that
    follow the limits and box extents in ``X`` (see :func:`candidates_one`)."""
    nj, ns, nb, nq = IT[0], IT[1], IT[2], IT[5]
    o = 2 * nq + 3 * nb
    R = X[o : o + 9 * nj].reshape((nj, 3, 3))
    o += 9 * nj
    P = X[o : o + 3 * nj].reshape((nj, 3))
    o += 3 * nj
    C = X[o : o + 3 * max(1, ns)].reshape((max(1, ns), 3))
    return R, P, C


@njit(cache=True, nogil=True)
def candidates_one(q, IT, FT, X, K):  # pragma: no cover - compiled
    """One configuration ``q`` ``(nq,)``: -1 outside the limits, else how many pairs' covers
    overlap (the pairs only the exact check can decide; 0: no pair can collide), their keys
    written after the keys in ``K``.  ``X``: the limits and box extents of
    :func:`_candidates_row`, then room for the scratch arrays (:func:`_scratch`); ``K``: each
    pair's key, then room for one key per pair."""
    R, P, C = _scratch(IT, X)
    npairs = IT[3]
    return _candidates_row(q.reshape((1, q.shape[0])), 0, IT, FT, X, K[:npairs], R, P, C, K, npairs)


@njit(cache=True, nogil=True)
def candidates(Q, IT, FT, X, K, cand, count):  # pragma: no cover - compiled
    """:func:`candidates_one` for every row of ``Q``: ``count[n]`` for row ``n`` (-1 outside
    the limits), the rows' pair keys one after the other in ``cand`` (room for
    ``Q.shape[0] * n_pairs``).  Returns how many were written."""
    R, P, C = _scratch(IT, X)
    keys = K[: IT[3]]
    at = 0
    for n in range(Q.shape[0]):
        c = _candidates_row(Q, n, IT, FT, X, keys, R, P, C, cand, at)
        count[n] = c
        if c > 0:
            at += c
    return at
