"""Particle generators on uniform lattices with equal masses, and a regularity check.

Lacome (*SPH: a new feature in LS-DYNA*, "SPH/LS-DYNA coupling") asks that "all the particles of a
given neighbourhood need to have the same mass": the particles of one material, which share an
initial density, must share an initial volume, so they have to sit on a uniform mesh ("Mesh 1" of
the paper's Taylor bar) and not on a polar mesh whose cells grow with the radius ("Mesh 2").

* :func:`box` fills a box exactly with a cell-centred lattice (1, 2 and 3D).
* :func:`cylinder`, :func:`disc` and :func:`sphere` keep the points of a uniform cubic lattice that
  lie inside the shape, each with mass ``density * dx**d``, so that the summation density equals
  the input density in the interior. The total mass then differs from ``density * V`` by the
  lattice error, bounded in each docstring by the volume of the tube of half-width
  ``t = sqrt(d) * dx / 2`` around the boundary (a cell whose centre is inside the shape and a point
  of that cell outside it are closer than t, so the segment between them crosses the boundary);
  ``exact_mass=True`` rescales the equal masses so that the total is ``density * V`` exactly.
* :func:`sphere_shells` puts the particles of a ball on concentric shells (golden-spiral points
  on each), so that its surface is a sphere and not the staircase of a cut lattice: a contact
  (Hertz) sees a smooth cap. The masses are the exact shell volumes shared equally on each
  shell; they differ between shells by the rounding of the counts.
* :func:`from_mesh` converts the owned cells of a DOLFINx mesh into particles, ``nq`` per direction
  in each hexahedron or quadrilateral (LS-DYNA's NQ of the solid-to-SPH conversion), with the exact
  sub-cell masses.
* :func:`check_regularity` warns (:class:`IrregularParticlesWarning`) when masses or spacings vary
  within a neighbourhood.

Every generator returns a :class:`~fenics_sph.sph.particles.ParticleSet` of owned particles with
``rho = density``, ``h = h0 = cslh * (particle volume)**(1/d)`` (``cslh * dx`` on a cubic lattice)
and unique global ids. Units are the user's.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from fenics_sph import _checks
from fenics_sph.sph.neighbours import NeighbourMode, build_neighbours
from fenics_sph.sph.particles import ParticleSet

if TYPE_CHECKING:
    from mpi4py import MPI

__all__ = [
    "IrregularParticlesWarning",
    "RegularityReport",
    "box",
    "check_regularity",
    "cylinder",
    "disc",
    "from_mesh",
    "sphere",
    "sphere_shells",
]

# Lattice points handled at once by the shape generators (bounds the size of temporaries).
_CHUNK = 1 << 20


# --- validation ----------------------------------------------------------------------------------
def _positive(fn: str, name: str, value: float) -> float:
    return _checks.real(fn, name, value, gt=0.0)


def _point(fn: str, name: str, value: npt.ArrayLike, dim: int | None = None) -> np.ndarray:
    a = np.atleast_1d(np.asarray(value, dtype=np.float64))
    if a.ndim != 1 or not 1 <= a.size <= 3:
        raise ValueError(f"{fn}: {name} must be a point with 1, 2 or 3 coordinates, got {value!r}")
    if dim is not None and a.size != dim:
        raise ValueError(f"{fn}: {name} must have {dim} coordinates, got {a.size}")
    if not np.isfinite(a).all():
        raise ValueError(f"{fn}: {name} must be finite, got {value!r}")
    return a


def _velocity(fn: str, velocity: npt.ArrayLike | None, dim: int) -> np.ndarray:
    if velocity is None:
        return np.zeros(dim)
    return _point(fn, "velocity", velocity, dim)


def _make_set(
    x: np.ndarray,
    m: np.ndarray | float,
    h: np.ndarray | float,
    *,
    density: float,
    part: int,
    velocity: np.ndarray,
    gid: np.ndarray,
) -> ParticleSet:
    dim = x.shape[1]
    n = x.shape[0]
    return ParticleSet(
        dim=dim,
        x=x,
        v=np.broadcast_to(velocity, (n, dim)),
        m=np.broadcast_to(m, (n,)),
        rho=np.full(n, density),
        h=np.broadcast_to(h, (n,)),
        part=np.full(n, part, dtype=np.int32),
        gid=gid,
    )


# --- MPI helpers ---------------------------------------------------------------------------------
def _block(n: int, comm: MPI.Comm | None) -> tuple[int, int]:
    """This rank's contiguous share [lo, hi) of n items."""
    if comm is None or comm.size == 1:
        return 0, n
    r, s = comm.rank, comm.size
    return r * n // s, (r + 1) * n // s


def _exscan(value: int, comm: MPI.Comm | None) -> int:
    if comm is None or comm.size == 1:
        return 0
    counts = comm.allgather(int(value))
    return int(sum(counts[: comm.rank]))


