"""Failed bricks that become SPH particles (LS-DYNA *DEFINE_ADAPTIVE_SOLID_TO_SPH).

Each hexahedron of a :class:`~fenics_sph.fem.SolidPart` that erodes is replaced by ``NQ^3``
particles of an :class:`~fenics_sph.sph.part.SPHPart` that carry its mass, momentum, stress and
history. The particles are reserved when the model is built (one per Gauss-Legendre point of
every cell, inactive, so the SPH part never changes size) and activated when their cell fails:

* particle ``p`` of cell ``c`` sits at the Gauss point ``xi_p`` of the ``NQ``-point rule in each
  direction, ``x_p = sum_a N_a(xi_p) x_a`` on the current nodes, with the quadrature mass
  ``m_p = rho0 det J0(xi_p) w_p`` (equal masses on a parallelepiped); its velocity is the
  element's field there, ``v_p = sum_a N_a(xi_p) v_a``, its density ``rho0 det J0 / det J``;
* the cell's nodes lose the same mass, ``m_a -= sum_p m_p N_a(xi_p)`` (= ``rho0 int N_a dV0``,
  the cell's share of the lumped mass, exactly for ``NQ >= 2``, and for ``NQ = 1`` on
  parallelepipeds), so ``sum m`` and ``sum m v`` are unchanged to round-off;
* the particle takes its cell's deviatoric stress, pressure, specific internal energy and
  history (the mean over the cell's points); the kinetic energy the interpolation leaves out
  (``sum_a m_a |v_a|^2 / 2 - sum_p m_p |v_p|^2 / 2 >= 0``) is booked as the solid's eroded
  kinetic energy, the cell's internal energy moves to the particles.

A node left without cells has (to round-off) no mass left: it is fixed and massless from then on
(its share is in the particles). ICPL = 0: the particles interact with the mesh through contact
only (a ``NodesToSurfaceContact`` of the SPH part). ICPL = 1 (particles bound to the remaining
mesh) is not implemented, nor MPI runs (the reserve and the cells must be on one rank).

Where LS-DYNA places the particles uniformly in the element, the Gauss points are used here:
they make the mass and momentum transfer exact on distorted cells too.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from fenics_sph.fem.solid import TENSOR_TO_FB, SolidPart
from fenics_sph.sph.particles import ParticleSet

__all__ = ["AdaptiveSolidToSPH"]

_F8 = npt.NDArray[np.float64]

# LS-DYNA / Flanagan-Belytschko node order: reference coordinates of the 8 corners
_CORNERS = np.array(
    [[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, -1, 1], [1, -1, 1], [1, 1, 1],
     [-1, 1, 1]], dtype=np.float64,
)  # fmt: skip


def _shape(xi: _F8) -> tuple[_F8, _F8]:
    """Trilinear N (q, 8) and dN/dxi (q, 8, 3) at the reference points xi (q, 3)."""
    c = _CORNERS
    f = 1.0 + xi[:, None, :] * c[None, :, :]  # (q, 8, 3)
    n = 0.125 * f[..., 0] * f[..., 1] * f[..., 2]
    dn = np.empty((xi.shape[0], 8, 3))
    dn[..., 0] = 0.125 * c[None, :, 0] * f[..., 1] * f[..., 2]
    dn[..., 1] = 0.125 * c[None, :, 1] * f[..., 0] * f[..., 2]
    dn[..., 2] = 0.125 * c[None, :, 2] * f[..., 0] * f[..., 1]
    return n, dn


class AdaptiveSolidToSPH:
    """Converts the eroding hexahedra of a solid part into SPH particles (ITYPE 1, ICPL 0).

    Build it on the solid part, make the SPH part from :attr:`particles` (they start inactive),
    then :meth:`bind` it; from then on every cell the solid erodes turns into particles.

    Attributes:
        solid: the brick part (hexahedra).
        nq: NQ, particles per direction of a cell.
        pid: IPSPH, the part id of the new particles.
        particles: the reserve, ``n_cells * NQ^3`` inactive particles in cell order.
        n_converted: cells converted so far.
    """

    def __init__(self, solid: SolidPart, *, nq: int = 2, pid: int = 0, cslh: float = 1.2,
                 gid_offset: int = 0) -> None:  # fmt: skip
        """Reserve the particles of every cell of ``solid``.

        Args:
            solid: a hexahedral :class:`SolidPart` on one rank.
            nq: NQ (>= 1).
            pid: part id of the particles (LS-DYNA IPSPH).
            cslh: smoothing length over the particle spacing ``(m / rho)^(1/3)``.
            gid_offset: first global id of the reserve.

        Raises:
            ValueError: tetrahedra, several ranks, or a bad NQ.
        """
        if not getattr(solid, "_is_hex", False):
            raise ValueError("AdaptiveSolidToSPH: the solid part must be of hexahedra")
        if solid.comm.size > 1:
            raise ValueError("AdaptiveSolidToSPH: runs on one rank only (the reserve is local)")
        if int(nq) < 1:
            raise ValueError(f"AdaptiveSolidToSPH: NQ must be >= 1, got {nq}")
        if not (cslh > 0.0 and math.isfinite(cslh)):
            raise ValueError(f"AdaptiveSolidToSPH: CSLH must be > 0, got {cslh}")
        self.solid = solid
        self.nq = int(nq)
        self.pid = int(pid)
        g, w = np.polynomial.legendre.leggauss(self.nq)
        xi = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
        wq = np.einsum("i,j,k->ijk", w, w, w).reshape(-1)
        self._n, dn = _shape(xi)  # (k, 8), (k, 8, 3)
        k = xi.shape[0]
        self.k = k
        self._cells = np.ascontiguousarray(solid._cells[:, TENSOR_TO_FB])  # (nc, 8) FB order
        x0 = solid.x0[self._cells]  # (nc, 8, 3)
        j0 = np.einsum("cai,kaj->ckij", x0, dn)
        self._det0 = np.linalg.det(j0)  # (nc, k)
        self._dn = dn
        rho0 = solid.rho0
        self._mp = rho0 * self._det0 * wq[None, :]  # (nc, k)
        nc = self._cells.shape[0]
        xp = np.einsum("ka,cai->cki", self._n, x0).reshape(-1, 3)
        m = self._mp.reshape(-1)
        h = cslh * (m / rho0) ** (1.0 / 3.0)
        self.particles = ParticleSet(
            dim=3, x=xp, v=np.zeros((nc * k, 3)), m=m, rho=np.full(nc * k, rho0), h=h,
            part=np.full(nc * k, self.pid, dtype=np.int32),
            gid=gid_offset + np.arange(nc * k, dtype=np.int64),
            active=np.zeros(nc * k, dtype=np.bool_),
        )  # fmt: skip
        self.gid_offset = int(gid_offset)
        self.sph: Any = None
        self.n_converted = 0

    def bind(self, sph: Any) -> None:
        """Attach the SPH part built from :attr:`particles`; the solid calls :meth:`convert`."""
        if sph.distributed:
            raise ValueError("AdaptiveSolidToSPH: the SPH part must live on one rank")
        n = sph.n_owned
        if not np.isin(self.particles.gid, sph.ps.gid[:n]).all():
            raise ValueError("AdaptiveSolidToSPH: the SPH part does not hold the reserve")
        self.sph = sph
        self.solid.on_erode = self.convert

    def convert(self, cells: npt.NDArray[np.int64]) -> None:
        """Replace the cells (being eroded, their state still in place) by their particles."""
        solid, sph = self.solid, self.sph
        k = self.k
        nq_pts = solid.n_points
        xe = solid._x[self._cells[cells]]  # (c, 8, 3)
        ve = solid._v[self._cells[cells]]
        xp = np.einsum("ka,cai->cki", self._n, xe)
        vp = np.einsum("ka,cai->cki", self._n, ve)
        jac = np.einsum("cai,kaj->ckij", xe, self._dn)
        rho = solid.rho0 * self._det0[cells] / np.linalg.det(jac)
        mp = self._mp[cells]  # (c, k)
        # the nodes give up the particles' mass: m_a -= sum_p m_p N_a(xi_p)
        dm = np.einsum("ck,ka->ca", mp, self._n)
        nodes = self._cells[cells]
        m_nodes = solid._m
        ke_nodes = 0.5 * float(np.einsum("ca,cai,cai->", dm, ve, ve))
        np.subtract.at(m_nodes, nodes.ravel(), dm.ravel())
        ke_part = 0.5 * float(np.einsum("ck,cki,cki->", mp, vp, vp))
        solid._energy["eroded_kinetic"] += ke_nodes - ke_part
        # the cells' mean state
        pts = cells[:, None] * nq_pts + np.arange(nq_pts)[None, :]
        s = solid._s[pts].mean(axis=1)
        p = solid._p[pts].mean(axis=1)
        e = solid._e[pts].mean(axis=1)
        hist = solid._hist[pts].mean(axis=1)
        # rows of the reserve particles in the SPH part
        ps = sph.ps
        n = sph.n_owned
        gids = self.gid_offset + (cells[:, None] * k + np.arange(k)[None, :]).ravel()
        order = np.argsort(ps.gid[:n])
        rows = order[np.searchsorted(ps.gid[:n], gids, sorter=order)]
        ps.x[rows] = xp.reshape(-1, 3)
        ps.v[rows] = vp.reshape(-1, 3)
        ps.rho[rows] = rho.reshape(-1)
        ps.s[rows] = np.repeat(s, k, axis=0)
        ps.p[rows] = np.repeat(p, k)
        ps.e[rows] = np.repeat(e, k)
        ps.cs[rows] = np.repeat(solid._c[pts].mean(axis=1), k)
        nh = min(sph.hist.shape[1], hist.shape[1])
        sph.hist[rows, :nh] = np.repeat(hist[:, :nh], k, axis=0)
        ps.eps_p[rows] = sph.hist[rows, 0]
        ps.active[rows] = True
        sph._vlast[rows] = ps.v[rows]
        sph._nlist = None  # the new particles enter the neighbour lists at the next pass
        # the cells' internal energy is now the particles' (m e); the solid forgets it
        ie = float(np.dot(mp.reshape(-1), np.repeat(e, k) - solid._e0))
        solid._energy["internal"] -= ie
        self.n_converted += int(cells.size)
        # nodes without cells keep no mass: fixed, their share is in the particles
        held = np.zeros(m_nodes.shape[0], dtype=np.bool_)
        held[solid._cells[~(solid._eroded | np.isin(np.arange(solid.n_cells), cells))]] = True
        orphan = ~held
        # (not 0: the driver divides by it; the fixed node's velocity stays 0 whatever its f)
        m_nodes[orphan] = np.finfo(float).tiny
        solid._orphan = orphan
