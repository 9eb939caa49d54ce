"""Numba kernels of the nodes-to-surface contact: bucket grid, projection, penalty forces.

Arrays only (no objects cross into jitted code). A master segment is a row of ``fnodes``
((nf, nn) int32, nn = 3 triangles or 4 bilinear quads in cyclic order, outward right-hand
normal) into the replicated surface-node positions ``xs`` ((ns, 3) float64).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fenics_sph._numba_cache import HELPER_OPTIONS, KERNEL_OPTIONS, jit_variants, numpy_twin


# NumPy twins of the small passes, for surfaces and slaves of fewer than numpy_max() rows
def _facet_boxes_np(xs, fnodes, pad, lo, hi):
    if fnodes.shape[0] == 0:
        return
    corners = xs[fnodes]  # (nf, nn, 3)
    lo[:] = corners.min(axis=1) - pad
    hi[:] = corners.max(axis=1) + pad


def _max_displacement_np(xs, xs0):
    d = xs - xs0
    d2 = np.sum(d * d, axis=1)
    return math.sqrt(np.max(d2[~np.isnan(d2)], initial=0.0))  # a NaN row left out, as max()


def _scatter_reactions_np(cfac, cw, cforce, fnodes, rs):
    rs[:] = 0.0
    hit = np.flatnonzero(cfac >= 0)
    nn = fnodes.shape[1]
    nodes = fnodes[cfac[hit]].reshape(-1)  # particle by particle, corner by corner
    vals = (cw[hit, :nn, None] * cforce[hit, None, :]).reshape(-1, 3)
    np.subtract.at(rs, nodes, vals)  # in that order: the kernel's sums, term by term


@numpy_twin(_facet_boxes_np)
@numba.njit(**KERNEL_OPTIONS)
def facet_boxes(xs, fnodes, pad, lo, hi):  # pragma: no cover - jitted
    """Axis-aligned boxes (nf, 3) of the segments, grown by ``pad`` on every side."""
    nf, nn = fnodes.shape
    for f in range(nf):
        for c in range(3):
            a = math.inf
            b = -math.inf
            for k in range(nn):
                val = xs[fnodes[f, k], c]
                a = min(a, val)
                b = max(b, val)
            lo[f, c] = a - pad
            hi[f, c] = b + pad


@numba.njit(**KERNEL_OPTIONS)
def build_grid(lo, hi, origin, h, dims):  # pragma: no cover - jitted
    """CSR bucket grid: ``start`` (ncell + 1,) and ``items``: the boxes overlapping each cell."""
    nf = lo.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    count = np.zeros(ncell + 1, dtype=np.int64)
    for sweep in range(2):
        if sweep == 1:
            for i in range(ncell):
                count[i + 1] += count[i]
            items = np.empty(count[ncell], dtype=np.int32)
            fill = count[:ncell].copy()
        for f in range(nf):
            i0 = np.empty(3, dtype=np.int64)
            i1 = np.empty(3, dtype=np.int64)
            for c in range(3):
                i0[c] = max(0, min(dims[c] - 1, math.floor((lo[f, c] - origin[c]) / h)))
                i1[c] = max(0, min(dims[c] - 1, math.floor((hi[f, c] - origin[c]) / h)))
            for a in range(i0[0], i1[0] + 1):
                for b in range(i0[1], i1[1] + 1):
                    for e in range(i0[2], i1[2] + 1):
                        cell = (a * dims[1] + b) * dims[2] + e
                        if sweep == 0:
                            count[cell + 1] += 1
                        else:
                            items[fill[cell]] = f
                            fill[cell] += 1
    return count, items


@numpy_twin(_max_displacement_np)
@numba.njit(**KERNEL_OPTIONS)
def max_displacement(xs, xs0):  # pragma: no cover - jitted
    """max_i |xs_i - xs0_i|."""
    d2 = 0.0
    for i in range(xs.shape[0]):
        s = 0.0
        for c in range(3):
            s += (xs[i, c] - xs0[i, c]) ** 2
        d2 = max(d2, s)
    return math.sqrt(d2)


@numba.njit(**HELPER_OPTIONS)
def _segment(p0, p1, p2, a0, a1, a2, b0, b1, b2):  # pragma: no cover - jitted
    """Parameter s in [0, 1] of the point of segment ab closest to p, and the squared distance."""
    ab0 = b0 - a0
    ab1 = b1 - a1
    ab2 = b2 - a2
    den = ab0 * ab0 + ab1 * ab1 + ab2 * ab2
    s = ((p0 - a0) * ab0 + (p1 - a1) * ab1 + (p2 - a2) * ab2) / den
    s = min(1.0, max(0.0, s))
    e0 = a0 + s * ab0 - p0
    e1 = a1 + s * ab1 - p1
    e2 = a2 + s * ab2 - p2
    return s, e0**2 + e1**2 + e2**2


@numba.njit(**HELPER_OPTIONS)
def _bilinear(c0, c1, c2, c3, xi, eta):  # pragma: no cover - jitted
    """One coordinate of the bilinear quad map at (xi, eta), and its derivatives along xi, eta.

    Corners (-1, -1), (1, -1), (1, 1), (-1, 1); the sums in corner order (the operations of the
    loop over corners this replaces, to the bit).
    """
    m = 1.0 - xi
    p = 1.0 + xi
    n = 1.0 - eta
    q = 1.0 + eta
    x = 0.25 * m * n * c0 + 0.25 * p * n * c1 + 0.25 * p * q * c2 + 0.25 * m * q * c3
    t1 = -0.25 * n * c0 + 0.25 * n * c1 + 0.25 * q * c2 + -0.25 * q * c3
    t2 = -0.25 * m * c0 + -0.25 * p * c1 + 0.25 * p * c2 + 0.25 * m * c3
    return x, t1, t2


@numba.njit(**HELPER_OPTIONS)
def _tangent_solve(u0, u1, u2, v0, v1, v2, r0, r1, r2):  # pragma: no cover - jitted
    """(a, b) minimising |r - a u - b v|: the 2 x 2 normal equations of the tangents u, v."""
    a11 = u0 * u0 + u1 * u1 + u2 * u2
    a12 = u0 * v0 + u1 * v1 + u2 * v2
    a22 = v0 * v0 + v1 * v1 + v2 * v2
    b1 = u0 * r0 + u1 * r1 + u2 * r2
    b2 = v0 * r0 + v1 * r1 + v2 * r2
    det = a11 * a22 - a12 * a12
    return (a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det


@numba.njit(**HELPER_OPTIONS)
def project(p, xs, fnodes, f, w, cp, nrm):  # pragma: no cover - jitted
    """Closest point of segment ``f`` to ``p``; returns (squared distance, interior flag).

    Fills the shape-function weights ``w`` (4,), the point ``cp`` (3,) and the unit outward
    normal ``nrm`` (3,) at the point. Quads: Gauss-Newton on the bilinear map from the centre;
    when the minimiser lies outside the square, the closest point of the four (straight) edges.
    Exact for planar segments; triangles: the plane projection or the closest edge point.
    """
    p0 = p[0]
    p1 = p[1]
    p2 = p[2]
    n0 = fnodes[f, 0]
    n1 = fnodes[f, 1]
    n2 = fnodes[f, 2]
    ax = xs[n0, 0]
    ay = xs[n0, 1]
    az = xs[n0, 2]
    bx = xs[n1, 0]
    by = xs[n1, 1]
    bz = xs[n1, 2]
    cx = xs[n2, 0]
    cy = xs[n2, 1]
    cz = xs[n2, 2]
    inside = True
    if fnodes.shape[1] == 4:
        n3 = fnodes[f, 3]
        dx = xs[n3, 0]
        dy = xs[n3, 1]
        dz = xs[n3, 2]
        xi = 0.0
        eta = 0.0
        for _it in range(6):
            x0, u0, v0 = _bilinear(ax, bx, cx, dx, xi, eta)
            x1, u1, v1 = _bilinear(ay, by, cy, dy, xi, eta)
            x2, u2, v2 = _bilinear(az, bz, cz, dz, xi, eta)
            dxi, deta = _tangent_solve(u0, u1, u2, v0, v1, v2, p0 - x0, p1 - x1, p2 - x2)
            xi += dxi
            eta += deta
            if abs(dxi) + abs(deta) < 1e-14 or abs(xi) > 4.0 or abs(eta) > 4.0:
                break
        if not (abs(xi) <= 1.0 and abs(eta) <= 1.0):
            inside = False
            # the closest point of the four edges, corners (-1,-1), (1,-1), (1,1), (-1,1)
            s, best = _segment(p0, p1, p2, ax, ay, az, bx, by, bz)
            xi = -1.0 + 2.0 * s
            eta = -1.0
            s, d2 = _segment(p0, p1, p2, bx, by, bz, cx, cy, cz)
            if d2 < best:
                best = d2
                xi = 1.0
                eta = -1.0 + 2.0 * s
            s, d2 = _segment(p0, p1, p2, cx, cy, cz, dx, dy, dz)
            if d2 < best:
                best = d2
                xi = 1.0 - 2.0 * s
                eta = 1.0
            s, d2 = _segment(p0, p1, p2, dx, dy, dz, ax, ay, az)
            if d2 < best:
                xi = -1.0
                eta = 1.0 - 2.0 * s
        w[0] = 0.25 * (1.0 - xi) * (1.0 - eta)
        w[1] = 0.25 * (1.0 + xi) * (1.0 - eta)
        w[2] = 0.25 * (1.0 + xi) * (1.0 + eta)
        w[3] = 0.25 * (1.0 - xi) * (1.0 + eta)
        x0, u0, v0 = _bilinear(ax, bx, cx, dx, xi, eta)
        x1, u1, v1 = _bilinear(ay, by, cy, dy, xi, eta)
        x2, u2, v2 = _bilinear(az, bz, cz, dz, xi, eta)
    else:
        u0 = bx - ax
        u1 = by - ay
        u2 = bz - az
        v0 = cx - ax
        v1 = cy - ay
        v2 = cz - az
        r, s = _tangent_solve(u0, u1, u2, v0, v1, v2, p0 - ax, p1 - ay, p2 - az)
        if not (r >= 0.0 and s >= 0.0 and r + s <= 1.0):
            inside = False
            # edges a-b (r = u, s = 0), b-c (r = 1 - u, s = u), c-a (r = 0, s = 1 - u)
            e, best = _segment(p0, p1, p2, ax, ay, az, bx, by, bz)
            r = e
            s = 0.0
            e, d2 = _segment(p0, p1, p2, bx, by, bz, cx, cy, cz)
            if d2 < best:
                best = d2
                r = 1.0 - e
                s = e
            e, d2 = _segment(p0, p1, p2, cx, cy, cz, ax, ay, az)
            if d2 < best:
                r = 0.0
                s = 1.0 - e
        w[0] = 1.0 - r - s
        w[1] = r
        w[2] = s
        w[3] = 0.0
        x0 = w[0] * ax + r * bx + s * cx
        x1 = w[0] * ay + r * by + s * cy
        x2 = w[0] * az + r * bz + s * cz
    cp[0] = x0
    cp[1] = x1
    cp[2] = x2
    d2 = (p0 - x0) ** 2 + (p1 - x1) ** 2 + (p2 - x2) ** 2
    m0 = u1 * v2 - u2 * v1
    m1 = u2 * v0 - u0 * v2
    m2 = u0 * v1 - u1 * v0
    nl = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
    nrm[0] = m0 / nl
    nrm[1] = m1 / nl
    nrm[2] = m2 / nl
    return d2, inside


@numba.njit(**HELPER_OPTIONS)
def _nearest(p, xs, fnodes, lo, hi, start, items, origin, h, dims, radius, w, cp, nrm):
    """Nearest segment within ``radius`` among the grid candidates of p (boxes lo, hi), or -1.

    Returns (segment, squared distance, interior flag). Segments equally near (to round-off)
    share their closest point, an edge or a vertex; the tie goes to a segment the point
    projects into, then to the one whose outward normal it lies farthest in front of (largest
    ``(p - cp) . n``), then to the lower index (the same segment on every rank). Beside a convex
    edge the point is outside the body exactly when it is in front of at least one of the
    faces there, so the largest of their signed plane distances has the sign of the point's
    signed distance to the surface; at an acute edge (a sheared brick) the other face's can be
    negative for a point outside, and counting it as a penetration would give a particle near
    the edge a full-thickness penetration out of nothing.
    """
    cell = 0
    for c in range(3):
        i = math.floor((p[c] - origin[c]) / h)
        if i < 0 or i >= dims[c]:
            return -1, math.inf, False
        cell = cell * dims[c] + i
    best = radius * radius
    fbest = -1
    inside_best = False
    s_best = -math.inf
    wt = np.empty(4)
    ct = np.empty(3)
    nt = np.empty(3)
    for q in range(start[cell], start[cell + 1]):
        f = items[q]
        if (p[0] < lo[f, 0] or p[0] > hi[f, 0] or p[1] < lo[f, 1] or p[1] > hi[f, 1]
                or p[2] < lo[f, 2] or p[2] > hi[f, 2]):  # fmt: skip
            continue
        d2, inside = project(p, xs, fnodes, f, wt, ct, nt)
        s = (p[0] - ct[0]) * nt[0] + (p[1] - ct[1]) * nt[1] + (p[2] - ct[2]) * nt[2]
        tol = 1e-12 * best
        take = d2 < best - tol
        if not take and d2 <= best + tol and fbest >= 0:
            if inside != inside_best:
                take = inside
            elif inside:
                take = f < fbest
            else:
                stol = 1e-12 * math.sqrt(best)
                take = s > s_best + stol or (s >= s_best - stol and f < fbest)
        if take:
            best = d2
            fbest = f
            inside_best = inside
            s_best = s
            for k in range(4):
                w[k] = wt[k]
            for c in range(3):
                cp[c] = ct[c]
                nrm[c] = nt[c]
    return fbest, best, inside_best


@jit_variants()
def nearest_all(
    points, xs, fnodes, lo, hi, start, items, origin, h, dims, radius, fac, dist, w, cp, nrm
):
    """Nearest segment (or -1) and distance of every point (grid search); arrays per point."""
    for i in numba.prange(points.shape[0]):
        f, d2, _ = _nearest(points[i], xs, fnodes, lo, hi, start, items, origin, h, dims, radius,
                            w[i], cp[i], nrm[i])  # fmt: skip
        fac[i] = f
        dist[i] = math.sqrt(d2) if f >= 0 else math.inf


@jit_variants()
def nearest_brute(points, xs, fnodes, fac, dist):
    """Nearest segment of every point over all segments (the oracle of the grid search)."""
    nf = fnodes.shape[0]
    for i in numba.prange(points.shape[0]):
        wt = np.empty(4)
        ct = np.empty(3)
        nt = np.empty(3)
        best = math.inf
        fb = -1
        for f in range(nf):
            d2, _ = project(points[i], xs, fnodes, f, wt, ct, nt)
            if d2 < best:
                best = d2
                fb = f
        fac[i] = fb
        dist[i] = math.sqrt(best)


@jit_variants()
def contact_forces(
    xp, vp, mp, act, thick, fp, xs, vs, fnodes, kseg, kslave, mseg, msum, mnode, soft,
    sofscl_dt2, lo, hi, start, items, origin, h, dims, vdc, fs, fd, dc, dt, ft, d0, init,
    fresh, prevseg, cfac, cw, cforce, cfel, estore, ediss, omega2, pen,
):  # fmt: skip  # pragma: no cover - jitted
    """Penalty forces on the slave particles (gather form: each particle writes its own rows).

    Gap ``g = dist - t_i`` with ``dist`` the signed distance along the segment normal at the
    closest point (beside the segment: the distance to the closest edge point, signed by the
    side of the segment's plane the point is on, the tie-break of ``_nearest`` making that the
    outer side wherever a face in front of it meets the edge), penetration
    ``d = -g - d0_i > 0`` with ``d0_i`` the initial penetration still left (``init``: set it
    from this pass; it only shrinks, LS-DYNA IGNORE = 1; likewise on a segment that erosion has
    just exposed, ``fresh[f]``, for a particle that was not on it: ``prevseg[i] != f``); normal
    force
    ``F_n = max(k d - c v_n, 0)`` with ``c = 2 VDC sqrt(k m*)``; Coulomb friction by an elastic
    tangential spring (stiffness k) capped at ``mu F_n``, ``mu = FD + (FS - FD) exp(-DC |v_t|)``.

    Stiffness (``soft``): 0 ``k = min(kseg_f, kslave_i)``; 1 ``max(that, sofscl_dt2
    m_i mseg_f / (m_i + mseg_f))``; 2 ``sofscl_dt2 m_i msum_f / (m_i + msum_f)``
    (``sofscl_dt2`` already holds the scale over dt^2). Outputs per particle: segment ``cfac``
    (-1 none), weights ``cw`` (n, 4), the force on the particle ``cforce`` (n, 3), its elastic
    part ``k d n`` ``cfel`` (n, 3), stored energy ``estore`` = k d^2 / 2,
    dissipated power times dt ``ediss``, ``omega2`` = k (1/m_p + 1/m_node) for every particle
    within reach of a segment (in contact or not: the step must be stable before the contact
    starts) and the penetration ``pen``. Adds ``cforce`` into ``fp``.
    """
    n = xp.shape[0]
    nn = fnodes.shape[1]
    # the body a serial function: the parallel lowering then types and lowers a call, not
    # the whole contact law again
    for i in numba.prange(n):
        cfac[i] = -1
        estore[i] = 0.0
        ediss[i] = 0.0
        omega2[i] = 0.0
        pen[i] = 0.0
        for c in range(3):
            cforce[i, c] = 0.0
            cfel[i, c] = 0.0
        if init:
            d0[i] = 0.0
        if not act[i]:
            continue
        w = cw[i]
        cp = np.empty(3)
        nrm = np.empty(3)
        t = thick[i]
        f, d2, inside = _nearest(xp[i], xs, fnodes, lo, hi, start, items, origin, h, dims, 2.0 * t,
                                 w, cp, nrm)  # fmt: skip
        if f < 0:
            ft[i, 0] = ft[i, 1] = ft[i, 2] = 0.0
            d0[i] = 0.0
            continue
        k = min(kseg[f], kslave[i])
        if soft == 1:
            k = max(k, sofscl_dt2 * mp[i] * mseg[f] / (mp[i] + mseg[f]))
        elif soft == 2:
            k = sofscl_dt2 * mp[i] * msum[f] / (mp[i] + msum[f])
        omega2[i] = k * (1.0 / mp[i] + 1.0 / mnode[f])
        s = 0.0
        for c in range(3):
            s += (xp[i, c] - cp[c]) * nrm[c]
        dist = math.sqrt(d2)
        if inside:
            dist = s  # = +-sqrt(d2): the signed distance along the segment's normal
        elif dist > 0.0:
            # closest point on an edge or a vertex: the gap is the distance to it, along the
            # line to it, with the sign of the signed plane distance the tie-break in _nearest
            # maximised (s = 0: in the plane of the face, beside it, is outside)
            sign = -1.0 if s < 0.0 else 1.0
            for c in range(3):
                nrm[c] = sign * (xp[i, c] - cp[c]) / dist
            dist *= sign
        d = t - dist
        if d > 2.0 * t:
            ft[i, 0] = ft[i, 1] = ft[i, 2] = 0.0
            d0[i] = 0.0
            continue
        if init or (fresh[f] and prevseg[i] != f):
            d0[i] = max(d, 0.0)
        elif d < d0[i]:
            d0[i] = max(d, 0.0)  # the initial penetration is given up as the particle leaves
        d -= d0[i]
        if d <= 0.0:
            ft[i, 0] = ft[i, 1] = ft[i, 2] = 0.0
            continue
        # relative velocity at the contact point (particle less the segment's interpolant)
        vr0 = vp[i, 0]
        vr1 = vp[i, 1]
        vr2 = vp[i, 2]
        for a in range(nn):
            node = fnodes[f, a]
            vr0 -= w[a] * vs[node, 0]
            vr1 -= w[a] * vs[node, 1]
            vr2 -= w[a] * vs[node, 2]
        n0 = nrm[0]
        n1 = nrm[1]
        n2 = nrm[2]
        vn = vr0 * n0 + vr1 * n1 + vr2 * n2
        fn = k * d
        for c in range(3):
            cfel[i, c] = fn * nrm[c]
        diss = 0.0
        if vdc > 0.0:
            mstar = mp[i] * mseg[f] / (mp[i] + mseg[f])
            fn_total = max(fn - 2.0 * vdc * math.sqrt(k * mstar) * vn, 0.0)
            diss -= (fn_total - fn) * vn * dt
            fn = fn_total
        for c in range(3):
            cforce[i, c] = fn * nrm[c]
        if fs > 0.0 or fd > 0.0:
            vt0 = vr0 - vn * n0
            vt1 = vr1 - vn * n1
            vt2 = vr2 - vn * n2
            vtn = math.sqrt(vt0 * vt0 + vt1 * vt1 + vt2 * vt2)
            mu = fd + (fs - fd) * math.exp(-dc * vtn)
            # the elastic tangential spring: last step's force less its normal part, plus the
            # increment of the tangential slip, capped at mu F_n
            fdotn = ft[i, 0] * n0 + ft[i, 1] * n1 + ft[i, 2] * n2
            kdt = k * dt
            tr0 = ft[i, 0] - fdotn * n0 - kdt * vt0
            tr1 = ft[i, 1] - fdotn * n1 - kdt * vt1
            tr2 = ft[i, 2] - fdotn * n2 - kdt * vt2
            tn = math.sqrt(tr0 * tr0 + tr1 * tr1 + tr2 * tr2)
            cap = mu * fn
            if tn > cap:
                scale = cap / tn
                tr0 *= scale
                tr1 *= scale
                tr2 *= scale
            ft[i, 0] = tr0
            ft[i, 1] = tr1
            ft[i, 2] = tr2
            cforce[i, 0] += tr0
            cforce[i, 1] += tr1
            cforce[i, 2] += tr2
            diss -= (tr0 * vt0 + tr1 * vt1 + tr2 * vt2) * dt
        else:
            ft[i, 0] = ft[i, 1] = ft[i, 2] = 0.0
        for c in range(3):
            fp[i, c] += cforce[i, c]
        cfac[i] = f
        estore[i] = 0.5 * k * d * d
        ediss[i] = diss
        pen[i] = d


@jit_variants()
def contact_work(
    xp, xprev, xs, xsprev, fnodes, cfac, cw, cforce, cfel, pfac, pw, pforce, pfel, estore,
    uprev, resid, dwork, jump,
):  # fmt: skip  # pragma: no cover - jitted
    """Trapezoidal work of the contact pairs over the step, then this pass becomes the previous.

    The pair of particle ``i`` (force ``F`` on it, ``-N_a F`` on the segment nodes) did the work
    ``F . (dx_i - sum_a N_a dx_a)``; with the forces of the last pass (``pfac``, ``pw``,
    ``pforce``) and of this one averaged, the contact energy ``dwork_i`` = minus that work is
    the increment that, with the kinetic energy from the mean of the half-step velocities, sums
    to a constant (the leapfrog's discrete energy balance). The same work of the elastic part
    ``k d n`` alone, less the change of the spring's energy ``k d^2 / 2``, is what the spring did
    not store: it is summed over a contact event in ``resid`` and, when the pair separates,
    reported in ``jump_i`` (then ``resid_i`` restarts): the energy that event created (< 0) or
    lost (> 0). Summed over an event, not per step, because the onset and the release of a
    resolved contact err by about the same amount with opposite signs.

    Args:
        xp, xprev: (n, 3) particle positions now and at the last pass (``xprev`` overwritten).
        xs, xsprev: (ns, 3) surface nodes now and at the last pass (not overwritten here).
        cfac, cw, cforce: segment, weights (n, 4) and force of this pass.
        pfac, pw, pforce: the same of the last pass (overwritten with this pass).
        estore, uprev: (n,) stored penalty energy now and at the last pass (``uprev`` updated).
        cfel, pfel: (n, 3) elastic normal force of this and the last pass (``pfel`` updated).
        resid: (n,) the residual of the current event (updated).
        dwork, jump: (n,) outputs.
    """
    nn = fnodes.shape[1]
    for i in numba.prange(xp.shape[0]):
        wsum = 0.0
        wel = 0.0
        for side in range(2):
            f = pfac[i] if side == 0 else cfac[i]
            if f < 0:
                continue
            for c in range(3):
                du = xp[i, c] - xprev[i, c]
                for a in range(nn):
                    wa = pw[i, a] if side == 0 else cw[i, a]
                    node = fnodes[f, a]
                    du -= wa * (xs[node, c] - xsprev[node, c])
                fc = pforce[i, c] if side == 0 else cforce[i, c]
                wsum += fc * du
                fe = pfel[i, c] if side == 0 else cfel[i, c]
                wel += fe * du
        dwork[i] = -0.5 * wsum
        resid[i] += -0.5 * wel - (estore[i] - uprev[i])
        jump[i] = 0.0
        if cfac[i] < 0:
            jump[i] = resid[i]
            resid[i] = 0.0
        uprev[i] = estore[i]
        pfac[i] = cfac[i]
        for a in range(4):
            pw[i, a] = cw[i, a]
        for c in range(3):
            pforce[i, c] = cforce[i, c]
            pfel[i, c] = cfel[i, c]
            xprev[i, c] = xp[i, c]


@numpy_twin(_scatter_reactions_np)
@numba.njit(**KERNEL_OPTIONS)
def scatter_reactions(cfac, cw, cforce, fnodes, rs):  # pragma: no cover - jitted
    """Reactions ``rs`` (ns, 3) = -sum over contacts of N_a(xi) F (serial: a fixed order)."""
    nn = fnodes.shape[1]
    rs[:] = 0.0
    for i in range(cfac.shape[0]):
        f = cfac[i]
        if f < 0:
            continue
        for a in range(nn):
            node = fnodes[f, a]
            for c in range(3):
                rs[node, c] -= cw[i, a] * cforce[i, c]