def _allsum(value: float, comm: MPI.Comm | None) -> float:
    if comm is None or comm.size == 1:
        return value
    return comm.allreduce(value)


# --- lattices ------------------------------------------------------------------------------------
def box(
    lower: npt.ArrayLike,
    upper: npt.ArrayLike,
    *,
    dx: float | npt.ArrayLike,
    density: float,
    part: int = 0,
    cslh: float = 1.2,
    velocity: npt.ArrayLike | None = None,
    gid_start: int = 0,
    comm: MPI.Comm | None = None,
) -> ParticleSet:
    """Fill the box [lower, upper] exactly with a cell-centred lattice of equal-mass particles.

    Along axis a there are ``n_a = max(round(L_a / dx_a), 1)`` particles at spacing
    ``s_a = L_a / n_a`` (so the box is filled exactly and the spacing differs from ``dx`` by at
    most a factor (n_a +- 1/2) / n_a), at ``lower_a + (i + 1/2) s_a``. Every particle has the mass
    ``density * prod(s_a)``, so the total is ``density * prod(L_a)`` to round-off, and the
    smoothing length ``cslh * prod(s_a)**(1/d)`` (the geometric mean of the spacings, i.e. the
    particle volume to the power 1/d, as in :func:`from_mesh`).

    Args:
        lower: (d,) lower corner, d = 1, 2 or 3.
        upper: (d,) upper corner, > lower on every axis.
        dx: target spacing, a scalar or (d,) per axis, > 0.
        density: initial density (> 0), also the particles' ``rho``.
        part: part id.
        cslh: smoothing length over spacing (LS-DYNA's CSLH), > 0.
        velocity: (d,) initial velocity of all particles (default zero).
        gid_start: first global id; ids are ``gid_start`` plus the lattice index in C order.
        comm: when given, the lattice is split into contiguous blocks of its C-order numbering,
            one per rank (the SPH decomposition migrates them later); otherwise this process
            gets all particles.

    Returns:
        The owned particles of this rank.
    """
    fn = "box"
    lo = _point(fn, "lower", lower)
    dim = lo.size
    hi = _point(fn, "upper", upper, dim)
    if not (hi > lo).all():
        raise ValueError(f"{fn}: upper must be > lower on every axis, got lower={lo}, upper={hi}")
    raw = np.asarray(dx)
    if raw.dtype.kind not in "iuf":
        raise TypeError(f"{fn}: dx must be a number or one number per axis, got {dx!r}")
    dxa = raw.astype(np.float64)
    if dxa.shape not in ((), (dim,)) or not (np.isfinite(dxa).all() and (dxa > 0).all()):
        raise ValueError(f"{fn}: dx must be finite and > 0 (a scalar or one per axis), got {dx!r}")
    dxa = np.broadcast_to(dxa, (dim,))
    density = _positive(fn, "density", density)
    cslh = _positive(fn, "cslh", cslh)
    vel = _velocity(fn, velocity, dim)
    length = hi - lo
    n = np.maximum(np.rint(length / dxa), 1).astype(np.int64)
    s = length / n
    vol = float(np.prod(s))
    a, b = _block(int(np.prod(n)), comm)
    lin = np.arange(a, b, dtype=np.int64)
    ijk = np.stack(np.unravel_index(lin, tuple(n)), axis=1)
    x = lo + (ijk + 0.5) * s
    return _make_set(
        x,
        density * vol,
        cslh * vol ** (1.0 / dim),
        density=density,
        part=part,
        velocity=vel,
        gid=gid_start + lin,
    )


def _filtered_lattice(
    origin: np.ndarray,
    spacing: np.ndarray,
    n: np.ndarray,
    inside: Callable[[np.ndarray], np.ndarray],
    comm: MPI.Comm | None,
) -> tuple[np.ndarray, int, int]:
    """Points ``origin + (i + 1/2) * spacing``, 0 <= i < n, kept where ``inside`` is true.

    The bounding lattice is split by its C-order numbering over the ranks and processed in chunks.

    Returns:
        (k, d) local coordinates of this rank's kept points, the number of points kept on lower
        ranks (the offset of the global ids) and the total kept over all ranks.
    """
    a, b = _block(int(np.prod(n)), comm)
    out = []
    for c in range(a, b, _CHUNK):
        lin = np.arange(c, min(c + _CHUNK, b), dtype=np.int64)
        ijk = np.stack(np.unravel_index(lin, tuple(n)), axis=1)
        y = origin + (ijk + 0.5) * spacing
        out.append(y[inside(y)])
    y = np.concatenate(out) if out else np.empty((0, n.size))
    offset = _exscan(y.shape[0], comm)
    total = int(_allsum(y.shape[0], comm))
    return y, offset, total


