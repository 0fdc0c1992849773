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

__all__ = ["candidates", "candidates_one", "lower_bounds", "poly_q", "run", "walk", "walk_near"]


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
def _near_window(k, p, u, g, keep, D, A, g0, ap, au, Bq):  # pragma: no cover - compiled
    """How far (in u, from ``u``) pair ``k``'s window reaches on piece ``p``: the later of
    the end of its static bound (``g`` falling by ``D`` per unit) and of its bound from
    where it was last evaluated on this piece (``g0`` falling by ``A x + Bq x^2 / 2``)."""
    d = D[p, k]
    w = (g[k] - keep[k]) / d
    if ap[k] == p:
        room = g0[k] - keep[k]
        a = A[k]
        b = Bq[p, k]
        if room <= 0.0:
            x = 0.0
        elif b > 0.0:
            x = 2.0 * room / (a + np.sqrt(a * a + 2.0 * b * room))
        elif a > 0.0:
            x = room / a
        else:
            x = np.inf
        wd = au[k] + x - u
        if wd > w:
            w = wd
    return w


@njit(cache=True, nogil=True, inline="always")
def _near_guaranteed(k, p, u, gs, g0, ap, au, A, Bq):  # pragma: no cover - compiled
    """Pair ``k``'s guaranteed distance at ``u`` of piece ``p``: the static one ``gs`` or, from
    its last evaluation on this piece, ``g0 - A x - Bq x^2 / 2``, whichever is larger."""
    if ap[k] == p:
        x = u - au[k]
        gd = g0[k] - A[k] * x - 0.5 * Bq[p, k] * x * x
        if gd > gs:
            return gd
    return gs


@njit(cache=True, nogil=True, inline="always")
def _near_advance(p, u, g, keep, D, U, due, A, g0, ap, au, Bq):  # pragma: no cover - compiled
    """:func:`_advance` with :func:`_near_window`'s windows; returns ``(p, u, found)``."""
    n = g.shape[0]
    NP = D.shape[0]
    while p < NP:
        h = np.inf
        for k in range(n):
            if D[p, k] > 0.0:
                w = _near_window(k, p, u, g, keep, D, A, g0, ap, au, Bq)
                if w < h:
                    h = w
        rem = U[p] - u
        if h >= rem:
            for k in range(n):
                gs = g[k] - D[p, k] * rem
                g[k] = _near_guaranteed(k, p, U[p], gs, g0, ap, au, A, Bq)
            p += 1
            u = 0.0
            continue
        if h < 0.0:
            h = 0.0
        thr = h * (1.0 + 1e-9) + 1e-15
        for k in range(n):
            if D[p, k] > 0.0:
                due[k] = _near_window(k, p, u, g, keep, D, A, g0, ap, au, Bq) <= thr
            else:
                due[k] = False
        u += h
        for k in range(n):
            gs = g[k] - D[p, k] * h
            g[k] = _near_guaranteed(k, p, u, gs, g0, ap, au, A, Bq)
        return p, u, True
    return p, 0.0, False


@njit(cache=True, nogil=True, inline="always")
def _near_rate(k, p, n, Ds, rate, DI, FT, o_ax, o_r, R, P, C):  # pragma: no cover - compiled
    """Pair ``k``'s travel rate at the configuration the spheres ``C`` and joints ``R``, ``P``
    were placed at: ``Ds[p, k]`` plus each ``DI`` entry's joint rate times the largest
    distance of its spheres from the joint's axis."""
    a = Ds[p, k]
    for e in range(DI[k], DI[k + 1]):
        b0 = n + 1 + 4 * e
        j = DI[b0]
        rt = rate[p, DI[b0 + 1]]
        if rt == 0.0:
            continue
        ax = FT[o_ax + 3 * j]
        ay = FT[o_ax + 3 * j + 1]
        az = FT[o_ax + 3 * j + 2]
        wx = R[j, 0, 0] * ax + R[j, 0, 1] * ay + R[j, 0, 2] * az
        wy = R[j, 1, 0] * ax + R[j, 1, 1] * ay + R[j, 1, 2] * az
        wz = R[j, 2, 0] * ax + R[j, 2, 1] * ay + R[j, 2, 2] * az
        wn = np.sqrt(wx * wx + wy * wy + wz * wz)
        rmax = 0.0
        for s in range(DI[b0 + 2], DI[b0 + 3]):
            dx = C[s, 0] - P[j, 0]
            dy = C[s, 1] - P[j, 1]
            dz = C[s, 2] - P[j, 2]
            cx = dy * wz - dz * wy
            cy = dz * wx - dx * wz
            cz = dx * wy - dy * wx
            r = np.sqrt(cx * cx + cy * cy + cz * cz) / wn + FT[o_r + s]
            if r > rmax:
                rmax = r
        a += rt * rmax
    return a


@njit(cache=True, nogil=True)
def walk_near(
    p,
    u,
    g,
    keep,
    D,
    U,
    due,
    coef,
    u0,
    IT,
    FT,
    R,
    P,
    C,
    coarse,
    lb,
    q,
    off,
    exact_below,
    floor,
    kf,
    clear,
    best,
    count,
    Ds,
    rate,
    Bq,
    DI,
    A,
    g0,
    ap,
    au,
):  # pragma: no cover - compiled
    """:func:`walk` with a second, configuration-dependent travel bound per pair.  Where a
    pair is evaluated (piece ``p``, ``u``), its travel from there on the piece is at most
    ``A x + Bq[p] x^2 / 2``: ``A`` = ``Ds[p]`` (its own joints' and prismatic joints' static
    rates) plus, for each entry of ``DI`` (a revolute joint ``j`` up the chain, its
    coordinate, the body's spheres), the joint's rate times the largest distance of those
    spheres from the joint's axis *there*; that distance grows by at most the travel the
    joints between ``j`` and the body allow (``Bq``).  ``DI``: ``n + 1`` offsets, then
    entries ``(j, iq, s0, s1)``.  Each window ends at the later of the two bounds' ends.
    Python sets ``g0`` of the pairs it measures exactly (status 1)."""
    n = g.shape[0]
    o_ax, o_r = IT[18], IT[18 + 4]
    while True:
        p, u, found = _near_advance(p, u, g, keep, D, U, due, A, g0, ap, au, Bq)
        if not found:
            return p, 0.0, 0
        for k in range(n):
            if due[k] and clear[k] and g[k] < best[0]:
                best[0] = g[k]
                best[1] = k
                best[2] = p
                best[3] = u
        poly_q(coef, p, u0[p] + u, q[0])
        lower_bounds(q, IT, FT, lb, R, P, C, coarse)
        count[0] += 1
        # the due pairs' configuration-dependent rates here (C, R, P: the spheres and joints at q)
        for k in range(n):
            if due[k]:
                A[k] = _near_rate(k, p, n, Ds, rate, DI, FT, o_ax, o_r, R, P, C)
                ap[k] = p
                au[k] = u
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
                g0[k] = lb[k]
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
