"""Numba kernels of the bucket-sort neighbour search (driver: :mod:`fenics_sph.sph.neighbours`).

Coordinates are padded to three columns (zeros for the missing axes), so one code path serves
1, 2 and 3 dimensions: a padded axis has one cell and adds an exact ``0.0`` to the squared
distance. Cells are numbered ``cx + ncx * (cy + ncy * cz)``, so after the counting sort the
particles of a row of cells along x are contiguous and each (cy, cz) row is scanned as one range.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fenics_sph._numba_cache import HELPER_OPTIONS, KERNEL_OPTIONS, jit_variants, numpy_twin

# Relative band around r^2 inside which the exact test sqrt(d2) < r decides (the oracle's test).
_BAND = 1e-10
# Room for the rows of cells a search ball can meet (3 x 3: cells across exceed the search
# radius; 16 leaves a margin).
_MAX_ROWS = 16


# NumPy twins of the binning passes, for searches of fewer than numpy_max() particles
def _first(mask: np.ndarray) -> int:
    hit = np.flatnonzero(mask)
    return int(hit[0]) if hit.size else -1


def _scan_bounds_np(x: np.ndarray, h: np.ndarray) -> tuple:
    n, dim = x.shape
    lo = np.zeros(3)
    hi = np.zeros(3)
    fin = np.isfinite(x)
    if n:
        lo[:dim] = np.where(fin, x, np.inf).min(axis=0)
        hi[:dim] = np.where(fin, x, -np.inf).max(axis=0)
    good_h = (h > 0.0) & np.isfinite(h)
    hmax = float(np.max(h[good_h], initial=0.0))
    return lo, hi, _first(~fin.all(axis=1)), _first(~good_h), hmax


def _cells_np(v: np.ndarray, lo: float, inv_cs: float, nc: int) -> np.ndarray:
    """:func:`_coord` of an array: floor((v - lo) inv_cs) clamped to [0, nc - 1]."""
    t = (v - lo) * inv_cs
    return np.minimum(np.floor(np.maximum(t, 0.0)), nc - 1).astype(np.int64)


def _bin_cells_np(x, lo, cs, nc, cell) -> None:
    n, dim = x.shape
    c = np.zeros(n, dtype=np.int64)
    stride = 1
    for d in range(dim):
        c += _cells_np(x[:, d], lo[d], 1.0 / cs[d], nc[d]) * stride
        stride *= nc[d]
    cell[:] = c


def _counting_sort_np(cell: np.ndarray, ncell: int) -> tuple:
    start = np.zeros(ncell + 1, dtype=np.int64)
    np.cumsum(np.bincount(cell, minlength=ncell), out=start[1:])
    return start, np.argsort(cell, kind="stable").astype(np.int64)


def _gather_sorted_np(x, h, order, xs, hs) -> None:
    dim = x.shape[1]
    xs[:, :dim] = x[order]
    xs[:, dim:] = 0.0
    hs[:] = h[order]


def _morton_codes_np(x, lo, inv_cs, bits) -> np.ndarray:
    n, dim = x.shape
    top = (1 << bits) - 1
    codes = np.zeros(n, dtype=np.int64)
    for d in range(dim):
        t = (x[:, d] - lo[d]) * inv_cs
        k = np.where(t > 0.0, np.minimum(np.floor(np.maximum(t, 0.0)), float(top)), 0.0)
        k = np.minimum(k.astype(np.int64), top)  # (float(top) may round up: 1D has 62 bits)
        for b in range(bits):
            codes |= ((k >> b) & 1) << (b * dim + d)
    return codes


@numpy_twin(_scan_bounds_np)
@numba.njit(**KERNEL_OPTIONS)
def scan_bounds(x: np.ndarray, h: np.ndarray) -> tuple:
    """Bounding box and the first bad entries.

    Returns (lo (3,), hi (3,), first particle with a non-finite coordinate or -1, first particle
    with h <= 0 or non-finite h or -1, max h).
    """
    n, dim = x.shape
    # np.empty and loops: np.zeros would compile its own overloads in a first run
    lo = np.empty(3)
    hi = np.empty(3)
    for d in range(3):
        lo[d] = np.inf if d < dim else 0.0
        hi[d] = -np.inf if d < dim else 0.0
    bad_x = -1
    bad_h = -1
    hmax = 0.0
    for i in range(n):
        for d in range(dim):
            v = x[i, d]
            if not math.isfinite(v):
                if bad_x < 0:
                    bad_x = i
                continue
            lo[d] = min(lo[d], v)
            hi[d] = max(hi[d], v)
        hv = h[i]
        if not (hv > 0.0 and math.isfinite(hv)):
            if bad_h < 0:
                bad_h = i
        elif hv > hmax:
            hmax = hv
    if n == 0:
        for d in range(dim):
            lo[d] = 0.0
            hi[d] = 0.0
    return lo, hi, bad_x, bad_h, hmax


@numba.njit(inline="always", **KERNEL_OPTIONS)
def _coord(v: float, lo: float, inv_cs: float, nc: int) -> int:
    """Cell coordinate of v, clamped to [0, nc - 1] (floor, so a point on a face goes up)."""
    t = (v - lo) * inv_cs
    if t <= 0.0:
        return 0
    k = math.floor(t)
    if k >= nc:
        return nc - 1
    return k


@numpy_twin(_bin_cells_np)
@jit_variants()
def bin_cells(
    x: np.ndarray, lo: np.ndarray, cs: np.ndarray, nc: np.ndarray, cell: np.ndarray
) -> None:
    """cell[i] = linear cell index of particle i.

    x: (n, dim) float64; lo, cs: (3,) float64 corner and cell sizes; cell: (n,) int64.
    """
    n, dim = x.shape
    for i in numba.prange(n):
        c = 0
        stride = 1
        for d in range(dim):
            c += _coord(x[i, d], lo[d], 1.0 / cs[d], nc[d]) * stride
            stride *= nc[d]
        cell[i] = c


@numpy_twin(_counting_sort_np)
@numba.njit(**KERNEL_OPTIONS)
def counting_sort(cell: np.ndarray, ncell: int) -> tuple:
    """Stable counting sort by cell.

    Returns (cell_start (ncell + 1,) int64, order (n,) int64) with the particles of cell c at
    ``order[cell_start[c]:cell_start[c + 1]]``, in increasing index within a cell.
    """
    n = cell.shape[0]
    start = np.empty(ncell + 1, dtype=np.int64)
    for c in range(ncell + 1):
        start[c] = 0
    for i in range(n):
        start[cell[i] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cell[i]
        order[fill[c]] = i
        fill[c] += 1
    return start, order


@numpy_twin(_gather_sorted_np)
@jit_variants()
def gather_sorted(
    x: np.ndarray, h: np.ndarray, order: np.ndarray, xs: np.ndarray, hs: np.ndarray
) -> None:
    """xs[k, :dim] = x[order[k]] (padded with zeros to 3 columns), hs[k] = h[order[k]]."""
    n, dim = x.shape
    for k in numba.prange(n):
        i = order[k]
        for d in range(3):
            xs[k, d] = x[i, d] if d < dim else 0.0
        hs[k] = h[i]


@numba.njit(**HELPER_OPTIONS)
def sqrt_threshold(r: float) -> float:
    """Smallest float t with fl(sqrt(t)) >= r, so that ``d2 < t`` is exactly ``sqrt(d2) < r``.

    fl(sqrt) is monotone, so the set {d2 : fl(sqrt(d2)) < r} is an interval [0, t); t is within
    a few ulps of r * r and found by stepping with ``nextafter``.
    """
    if not r > 0.0:
        return 0.0
    t = r * r
    while math.sqrt(t) < r:
        t = np.nextafter(t, np.inf)
    while math.sqrt(np.nextafter(t, 0.0)) >= r:
        t = np.nextafter(t, 0.0)
    return t


@numba.njit(**HELPER_OPTIONS)
def _row(
    k: int,
    xs: np.ndarray,
    hs: np.ndarray,
    order: np.ndarray,
    cell_start: np.ndarray,
    lo: np.ndarray,
    cs: np.ndarray,
    nc: np.ndarray,
    support: float,
    skin: float,
    hmax: float,
    symmetric: bool,
    tol: float,
    rows: np.ndarray,
    out: np.ndarray,
    pos: int,
    limit: int,
) -> int:
    """Neighbours of the particle at sorted position k.

    Returns their number m and writes their original indices (in cell order) to
    ``out[pos:pos + m]``, as many as fit below ``limit``; with ``limit <= pos`` (the counting
    pass) it runs loops without stores.

    The pair test is the oracle's, in the same floating-point operations:
    ``sqrt(d2) < support * h_i + skin`` (gather, as ``d2 < sqrt_threshold(r)``) or
    ``< support * 0.5 * (h_i + h_j) + skin`` (symmetric; ``sqrt`` only in a 1e-10 relative band
    around the radius).

    For each row of cells along x (fixed cy, cz) the distance from x_i to the row's y-z extent
    gives the half-width w of the ball's chord, and only the cells that meet [x_i - w, x_i + w]
    are scanned: one contiguous range of sorted positions, stored in ``rows`` ((16, 2) int64;
    cells across are at least the search radius, so at most 3 x 3 rows meet the ball). Cells are
    ``cs[0]`` long in x (a fraction of the radius) and ``cs[1] = cs[2]`` across.
    """
    xi = xs[k, 0]
    yi = xs[k, 1]
    zi = xs[k, 2]
    hi = hs[k]
    c_sym = support * 0.5
    r_gather = support * hi + skin
    search = c_sym * (hi + hmax) + skin if symmetric else r_gather
    rs = search + tol
    rs2 = rs * rs
    nx = nc[0]
    ny = nc[1]
    nz = nc[2]
    inv_x = 1.0 / cs[0]
    inv_y = 1.0 / cs[1]
    inv_z = 1.0 / cs[2]
    z0 = _coord(zi - rs, lo[2], inv_z, nz)
    z1 = _coord(zi + rs, lo[2], inv_z, nz)
    y0 = _coord(yi - rs, lo[1], inv_y, ny)
    y1 = _coord(yi + rs, lo[1], inv_y, ny)
    nrow = 0
    for cz in range(z0, z1 + 1):
        # Distance from zi to the slab of cells cz, less tol (binning rounds), 0 inside it;
        # a padded axis (one cell) has distance 0.
        dz = 0.0
        if nz > 1:
            dz = max(max(lo[2] + cz * cs[2] - zi, zi - (lo[2] + (cz + 1) * cs[2])) - tol, 0.0)
        rem_z = rs2 - dz * dz
        if rem_z < 0.0:
            continue
        for cy in range(y0, y1 + 1):
            dy = 0.0
            if ny > 1:
                dy = max(max(lo[1] + cy * cs[1] - yi, yi - (lo[1] + (cy + 1) * cs[1])) - tol, 0.0)
            rem = rem_z - dy * dy
            if rem < 0.0:
                continue
            w = math.sqrt(rem) + tol
            base = nx * (cy + ny * cz)
            k0 = cell_start[base + _coord(xi - w, lo[0], inv_x, nx)]
            k1 = cell_start[base + _coord(xi + w, lo[0], inv_x, nx) + 1]
            rows[nrow, 0] = k0
            rows[nrow, 1] = k1
            nrow += 1
    # Stores in the candidate loop cost ~40 % (branch-free ones even more): counting needs none.
    store = limit > pos
    cnt = 0
    if symmetric:
        for r in range(nrow):
            for kj in range(rows[r, 0], rows[r, 1]):
                ddx = xi - xs[kj, 0]
                ddy = yi - xs[kj, 1]
                ddz = zi - xs[kj, 2]
                d2 = ddx * ddx + ddy * ddy + ddz * ddz
                rij = c_sym * (hi + hs[kj]) + skin
                r2 = rij * rij
                acc = d2 < r2 * (1.0 - _BAND)
                # Bitwise & (no short circuit): the rare band test is the only extra branch.
                if (d2 >= r2 * (1.0 - _BAND)) & (d2 < r2 * (1.0 + _BAND)):
                    acc = math.sqrt(d2) < rij
                if not store:
                    cnt += acc & (kj != k)
                elif acc & (kj != k):
                    if pos + cnt < limit:
                        out[pos + cnt] = order[kj]
                    cnt += 1
    elif store:
        t_g = sqrt_threshold(r_gather)
        for r in range(nrow):
            for kj in range(rows[r, 0], rows[r, 1]):
                ddx = xi - xs[kj, 0]
                ddy = yi - xs[kj, 1]
                ddz = zi - xs[kj, 2]
                d2 = ddx * ddx + ddy * ddy + ddz * ddz
                if (d2 < t_g) & (kj != k):
                    if pos + cnt < limit:
                        out[pos + cnt] = order[kj]
                    cnt += 1
    else:
        t_g = sqrt_threshold(r_gather)
        for r in range(nrow):
            for kj in range(rows[r, 0], rows[r, 1]):
                ddx = xi - xs[kj, 0]
                ddy = yi - xs[kj, 1]
                ddz = zi - xs[kj, 2]
                d2 = ddx * ddx + ddy * ddy + ddz * ddz
                cnt += (d2 < t_g) & (kj != k)
    return cnt


@jit_variants()
def count_rows(
    qpos: np.ndarray,
    chunk_q: np.ndarray,
    xs: np.ndarray,
    hs: np.ndarray,
    order: np.ndarray,
    cell_start: np.ndarray,
    lo: np.ndarray,
    cs: np.ndarray,
    nc: np.ndarray,
    support: float,
    skin: float,
    hmax: float,
    symmetric: bool,
    tol: float,
    counts: np.ndarray,
) -> None:
    """Counting pass: counts[order[k]] = number of neighbours, k in qpos (chunks in parallel)."""
    for c in numba.prange(chunk_q.shape[0] - 1):
        rows = np.empty((_MAX_ROWS, 2), dtype=np.int64)
        nowhere = np.empty(0, dtype=np.int32)
        for t in range(chunk_q[c], chunk_q[c + 1]):
            k = qpos[t]
            # pos and limit int64: a literal 0 compiled _row a second time
            counts[order[k]] = _row(
                k, xs, hs, order, cell_start, lo, cs, nc, support, skin, hmax, symmetric, tol,
                rows, nowhere, np.int64(0), np.int64(0),
            )  # fmt: skip


@jit_variants()
def fill_rows(
    qpos: np.ndarray,
    chunk_q: np.ndarray,
    xs: np.ndarray,
    hs: np.ndarray,
    order: np.ndarray,
    cell_start: np.ndarray,
    lo: np.ndarray,
    cs: np.ndarray,
    nc: np.ndarray,
    support: float,
    skin: float,
    hmax: float,
    symmetric: bool,
    tol: float,
    offsets: np.ndarray,
    indices: np.ndarray,
) -> None:
    """Fill pass with exact offsets: row i goes to indices[offsets[i]:offsets[i + 1]]."""
    for c in numba.prange(chunk_q.shape[0] - 1):
        rows = np.empty((_MAX_ROWS, 2), dtype=np.int64)
        for t in range(chunk_q[c], chunk_q[c + 1]):
            k = qpos[t]
            i = order[k]
            _row(
                k, xs, hs, order, cell_start, lo, cs, nc, support, skin, hmax, symmetric, tol,
                rows, indices, offsets[i], offsets[i + 1],
            )  # fmt: skip


@jit_variants()
def fill_chunks(
    qpos: np.ndarray,
    chunk_q: np.ndarray,
    region: np.ndarray,
    xs: np.ndarray,
    hs: np.ndarray,
    order: np.ndarray,
    cell_start: np.ndarray,
    lo: np.ndarray,
    cs: np.ndarray,
    nc: np.ndarray,
    support: float,
    skin: float,
    hmax: float,
    symmetric: bool,
    tol: float,
    scratch: np.ndarray,
    row_start: np.ndarray,
    counts: np.ndarray,
) -> bool:
    """One-pass fill at a fixed capacity (jax-md style).

    Chunk c handles query positions ``qpos[chunk_q[c]:chunk_q[c + 1]]`` and appends their rows to
    ``scratch[region[c]:region[c + 1]]``. Rows that do not fit are still counted. Returns the
    overflow flag: True when some chunk ran out of room (then ``counts`` is exact but ``scratch``
    is incomplete).
    """
    nchunk = chunk_q.shape[0] - 1
    over = np.empty(nchunk, dtype=np.bool_)  # every chunk sets its flag
    for c in numba.prange(nchunk):
        rows = np.empty((_MAX_ROWS, 2), dtype=np.int64)
        pos = region[c]
        limit = region[c + 1]
        for t in range(chunk_q[c], chunk_q[c + 1]):
            k = qpos[t]
            i = order[k]
            m = _row(
                k, xs, hs, order, cell_start, lo, cs, nc, support, skin, hmax, symmetric, tol,
                rows, scratch, pos, limit,
            )  # fmt: skip
            row_start[i] = pos
            counts[i] = m
            pos += m
        over[c] = pos > limit
    any_over = False
    for c in range(nchunk):
        any_over = any_over or over[c]
    return any_over


@jit_variants()
def compact_rows(
    scratch: np.ndarray,
    row_start: np.ndarray,
    offsets: np.ndarray,
    indices: np.ndarray,
) -> None:
    """Copy row i from scratch[row_start[i]:] to indices[offsets[i]:offsets[i + 1]]."""
    for i in numba.prange(offsets.shape[0] - 1):
        a = row_start[i]
        b = offsets[i]
        for t in range(offsets[i + 1] - b):
            indices[b + t] = scratch[a + t]


@jit_variants()
def max_motion(x: np.ndarray, x_ref: np.ndarray, h: np.ndarray, h_ref: np.ndarray) -> tuple:
    """(max_i |x_i - x_ref_i|, max_i (h_i - h_ref_i, 0)); x: (n, dim), h: (n,)."""
    n, dim = x.shape
    d2max = 0.0
    dhmax = 0.0
    for i in numba.prange(n):
        s = 0.0
        for d in range(dim):
            t = x[i, d] - x_ref[i, d]
            s += t * t
        dh = h[i] - h_ref[i]
        # A NaN would be lost by max(): make it infinite so that it forces a rebuild (which raises).
        if s != s:
            s = np.inf
        if dh != dh:
            dh = np.inf
        d2max = max(d2max, s)
        dhmax = max(dhmax, dh)
    return math.sqrt(d2max), dhmax


@numpy_twin(_morton_codes_np)
@jit_variants()
def morton_codes(x: np.ndarray, lo: np.ndarray, inv_cs: float, bits: int) -> np.ndarray:
    """(n,) int64 Morton (Z-order) code of the cell of each particle, ``bits`` bits per axis."""
    n, dim = x.shape
    top = (1 << bits) - 1
    codes = np.empty(n, dtype=np.int64)
    for i in numba.prange(n):
        code = 0
        for d in range(dim):
            t = (x[i, d] - lo[d]) * inv_cs
            k = 0
            if t > 0.0:
                k = min(math.floor(t), top)
            for b in range(bits):
                if (k >> b) == 0:
                    break  # (the higher bits are zeros: a few cells an axis need few bits)
                code |= ((k >> b) & 1) << (b * dim + d)
        codes[i] = code
    return codes