def _axis_frame(axis: np.ndarray) -> np.ndarray:
    """(3, 3) orthonormal right-handed frame whose third column is the unit vector ``axis``.

    Along a coordinate axis (+-e_k) the frame is a signed permutation of the identity (no
    round-off), so the lattice stays aligned with the coordinate axes.
    """
    a = axis / np.linalg.norm(axis)
    nz = np.flatnonzero(a)
    if nz.size == 1:
        k = int(nz[0])
        e = np.eye(3)
        e1, e2 = e[(k + 1) % 3], e[(k + 2) % 3]
        if a[k] < 0:
            e1, e2 = e2, e1
        return np.column_stack([e1, e2, np.sign(a[k]) * e[k]])
    helper = np.eye(3)[int(np.argmin(np.abs(a)))]
    e1 = helper - (helper @ a) * a
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    return np.column_stack([e1, e2, a])


def cylinder(
    base_center: npt.ArrayLike,
    axis: npt.ArrayLike,
    radius: float,
    length: float,
    *,
    dx: float,
    density: float,
    inner_radius: float = 0.0,
    align_lattice: bool = True,
    exact_mass: bool = False,
    part: int = 0,
    cslh: float = 1.2,
    velocity: npt.ArrayLike | None = None,
    gid_start: int = 0,
    comm: MPI.Comm | None = None,
) -> ParticleSet:
    """A (hollow) 3D cylinder cut out of a uniform cubic lattice (Mesh 1 of Lacome).

    The solid is ``{x : 0 <= (x - c).a <= length, inner_radius <= |radial part| <= radius}`` with
    c = ``base_center`` and a the unit ``axis``.

    With ``align_lattice=True`` (default) the lattice is built in the cylinder's frame (e1, e2, a):
    ``n_z = max(round(length / dx), 1)`` layers at spacing ``dz = length / n_z`` fill the axis
    exactly and, in each layer, the cross-section keeps the points ``(i + 1/2, j + 1/2) * dx`` of
    a square lattice centred on the axis (the frame is a permutation of the coordinate axes when
    ``axis`` is one, otherwise the lattice is rotated). Masses are ``density * dx**2 * dz`` and the
    lattice error is radial only::

        |M - density * V| <= density * length * 4 pi t (radius + inner_radius),  t = dx / sqrt(2)

    (the inner term only when ``inner_radius > 0``; valid for t <= inner_radius).

    With ``align_lattice=False`` the lattice is the global one, ``base_center + (i + 1/2) * dx``
    on each coordinate axis (so several parts can share one lattice), masses are
    ``density * dx**3`` and, with t = sqrt(3) dx / 2, R = radius, r = inner_radius, L = length::

        |M - density * V| <= density * pi * ([(R + t)^2 - (r - t)_+^2] (L + 2 t)
                                             - [(R - t)^2 - (r + t)^2]_+ (L - 2 t))

    (with r - t and r + t replaced by 0 for a solid cylinder).

    Args:
        base_center: (3,) centre of the base disc.
        axis: (3,) direction of the axis (any length > 0).
        radius: outer radius (> 0).
        length: length along the axis (> 0).
        dx: lattice spacing (> 0).
        density: initial density (> 0).
        inner_radius: inner radius of a tube, 0 <= inner_radius < radius.
        align_lattice: build the lattice in the cylinder's own frame (see above).
        exact_mass: rescale the equal masses so that the total is exactly density * V.
        part: part id.
        cslh: smoothing length over spacing (CSLH); h = cslh * (particle volume)**(1/3).
        velocity: (3,) initial velocity (default zero).
        gid_start: first global id; ids are consecutive over ranks in the lattice order.
        comm: when given, the bounding lattice is split over the ranks (see :func:`box`).

    Returns:
        The owned particles of this rank.
    """
    fn = "cylinder"
    c = _point(fn, "base_center", base_center)
    if c.size != 3:
        raise ValueError(
            f"{fn}: the cylinder is 3D (base_center has {c.size} coordinates); "
            "use disc() for a 2D disc or annulus"
        )
    a = _point(fn, "axis", axis, 3)
    if not np.linalg.norm(a) > 0.0:
        raise ValueError(f"{fn}: axis must be a non-zero vector, got {axis!r}")
    a = a / np.linalg.norm(a)
    radius = _positive(fn, "radius", radius)
    length = _positive(fn, "length", length)
    dx = _positive(fn, "dx", dx)
    density = _positive(fn, "density", density)
    cslh = _positive(fn, "cslh", cslh)
    ri = _inner(fn, inner_radius, radius)
    vel = _velocity(fn, velocity, 3)
    volume = math.pi * (radius**2 - ri**2) * length
    if align_lattice:
        frame = _axis_frame(a)
        nr = math.ceil(radius / dx)
        nz = max(round(length / dx), 1)
        dz = length / nz
        spacing = np.array([dx, dx, dz])

        def inside_local(y: np.ndarray) -> np.ndarray:
            r2 = y[:, 0] ** 2 + y[:, 1] ** 2
            return (r2 <= radius**2) & (r2 >= ri**2)

        y, offset, total = _filtered_lattice(
            np.array([-nr * dx, -nr * dx, 0.0]),
            spacing,
            np.array([2 * nr, 2 * nr, nz]),
            inside_local,
            comm,
        )
        x = c + y @ frame.T
    else:
        spacing = np.full(3, dx)
        # Bounding box of the cylinder: base and top discs extend radius * sqrt(1 - a_k^2).
        ext = radius * np.sqrt(np.clip(1.0 - a**2, 0.0, None))
        ends = np.stack([c, c + length * a])
        blo, bhi = ends.min(axis=0) - ext, ends.max(axis=0) + ext
        ilo = np.floor((blo - c) / dx - 0.5).astype(np.int64)
        ihi = np.ceil((bhi - c) / dx - 0.5).astype(np.int64) + 1

        def inside_global(y: np.ndarray) -> np.ndarray:
            w = y @ a
            r2 = np.einsum("ij,ij->i", y, y) - w**2
            return (w >= 0.0) & (w <= length) & (r2 <= radius**2) & (r2 >= ri**2)

        y, offset, total = _filtered_lattice(ilo * dx, spacing, ihi - ilo, inside_global, comm)
        x = c + y
    return _shape_set(
        x,
        offset,
        total,
        volume=volume,
        spacing=spacing,
        density=density,
        exact_mass=exact_mass,
        part=part,
        cslh=cslh,
        velocity=vel,
        gid_start=gid_start,
    )


