"""Symmetry planes for SPH particles (LS-DYNA ``*BOUNDARY_SPH_SYMMETRY_PLANE``).

Every particle closer to a plane than its search radius gets a mirror image (a ghost) on the
other side: position and velocity reflected (so the normal velocity of the pair cancels at the
plane: a free-slip wall), stress and renormalisation matrices reflected as tensors
(Q S Q^T), scalars copied. Images of images are made for corners where planes meet. The ghost
set is chosen when the neighbour lists are built (with the lists' skin) and refreshed from its
sources at every step, so the lists stay valid between rebuilds. In a distributed part the
sources are the owned particles and the MPI ghosts (rows before the mirror ghosts): two particles
on one side of a plane are never farther apart than one and the other's image, so every image
a rank needs has its source among its owned particles or ghosts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from fenics_sph._numba_cache import HELPER_OPTIONS, KERNEL_OPTIONS

__all__ = ["MirrorGhosts", "SymmetryPlane", "make_mirror_ghosts"]


@dataclass(frozen=True)
class SymmetryPlane:
    """A plane through ``point`` with unit ``normal`` pointing into the particles' side.

    LS-DYNA gives the plane by a vector (VTX, VTY, VTZ) -> (VHX, VHY, VHZ): the tail lies on
    the plane and the vector points towards the particles; use :meth:`from_lsdyna`.
    """

    point: tuple[float, ...]
    normal: tuple[float, ...]

    def __post_init__(self) -> None:
        n = np.asarray(self.normal, dtype=float)
        p = np.asarray(self.point, dtype=float)
        if n.shape != p.shape or n.ndim != 1 or n.size not in (1, 2, 3):
            raise ValueError(
                f"SymmetryPlane: point and normal must be vectors of one length (1-3), got "
                f"{p.shape} and {n.shape}"
            )
        norm = float(np.linalg.norm(n))
        if not norm > 0.0 or not np.isfinite(p).all():
            raise ValueError(
                f"SymmetryPlane: normal must be non-zero and finite, got {self.normal}"
            )
        object.__setattr__(self, "normal", tuple(float(c) for c in n / norm))
        object.__setattr__(self, "point", tuple(float(c) for c in p))

    @classmethod
    def from_lsdyna(cls, tail: npt.ArrayLike, head: npt.ArrayLike) -> SymmetryPlane:
        """The plane of ``*BOUNDARY_SPH_SYMMETRY_PLANE``: tail on the plane, head inside."""
        t = np.asarray(tail, dtype=float)
        return cls(tuple(t), tuple(np.asarray(head, dtype=float) - t))

    def padded(self, dim: int) -> tuple[np.ndarray, np.ndarray]:
        """(point, normal) as (3,) arrays for a ``dim``-dimensional problem."""
        if len(self.normal) != dim:
            raise ValueError(
                f"SymmetryPlane: a {len(self.normal)}-D plane in a {dim}-D particle set"
            )
        p = np.zeros(3)
        n = np.zeros(3)
        p[:dim] = self.point
        n[:dim] = self.normal
        return p, n


@dataclass
class MirrorGhosts:
    """Ghost images: x_g = Q x_src + t, v_g = Q v_src, tensors Q T Q^T.

    Attributes:
        src: (n_ghost,) int64 index of the owned source particle.
        q: (n_ghost, 3, 3) float64 orthogonal maps (products of reflections).
        t: (n_ghost, 3) float64 translations.
    """

    src: np.ndarray
    q: np.ndarray
    t: np.ndarray

    @property
    def n(self) -> int:
        """Number of ghosts."""
        return int(self.src.shape[0])


@numba.njit(**KERNEL_OPTIONS)
def _near_plane(xs, radius, p0, nrm, dim):
    """Indices of the points xs (m, dim) within ``radius`` of the plane (the mirror pass's test)."""
    m = xs.shape[0]
    out = np.empty(m, dtype=np.int64)
    count = 0
    for k in range(m):
        dist = 0.0
        for c in range(dim):
            dist += (xs[k, c] - p0[c]) * nrm[c]
        if dist < radius[k]:
            out[count] = k
            count += 1
    return out[:count].copy()


@numba.njit(**KERNEL_OPTIONS)
def _mirror_pass(xs, radius, p0, nrm, dim, q_in, t_in, src_in, keep):
    """Images through one plane of the points xs (m, dim) that lie within ``radius`` of it."""
    m = xs.shape[0]
    count = 0
    for k in range(m):
        dist = 0.0
        for c in range(dim):
            dist += (xs[k, c] - p0[c]) * nrm[c]
        keep[k] = dist < radius[k]
        if keep[k]:
            count += 1
    q_out = np.empty((count, 3, 3))
    t_out = np.empty((count, 3))
    src_out = np.empty(count, dtype=np.int64)
    x_out = np.empty((count, dim))
    refl = np.eye(3)
    for a in range(3):
        for b in range(3):
            refl[a, b] -= 2.0 * nrm[a] * nrm[b]
    pn = 0.0
    for c in range(3):
        pn += p0[c] * nrm[c]
    idx = 0
    for k in range(m):
        if not keep[k]:
            continue
        # new map: x -> R (Q x + t - p0) + p0 = (R Q) x + R t + 2 (p0 . n) n
        for a in range(3):
            for b in range(3):
                acc = 0.0
                for e in range(3):
                    acc += refl[a, e] * q_in[k, e, b]
                q_out[idx, a, b] = acc
            acc = 0.0
            for e in range(3):
                acc += refl[a, e] * t_in[k, e]
            t_out[idx, a] = acc + 2.0 * pn * nrm[a]
        dist = 0.0
        for c in range(dim):
            dist += (xs[k, c] - p0[c]) * nrm[c]
        for c in range(dim):
            x_out[idx, c] = xs[k, c] - 2.0 * dist * nrm[c]
        src_out[idx] = src_in[k]
        idx += 1
    return q_out, t_out, src_out, x_out


def make_mirror_ghosts(
    x: np.ndarray, radius: np.ndarray, planes: tuple[SymmetryPlane, ...]
) -> MirrorGhosts:
    """Ghost images of the owned points ``x`` (n, dim) within ``radius`` (n,) of the planes.

    Planes are taken in turn and each also mirrors the images made by the planes before it,
    so a corner of two planes gets the third (diagonal) image.
    """
    dim = x.shape[1]
    srcs = [np.zeros(0, dtype=np.int64)]
    qs = [np.zeros((0, 3, 3))]
    ts = [np.zeros((0, 3))]
    xs_all = [np.zeros((0, dim))]
    x = np.ascontiguousarray(x)
    for plane in planes:
        p0, nrm = plane.padded(dim)
        # candidates: the owned points near the plane (identity maps; the test is the pass's
        # own, so no point is lost) and the images of the planes before
        near = _near_plane(x, radius, p0, nrm, dim)
        cand_x = np.concatenate([x[near], *xs_all])
        cand_q = np.concatenate([np.broadcast_to(np.eye(3), (near.size, 3, 3)), *qs])
        cand_t = np.concatenate([np.zeros((near.size, 3)), *ts])
        cand_src = np.concatenate([near, *srcs])
        cand_r = radius[cand_src]
        keep = np.empty(cand_x.shape[0], dtype=np.bool_)
        q, t, src, xg = _mirror_pass(cand_x, cand_r, p0, nrm, dim, cand_q, cand_t, cand_src, keep)
        qs.append(q)
        ts.append(t)
        srcs.append(src)
        xs_all.append(xg)
    return MirrorGhosts(np.concatenate(srcs), np.concatenate(qs), np.concatenate(ts))


@numba.njit(**KERNEL_OPTIONS)
def refresh_kinematics(src, q, t, n_owned, x, v):
    """Mirror-ghost rows n_owned.. of x and v (n, dim) from their sources.

    ``n_owned`` is the first mirror row: the owned count, plus the MPI ghosts when distributed.
    """
    dim = x.shape[1]
    for g in numba.prange(src.shape[0]):
        i = src[g]
        k = n_owned + g
        for a in range(dim):
            ax = t[g, a]
            av = 0.0
            for b in range(dim):
                ax += q[g, a, b] * x[i, b]
                av += q[g, a, b] * v[i, b]
            x[k, a] = ax
            v[k, a] = av


@numba.njit(**KERNEL_OPTIONS)
def refresh_state(src, q, n_owned, rho, h, p, cs, e, active, s, cmat, with_c):
    """Mirror-ghost rows (from ``n_owned`` on) of the state the pair loops read, in one pass.

    Scalars are copied from the sources, the tensors s (and C when ``with_c``) mapped as
    Q A Q^T (see :func:`refresh_tensor`).
    """
    for g in range(src.shape[0]):
        i = src[g]
        k = n_owned + g
        rho[k] = rho[i]
        h[k] = h[i]
        p[k] = p[i]
        cs[k] = cs[i]
        e[k] = e[i]
        active[k] = active[i]
    refresh_tensor(src, q, n_owned, s)
    if with_c:
        refresh_tensor(src, q, n_owned, cmat)


@numba.njit(**HELPER_OPTIONS)
def refresh_tensor(src, q, n_owned, a):
    """Mirror-ghost rows (from ``n_owned`` on) of a (n, 3, 3) tensor field: Q A_src Q^T."""
    for g in numba.prange(src.shape[0]):
        i = src[g]
        k = n_owned + g
        for r in range(3):
            for c in range(3):
                acc = 0.0
                for e in range(3):
                    for f in range(3):
                        acc += q[g, r, e] * a[i, e, f] * q[g, c, f]
                a[k, r, c] = acc
