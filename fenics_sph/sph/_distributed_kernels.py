"""Numba kernels of the SPH domain decomposition (private: arrays and scalars only).

The recursive coordinate bisection (RCB) tree is stored as flat arrays over its nodes:
``axis`` (the cut axis, -1 for a leaf), ``cut`` (the coordinate of the cut plane), ``left`` and
``right`` (child node ids: particles with ``x[axis] < cut`` go left) and ``leaf`` (the rank of
a leaf, -1 for an inner node). Node 0 is the root.
"""

from __future__ import annotations

import numba
import numpy as np

from fenics_sph._numba_cache import HELPER_OPTIONS, KERNEL_OPTIONS


@numba.njit(**KERNEL_OPTIONS)
def node_bounds(x, nid, slot_of, nslot, lo, hi):  # pragma: no cover - jitted
    """Bounding boxes of the particles of the nodes being split.

    Args:
        x: (n, dim) float64 positions.
        nid: (n,) int64 node of every particle.
        slot_of: (n_nodes,) int64 slot of a node being split, -1 otherwise.
        nslot: number of slots.
        lo, hi: (nslot, dim) float64 outputs (+inf / -inf for slots without particles).
    """
    dim = x.shape[1]
    for s in range(nslot):
        for c in range(dim):
            lo[s, c] = np.inf
            hi[s, c] = -np.inf
    for i in range(x.shape[0]):
        s = slot_of[nid[i]]
        if s < 0:
            continue
        for c in range(dim):
            xc = x[i, c]
            if xc < lo[s, c]:
                lo[s, c] = xc
            if xc > hi[s, c]:
                hi[s, c] = xc


@numba.njit(**KERNEL_OPTIONS)
def node_histograms(x, w, nid, slot_of, axis, a, b, below, hist):  # pragma: no cover - jitted
    """Weight histograms along each slot's axis over [a_s, b_s), and the weight below a_s.

    Args:
        x: (n, dim) float64 positions; w: (n,) float64 weights; nid: (n,) int64 nodes.
        slot_of: (n_nodes,) int64 slot of a node being split, -1 otherwise.
        axis: (nslot,) int64 cut axis; a, b: (nslot,) float64 histogram range.
        below: (nslot,) float64 output, weight with x[axis] < a.
        hist: (nslot, nbins) float64 output; the last bin also takes x[axis] >= b.
    """
    nslot, nbins = hist.shape
    for s in range(nslot):
        below[s] = 0.0
        for k in range(nbins):
            hist[s, k] = 0.0
    for i in range(x.shape[0]):
        s = slot_of[nid[i]]
        if s < 0:
            continue
        xc = x[i, axis[s]]
        if xc < a[s]:
            below[s] += w[i]
            continue
        width = b[s] - a[s]
        k = int((xc - a[s]) / width * nbins) if width > 0.0 else 0
        if k >= nbins:
            k = nbins - 1
        if k < 0:
            k = 0
        hist[s, k] += w[i]


@numba.njit(**KERNEL_OPTIONS)
def descend(x, nid, axis, cut, left, right):  # pragma: no cover - jitted
    """Move every particle one level down the tree: nid[i] <- child of nid[i] (leaves stay)."""
    for i in range(x.shape[0]):
        k = nid[i]
        ax = axis[k]
        if ax < 0:
            continue
        nid[i] = left[k] if x[i, ax] < cut[k] else right[k]


@numba.njit(**KERNEL_OPTIONS)
def owners(x, axis, cut, left, right, leaf, out):  # pragma: no cover - jitted
    """Rank owning every point x (n, dim): descend the RCB tree to a leaf (out: (n,) int32)."""
    for i in range(x.shape[0]):
        k = 0
        while axis[k] >= 0:
            k = left[k] if x[i, axis[k]] < cut[k] else right[k]
        out[i] = leaf[k]


@numba.njit(**HELPER_OPTIONS)
def _box_dist2(x, i, lo, hi, r):
    dim = x.shape[1]
    d2 = 0.0
    for c in range(dim):
        xc = x[i, c]
        if xc < lo[r, c]:
            d = lo[r, c] - xc
            d2 += d * d
        elif xc > hi[r, c]:
            d = xc - hi[r, c]
            d2 += d * d
    return d2


@numba.njit(**KERNEL_OPTIONS)
def ghost_targets(x, n, lo, hi, radius, me):  # pragma: no cover - jitted
    """Particles within ``radius`` of another rank's box, grouped by that rank.

    A particle is sent to every rank r != me with dist(x_i, box_r) < radius (the kernel support
    of any particle of r, plus the skin).

    Args:
        x: (>= n, dim) float64 positions (the first n are the owned particles).
        lo, hi: (n_ranks, dim) float64 boxes of the ranks (infinite at the outer sides).
        radius: the ghost radius.
        me: this rank.

    Returns:
        counts (n_ranks,) int64 and idx (sum counts,) int64 indices of the owned particles to
        send, grouped by destination rank in rank order, ascending within each group.
    """
    nr = lo.shape[0]
    r2 = radius * radius
    counts = np.zeros(nr, np.int64)
    for r in range(nr):
        if r == me:
            continue
        c = 0
        for i in range(n):
            if _box_dist2(x, i, lo, hi, r) < r2:
                c += 1
        counts[r] = c
    idx = np.empty(counts.sum(), np.int64)
    pos = 0
    for r in range(nr):
        if r == me:
            continue
        for i in range(n):
            if _box_dist2(x, i, lo, hi, r) < r2:
                idx[pos] = i
                pos += 1
    return counts, idx