def disc(
    center: npt.ArrayLike,
    radius: float,
    *,
    dx: float,
    density: float,
    inner_radius: float = 0.0,
    exact_mass: bool = False,
    part: int = 0,
    cslh: float = 1.2,
    velocity: npt.ArrayLike | None = None,
    gid_start: int = 0,
    comm: MPI.Comm | None = None,
) -> ParticleSet:
    """A 2D disc or annulus cut out of the square lattice ``center + (i + 1/2, j + 1/2) * dx``.

    Keeps the lattice points with ``inner_radius <= |x - center| <= radius``, each of mass
    ``density * dx**2`` and smoothing length ``cslh * dx``. With t = dx / sqrt(2) the total mass
    obeys::

        |M - density * pi (R^2 - r^2)| <= density * 4 pi t (R + r)

    (the r term only for an annulus, valid when t <= r). ``exact_mass=True`` rescales the equal
    masses to the exact total.

    Args:
        center: (2,) centre.
        radius: outer radius R (> 0).
        dx: lattice spacing (> 0).
        density: initial density (> 0).
        inner_radius: inner radius r of an annulus, 0 <= r < R (for example 3 and 4 for the
            rubber rings).
        exact_mass: rescale the equal masses so that the total is exactly density * area.
        part: part id.
        cslh: smoothing length over spacing (CSLH).
        velocity: (2,) initial velocity (default zero).
        gid_start: first global id.
        comm: when given, the bounding lattice is split over the ranks (see :func:`box`).

    Returns:
        The owned particles of this rank.
    """
    fn = "disc"
    c = _point(fn, "center", center, 2)
    radius = _positive(fn, "radius", radius)
    dx = _positive(fn, "dx", dx)
    density = _positive(fn, "density", density)
    cslh = _positive(fn, "cslh", cslh)
    ri = _inner(fn, inner_radius, radius)
    vel = _velocity(fn, velocity, 2)
    nr = math.ceil(radius / dx)

    def inside(y: np.ndarray) -> np.ndarray:
        r2 = np.einsum("ij,ij->i", y, y)
        return (r2 <= radius**2) & (r2 >= ri**2)

    y, offset, total = _filtered_lattice(
        np.full(2, -nr * dx), np.full(2, dx), np.full(2, 2 * nr), inside, comm
    )
    volume = math.pi * (radius**2 - ri**2)
    return _shape_set(
        c + y,
        offset,
        total,
        volume=volume,
        spacing=np.full(2, dx),
        density=density,
        exact_mass=exact_mass,
        part=part,
        cslh=cslh,
        velocity=vel,
        gid_start=gid_start,
    )


def sphere(
    center: npt.ArrayLike,
    radius: float,
    *,
    dx: float,
    density: float,
    exact_mass: bool = False,
    part: int = 0,
    cslh: float = 1.2,
    velocity: npt.ArrayLike | None = None,
    gid_start: int = 0,
    comm: MPI.Comm | None = None,
) -> ParticleSet:
    """A ball (a sphere in 3D, a circle in 2D, a segment in 1D) cut out of a cubic lattice.

    Keeps the points of ``center + (i + 1/2) * dx`` (every axis) with ``|x - center| <= radius``,
    each of mass ``density * dx**d`` and smoothing length ``cslh * dx``. With t = sqrt(d) dx / 2
    and omega_d = 2, pi, 4 pi / 3 the volume of the unit ball, the total mass obeys::

        |M - density * omega_d R^d| <= density * omega_d ((R + t)^d - (R - t)_+^d)

    ``exact_mass=True`` rescales the equal masses to the exact total.

    Args:
        center: (d,) centre, d = 1, 2 or 3.
        radius: radius R (> 0).
        dx: lattice spacing (> 0).
        density: initial density (> 0).
        exact_mass: rescale the equal masses so that the total is exactly density * V.
        part: part id.
        cslh: smoothing length over spacing (CSLH).
        velocity: (d,) initial velocity (default zero).
        gid_start: first global id.
        comm: when given, the bounding lattice is split over the ranks (see :func:`box`).

    Returns:
        The owned particles of this rank.
    """
    fn = "sphere"
    c = _point(fn, "center", center)
    dim = c.size
    radius = _positive(fn, "radius", radius)
    dx = _positive(fn, "dx", dx)
    density = _positive(fn, "density", density)
    cslh = _positive(fn, "cslh", cslh)
    vel = _velocity(fn, velocity, dim)
    nr = math.ceil(radius / dx)

    def inside(y: np.ndarray) -> np.ndarray:
        return np.einsum("ij,ij->i", y, y) <= radius**2

    y, offset, total = _filtered_lattice(
        np.full(dim, -nr * dx), np.full(dim, dx), np.full(dim, 2 * nr), inside, comm
    )
    volume = (2.0, math.pi, 4.0 * math.pi / 3.0)[dim - 1] * radius**dim
    return _shape_set(
        c + y,
        offset,
        total,
        volume=volume,
        spacing=np.full(dim, dx),
        density=density,
        exact_mass=exact_mass,
        part=part,
        cslh=cslh,
        velocity=vel,
        gid_start=gid_start,
    )


def sphere_shells(
    center: npt.ArrayLike,
    radius: float,
    *,
    dx: float,
    density: float,
    part: int = 0,
    cslh: float = 1.2,
    velocity: npt.ArrayLike | None = None,
    gid_start: int = 0,
) -> ParticleSet:
    """A 3D ball of particles on concentric shells, its outer layer a sphere.

    With N = max(1, round(R / dx)) shells of thickness dr = R / N, shell k (k = 0 .. N-1) holds
    n_k = max(1, round(V_k / dr^3)) points at radius (k + 1/2) dr, V_k = 4 pi / 3 ((k + 1)^3 -
    k^3) dr^3 its exact volume, placed on a golden-spiral (Fibonacci) lattice (rotated by the
    golden angle from one shell to the next, so that no radial lines of particles form), each
    of mass ``density * V_k / n_k`` and smoothing length ``cslh * (V_k / n_k)^(1/3)``. The total
    mass is ``density * 4 pi R^3 / 3`` exactly; the outermost points lie on the sphere of radius
    R - dr / 2 (the cut lattice of :func:`sphere` has a flat face of about 16 points at its pole
    at R / dx = 6). The particle volumes differ from dr^3 by at most the rounding of n_k (under
    3 % from the third shell on, 1/(2 n_k) relative).

    Args:
        center: (3,) centre.
        radius: radius R (> 0).
        dx: the target spacing (> 0): the shell thickness is R / round(R / dx).
        density: initial density (> 0).
        part: part id.
        cslh: smoothing length over the particle's own spacing (CSLH).
        velocity: (3,) initial velocity (default zero).
        gid_start: first global id.

    Returns:
        All the particles (serial: the caller distributes them).
    """
    fn = "sphere_shells"
    c = _point(fn, "center", center, 3)
    radius = _positive(fn, "radius", radius)
    dx = _positive(fn, "dx", dx)
    density = _positive(fn, "density", density)
    cslh = _positive(fn, "cslh", cslh)
    vel = _velocity(fn, velocity, 3)
    nsh = max(1, round(radius / dx))
    dr = radius / nsh
    golden = math.pi * (3.0 - math.sqrt(5.0))
    xs: list[np.ndarray] = []
    vols: list[np.ndarray] = []
    for k in range(nsh):
        vk = 4.0 * math.pi / 3.0 * ((k + 1) ** 3 - k**3) * dr**3
        nk = max(1, round(vk / dr**3))
        rk = (k + 0.5) * dr
        j = np.arange(nk, dtype=np.float64)
        z = 1.0 - (2.0 * j + 1.0) / nk
        rho_xy = np.sqrt(np.maximum(1.0 - z * z, 0.0))
        phi = golden * j + golden * k
        xs.append(rk * np.column_stack([rho_xy * np.cos(phi), rho_xy * np.sin(phi), z]))
        vols.append(np.full(nk, vk / nk))
    x = c + np.concatenate(xs)
    vol = np.concatenate(vols)
    return _make_set(
        x,
        density * vol,
        cslh * np.cbrt(vol),
        density=density,
        part=part,
        velocity=vel,
        gid=gid_start + np.arange(x.shape[0], dtype=np.int64),
    )


def _inner(fn: str, inner_radius: float, radius: float) -> float:
    ri = float(inner_radius)
    if not (math.isfinite(ri) and 0.0 <= ri < radius):
        raise ValueError(f"{fn}: inner_radius must be in [0, {radius}), got {inner_radius!r}")
    return ri


def _shape_set(
    x: np.ndarray,
    offset: int,
    total: int,
    *,
    volume: float,
    spacing: np.ndarray,
    density: float,
    exact_mass: bool,
    part: int,
    cslh: float,
    velocity: np.ndarray,
    gid_start: int,
) -> ParticleSet:
    if total == 0:
        raise ValueError(
            f"no lattice point falls inside the shape (volume {volume}); decrease dx "
            f"(got {spacing.max()})"
        )
    vol = float(np.prod(spacing))
    m = density * volume / total if exact_mass else density * vol
    return _make_set(
        x,
        m,
        cslh * vol ** (1.0 / spacing.size),
        density=density,
        part=part,
        velocity=velocity,
        gid=gid_start + offset + np.arange(x.shape[0], dtype=np.int64),
    )


# --- DOLFINx meshes ------------------------------------------------------------------------------
_TENSOR_CELLS = ("interval", "quadrilateral", "hexahedron")
_SIMPLEX_CELLS = ("interval", "triangle", "tetrahedron")


def from_mesh(
    msh: Any,
    *,
    density: float,
    nq: int = 1,
    part: int = 0,
    cslh: float = 1.2,
    velocity: npt.ArrayLike | None = None,
    gid_start: int = 0,
) -> ParticleSet:
    """Particles from the owned cells of a DOLFINx mesh (LS-DYNA's solid-to-SPH conversion).

    A hexahedron (quadrilateral, interval) becomes ``nq**d`` particles: the reference cell is cut
    into the tensor grid of ``nq`` sub-cells per direction, each particle sits at the image of its
    sub-cell's centre under the cell's coordinate map, and its mass is
    ``density * int_{sub-cell} |det J| dX``, integrated exactly by a Gauss rule of the degree of
    det J (any Lagrange geometry degree), so that the masses of a cell sum to ``density`` times
    its volume. A simplex becomes one particle at the image of its reference centroid with the
    cell's mass (``nq`` must be 1). The smoothing length is ``cslh * (sub-cell volume)**(1/d)``.

    Particle ``k`` of the cell with global index ``g`` (from the cell index map) has the global id
    ``gid_start + g * nq**d + k``, unique over the ranks of ``msh.comm``; no communication is
    needed.

    Args:
        msh: a ``dolfinx.mesh.Mesh`` whose topological and geometric dimensions agree.
        density: initial density (> 0).
        nq: particles per direction in each tensor-product cell (1, 2, 3, ...).
        part: part id.
        cslh: smoothing length over the particle size (CSLH).
        velocity: (gdim,) initial velocity (default zero).
        gid_start: offset of the global ids.

    Returns:
        The particles of this rank's owned cells, ordered cell by cell.
    """
    import basix

    fn = "from_mesh"
    density = _positive(fn, "density", density)
    cslh = _positive(fn, "cslh", cslh)
    if int(nq) != nq or nq < 1:
        raise ValueError(f"{fn}: nq must be an integer >= 1, got {nq!r}")
    nq = int(nq)
    tdim, gdim = msh.topology.dim, msh.geometry.dim
    if tdim != gdim:
        raise ValueError(
            f"{fn}: the mesh has topological dimension {tdim} but geometric dimension {gdim}; "
            "particles need a volume mesh (tdim == gdim)"
        )
    vel = _velocity(fn, velocity, gdim)
    cell = msh.topology.cell_type.name
    tensor = cell in _TENSOR_CELLS
    if not tensor and cell not in _SIMPLEX_CELLS:
        raise ValueError(f"{fn}: unsupported cell type {cell}")
    if cell not in _TENSOR_CELLS and nq != 1:
        raise ValueError(
            f"{fn}: nq={nq} is only available for quadrilaterals and hexahedra; a {cell} mesh "
            "gives one particle per cell (nq=1)"
        )
    cmap = msh.geometry.cmaps[0]
    bcell = basix.CellType[cell]
    element = basix.create_element(
        basix.ElementFamily.P, bcell, cmap.degree, basix.LagrangeVariant(cmap.variant)
    )
    imap = msh.topology.index_map(tdim)
    ncells = imap.size_local
    coords = msh.geometry.x[:, :gdim][msh.geometry.dofmaps[0][:ncells]]  # (nc, ndofs, gdim)

    # det J has degree <= d k - 1 per variable on tensor cells and d (k - 1) on simplices.
    k = cmap.degree
    qdeg = max(tdim * k - 1 if tensor else tdim * (k - 1), 1)
    qx, qw = (np.asarray(a, dtype=np.float64) for a in basix.make_quadrature(bcell, qdeg))
    if tensor:
        sub = np.stack(np.unravel_index(np.arange(nq**tdim), (nq,) * tdim), axis=1)
        sub = sub.astype(np.float64)  # (nsub, tdim) lower corners of the sub-cells, in 1/nq
        centres = (sub + 0.5) / nq
    else:
        sub = np.zeros((1, tdim))
        centres = np.full((1, tdim), 1.0 / (tdim + 1))
    nsub = sub.shape[0]
    scale = 1.0 if not tensor else 1.0 / nq
    mass = np.empty((ncells, nsub))
    x = np.empty((ncells, nsub, gdim))
    for s in range(nsub):  # at most nq^d sub-cells: the loop is over a cell's pattern, not cells
        pts = sub[s] * scale + qx * scale
        dphi = np.asarray(element.tabulate(1, pts))[1:, :, :, 0]  # (tdim, nqp, ndofs)
        jac = np.einsum("cng,rqn->cqgr", coords, dphi)  # (nc, nqp, gdim, tdim)
        detj = np.abs(np.linalg.det(jac)) if ncells else np.zeros((0, qw.size))
        mass[:, s] = density * (detj @ qw) * scale**tdim
        phi = np.asarray(element.tabulate(0, centres[s : s + 1]))[0, 0, :, 0]  # (ndofs,)
        x[:, s] = np.einsum("cng,n->cg", coords, phi)
    if ncells and not (mass > 0.0).all():
        c = int(np.flatnonzero((mass <= 0.0).any(axis=1))[0])
        raise ValueError(f"{fn}: cell {imap.local_range[0] + c} has zero volume")
    gcell = imap.local_range[0] + np.arange(ncells, dtype=np.int64)
    gid = gid_start + (gcell[:, None] * nsub + np.arange(nsub, dtype=np.int64)).ravel()
    m = mass.ravel()
    return _make_set(
        x.reshape(-1, gdim),
        m,
        cslh * (m / density) ** (1.0 / tdim),
        density=density,
        part=part,
        velocity=vel,
        gid=gid,
    )


# --- regularity ----------------------------------------------------------------------------------
class IrregularParticlesWarning(UserWarning):
    """Masses or spacings vary within neighbourhoods of a part (Lacome's Mesh 2 situation)."""


@dataclass(frozen=True)
class RegularityReport:
    """Regularity of each part's particle masses and nearest-neighbour spacings.

    For an owned particle i, N(i) is i with its neighbours of the same part within
    ``support * h_i``; its mass spread is ``max_{N(i)} m / min_{N(i)} m - 1`` and its spacing
    spread the same ratio of the nearest-neighbour distances s_j (the distance from j to its
    closest neighbour of the same part). A particle is irregular when either spread exceeds
    ``tol``; an isolated particle (no neighbour within the support) counts as irregular too.

    Attributes:
        parts: (k,) int32 part ids, sorted.
        n_particles: (k,) int64 owned particles of each part (summed over ranks).
        mass_spread: (k,) float64 largest mass spread of each part.
        spacing_spread: (k,) float64 largest spacing spread of each part.
        n_irregular: (k,) int64 particles whose spread exceeds ``tol`` (or that are isolated).
        n_isolated: (k,) int64 particles without any neighbour of their part.
        tol: the tolerance used.
    """

    parts: np.ndarray
    n_particles: np.ndarray
    mass_spread: np.ndarray
    spacing_spread: np.ndarray
    n_irregular: np.ndarray
    n_isolated: np.ndarray
    tol: float

    @property
    def regular(self) -> bool:
        """True when no particle of any checked part is irregular."""
        return not bool(self.n_irregular.any())

    @property
    def irregular_parts(self) -> np.ndarray:
        """(j,) int32 ids of the parts with irregular particles."""
        return self.parts[self.n_irregular > 0]


def check_regularity(
    particles: ParticleSet,
    *,
    part: int | None = None,
    tol: float = 0.05,
    support: float = 2.0,
    comm: MPI.Comm | None = None,
) -> RegularityReport:
    """Compare the masses and spacings of neighbouring particles, part by part, and warn.

    Lacome: "all the particles of a given neighbourhood need to have the same mass", so a part
    should be a uniform lattice (Mesh 1), not a polar mesh (Mesh 2). For each part an
    :class:`IrregularParticlesWarning` names the part, its largest mass spread
    (max / min - 1 over a neighbourhood) and spacing spread, and how many particles exceed
    ``tol``. Neighbours are searched among all particles (owned and ghosts) with
    :func:`~fenics_sph.sph.neighbours.build_neighbours` (gather mode, radius ``support * h_i``);
    only owned, active particles are checked, and only neighbours of their own part count.

    Args:
        particles: the particle set (ghosts, if any, after the owned particles).
        part: check only this part (default: every part present on any rank).
        tol: allowed relative spread (> 0).
        support: neighbourhood radius in units of h (> 0; 2 for the cubic spline).
        comm: when given, the figures are reduced over its ranks before warning, so that every
            rank warns alike (collective: call it on all ranks).

    Returns:
        The per-part figures (see :class:`RegularityReport`).
    """
    fn = "check_regularity"
    tol = _positive(fn, "tol", tol)
    support = _positive(fn, "support", support)
    ps = particles
    no = ps.n_owned
    nl = build_neighbours(ps.x, ps.h, support=support, mode=NeighbourMode.GATHER)
    counts = np.diff(nl.offsets)
    rows = np.repeat(np.arange(ps.n, dtype=np.int64), counts)
    cols = nl.indices[: nl.n_pairs].astype(np.int64)
    same = (ps.part[rows] == ps.part[cols]) & ps.active[rows] & ps.active[cols]
    rows, cols = rows[same], cols[same]
    dist = np.linalg.norm(ps.x[rows] - ps.x[cols], axis=1)
    spacing = np.full(ps.n, np.inf)
    np.minimum.at(spacing, rows, dist)
    isolated = ~np.isfinite(spacing)
    # Spreads over N(i) = {i} + neighbours; isolated neighbours' spacings are left out.
    sp = np.where(isolated, np.nan, spacing)
    m_max, m_min = ps.m.copy(), ps.m.copy()
    np.maximum.at(m_max, rows, ps.m[cols])
    np.minimum.at(m_min, rows, ps.m[cols])
    s_max, s_min = sp.copy(), sp.copy()
    spc = sp[cols]
    ok = np.isfinite(spc)
    np.fmax.at(s_max, rows[ok], spc[ok])
    np.fmin.at(s_min, rows[ok], spc[ok])
    mass_spread = m_max / m_min - 1.0
    with np.errstate(invalid="ignore"):
        spacing_spread = np.where(isolated, 0.0, s_max / s_min - 1.0)
    bad = isolated | (mass_spread > tol) | (spacing_spread > tol)

    owned = np.zeros(ps.n, dtype=bool)
    owned[:no] = ps.active[:no]
    local_parts = np.unique(ps.part[owned])
    if comm is not None and comm.size > 1:
        local_parts = np.unique(np.concatenate(comm.allgather(local_parts)))
    parts = local_parts if part is None else np.array([part], dtype=np.int32)
    parts = parts.astype(np.int32)
    k = parts.size
    stats = np.zeros((k, 5))
    for p_idx, p in enumerate(parts):  # loop over parts, not particles
        sel = owned & (ps.part == p)
        stats[p_idx] = (
            sel.sum(),
            mass_spread[sel].max(initial=0.0),
            spacing_spread[sel].max(initial=0.0),
            bad[sel].sum(),
            isolated[sel].sum(),
        )
    if comm is not None and comm.size > 1:
        from mpi4py import MPI

        sums = np.ascontiguousarray(stats[:, [0, 3, 4]])
        maxs = np.ascontiguousarray(stats[:, [1, 2]])
        comm.Allreduce(MPI.IN_PLACE, sums, op=MPI.SUM)
        comm.Allreduce(MPI.IN_PLACE, maxs, op=MPI.MAX)
        stats[:, [0, 3, 4]] = sums
        stats[:, [1, 2]] = maxs
    report = RegularityReport(
        parts=parts,
        n_particles=stats[:, 0].astype(np.int64),
        mass_spread=stats[:, 1],
        spacing_spread=stats[:, 2],
        n_irregular=stats[:, 3].astype(np.int64),
        n_isolated=stats[:, 4].astype(np.int64),
        tol=tol,
    )
    for i, p in enumerate(parts):
        if report.n_irregular[i] > 0:
            warnings.warn(
                f"part {p}: irregular particles: mass spread {report.mass_spread[i]:.3g}, "
                f"spacing spread {report.spacing_spread[i]:.3g} (max/min - 1 over a "
                f"neighbourhood); {report.n_irregular[i]} of {report.n_particles[i]} particles "
                f"exceed tol={tol:g}"
                + (f", {report.n_isolated[i]} have no neighbour" if report.n_isolated[i] else "")
                + "; the particles of a neighbourhood need the same mass: generate the part on a "
                "uniform lattice (Mesh 1)",
                category=IrregularParticlesWarning,
                stacklevel=2,
            )
    return report
