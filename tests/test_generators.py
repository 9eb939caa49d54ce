"""Tests of the lattice generators (Mesh 1 of Lacome) and of the regularity check."""

from __future__ import annotations

import math
import warnings

from mpi4py import MPI

import numpy as np
import pytest

from fenics_sph.sph import generators as gen
from fenics_sph.sph.kernels import CUBIC_SPLINE
from fenics_sph.sph.particles import ParticleSet

EPS = np.finfo(float).eps
WORLD = MPI.COMM_WORLD


def _total(p: ParticleSet, comm: MPI.Comm | None = None) -> float:
    s = float(p.m[: p.n_owned].sum())
    return s if comm is None else comm.allreduce(s)


# --- box -----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("lower", "upper", "dx"),
    [
        ([0.0], [1.3], 0.1),
        ([-1.0, 0.5], [2.0, 1.25], 0.07),
        ([0.0, 0.0, 0.0], [1.0, 2.0, 0.35], 0.1),
        ([0.0, 0.0, 0.0], [1.0, 2.0, 0.35], [0.1, 0.3, 0.05]),
    ],
)
def test_box_fills_exactly_with_equal_masses(lower, upper, dx):
    density = 7.85e3
    p = gen.box(lower, upper, dx=dx, density=density, part=3, gid_start=100)
    lo, hi = np.array(lower), np.array(upper)
    dim = lo.size
    n = np.maximum(np.rint((hi - lo) / np.broadcast_to(dx, (dim,))), 1).astype(int)
    s = (hi - lo) / n
    assert p.n == np.prod(n)
    assert np.ptp(p.m) == 0.0
    assert abs(_total(p) / (density * np.prod(hi - lo)) - 1.0) < 1e-12
    # Cell-centred: the first and last particles sit half a spacing inside the faces.
    np.testing.assert_allclose(p.x.min(axis=0), lo + 0.5 * s, rtol=0, atol=1e-14)
    np.testing.assert_allclose(p.x.max(axis=0), hi - 0.5 * s, rtol=0, atol=1e-14)
    np.testing.assert_allclose(p.h, 1.2 * np.prod(s) ** (1.0 / dim), rtol=1e-14)
    assert (p.part == 3).all()
    np.testing.assert_array_equal(p.gid, 100 + np.arange(p.n))
    np.testing.assert_array_equal(p.rho, density)


def test_box_thin_axis_keeps_one_layer_and_velocity():
    p = gen.box([0, 0], [1.0, 0.01], dx=0.1, density=1.0, velocity=[2.0, -1.0])
    assert p.n == 10
    np.testing.assert_allclose(p.x[:, 1], 0.005)
    np.testing.assert_array_equal(p.v, np.tile([2.0, -1.0], (10, 1)))
    assert abs(_total(p) - 0.01) < 1e-15


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_summation_density_of_box_interior(dim):
    """sum_j m_j W(x_i - x_j, h_i) (self included) at particles >= 2h from the faces.

    An interior particle sees the infinite lattice, so the sum is density times the lattice sum
    S = sum_{k in Z^d} theta(|k| / c) / c^d with c = CSLH = 1.2, the same for every interior
    particle and independent of dx. In 1D the Poisson summation formula gives S exactly: the
    cubic spline is the B-spline M4 of knot spacing h, whose Fourier transform is
    (sin(w h / 2) / (w h / 2))^4, so S = 1 + 2 sum_{k>=1} sinc(k c)^4 (about 1 + 1.8e-3).
    """
    density, c = 3.0, 1.2
    k = np.arange(-3, 4)
    grid = np.stack(np.meshgrid(*[k] * dim, indexing="ij"), axis=-1).reshape(-1, dim)
    s_lattice = CUBIC_SPLINE.w(np.linalg.norm(grid, axis=1), c, dim).sum() * 1.0
    if dim == 1:
        kk = np.arange(1, 200_001)
        poisson = 1.0 + 2.0 * np.sum(np.sinc(kk * c) ** 4)
        assert abs(s_lattice - poisson) < 1e-12
        assert 1.5e-3 < s_lattice - 1.0 < 2e-3
    # The lattice-sum error of the cubic spline at h = 1.2 dx is below 2e-3 in 1D (above) and
    # measured at -2.4e-4 (2D) and 8.1e-4 (3D).
    assert abs(s_lattice - 1.0) < (2e-3 if dim == 1 else 1e-3)
    for n in (9, 13):
        p = gen.box([0.0] * dim, [1.0] * dim, dx=1.0 / n, density=density)
        h = p.h[0]
        inner = np.flatnonzero(np.all((p.x > 2 * h) & (p.x < 1 - 2 * h), axis=1))
        assert inner.size > 0
        r = np.linalg.norm(p.x[inner, None, :] - p.x[None, :, :], axis=-1)
        rho = (p.m[None, :] * CUBIC_SPLINE.w(r, p.h[inner, None], dim)).sum(axis=1)
        np.testing.assert_allclose(rho, density * s_lattice, rtol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"lower": [0, 0], "upper": [1, 0], "dx": 0.1, "density": 1.0}, "upper"),
        ({"lower": [0, 0], "upper": [1, 1], "dx": 0.0, "density": 1.0}, "dx"),
        ({"lower": [0, 0], "upper": [1, 1], "dx": [0.1, -0.1], "density": 1.0}, "dx"),
        ({"lower": [0, 0], "upper": [1, 1], "dx": float("nan"), "density": 1.0}, "dx"),
        ({"lower": [0, 0], "upper": [1, 1], "dx": 0.1, "density": -1.0}, "density"),
        ({"lower": [0, 0], "upper": [1, 1], "dx": 0.1, "density": float("nan")}, "density"),
        ({"lower": [0, 0], "upper": [1, 1], "dx": 0.1, "density": 1.0, "cslh": 0.0}, "cslh"),
        ({"lower": [0, float("nan")], "upper": [1, 1], "dx": 0.1, "density": 1.0}, "lower"),
        ({"lower": [0, 0], "upper": [1, 1, 1], "dx": 0.1, "density": 1.0}, "upper"),
        (
            {"lower": [0, 0], "upper": [1, 1], "dx": 0.1, "density": 1.0, "velocity": [1]},
            "velocity",
        ),
    ],
)
def test_box_bad_input(kwargs, name):
    lower, upper = kwargs.pop("lower"), kwargs.pop("upper")
    with pytest.raises(ValueError, match=rf"box: {name}"):
        gen.box(lower, upper, **kwargs)


def test_shapes_bad_input():
    with pytest.raises(ValueError, match="cylinder: the cylinder is 3D"):
        gen.cylinder([0, 0], [0, 1], 1.0, 1.0, dx=0.1, density=1.0)
    with pytest.raises(ValueError, match="cylinder: axis"):
        gen.cylinder([0, 0, 0], [0, 0, 0], 1.0, 1.0, dx=0.1, density=1.0)
    with pytest.raises(ValueError, match="cylinder: length"):
        gen.cylinder([0, 0, 0], [0, 0, 1], 1.0, -1.0, dx=0.1, density=1.0)
    with pytest.raises(ValueError, match="disc: inner_radius"):
        gen.disc([0, 0], 1.0, inner_radius=1.0, dx=0.1, density=1.0)
    with pytest.raises(ValueError, match="disc: center"):
        gen.disc([0, 0, 0], 1.0, dx=0.1, density=1.0)
    with pytest.raises(ValueError, match="sphere: radius"):
        gen.sphere([0, 0, 0], 0.0, dx=0.1, density=1.0)
    with pytest.raises(ValueError, match="no lattice point"):
        gen.disc([0, 0], 1.0, inner_radius=0.99, dx=0.5, density=1.0)


# --- cylinder, disc, sphere ----------------------------------------------------------------------
def _tube_cylinder(radius, inner, length, t_r, t_ax):
    """Volume of the t-tube around the boundary of a (hollow) cylinder (see cylinder())."""
    r_out_lo = max(inner - t_r, 0.0) if inner > 0 else 0.0
    r_in_hi = inner + t_r if inner > 0 else 0.0
    outer = math.pi * ((radius + t_r) ** 2 - r_out_lo**2) * (length + 2 * t_ax)
    core = math.pi * max(max(radius - t_r, 0.0) ** 2 - r_in_hi**2, 0.0) * max(length - 2 * t_ax, 0)
    return outer - core


SHAPES = {
    "sphere3": (
        lambda dx: gen.sphere([0.3, -1.0, 2.0], 1.0, dx=dx, density=2.0),
        4.0 / 3.0 * math.pi,
        lambda dx: 4.0 / 3.0 * math.pi * ((1 + 3**0.5 / 2 * dx) ** 3 - (1 - 3**0.5 / 2 * dx) ** 3),
    ),
    "circle": (
        lambda dx: gen.sphere([0.0, 0.0], 1.0, dx=dx, density=2.0),
        math.pi,
        lambda dx: 4.0 * math.pi * dx / 2**0.5,
    ),
    "annulus": (
        lambda dx: gen.disc([1.0, 2.0], 4.0, inner_radius=3.0, dx=4 * dx, density=2.0),
        7.0 * math.pi,
        lambda dx: 4.0 * math.pi * 4 * dx / 2**0.5 * 7.0,
    ),
    "cylinder_y": (
        lambda dx: gen.cylinder([0, 0, 0], [0, 3, 0], 1.0, 2.0, dx=dx, density=2.0),
        2.0 * math.pi,
        lambda dx: _tube_cylinder(1.0, 0.0, 2.0, dx / 2**0.5, 0.0),
    ),
    "tube_oblique": (
        lambda dx: gen.cylinder(
            [0, 0, 0], [1, 2, 2], 1.0, 2.0, inner_radius=0.4, dx=dx, density=2.0
        ),
        2.0 * math.pi * (1 - 0.16),
        lambda dx: _tube_cylinder(1.0, 0.4, 2.0, dx / 2**0.5, 0.0),
    ),
    "cylinder_global_lattice": (
        lambda dx: gen.cylinder(
            [0, 0, 0], [1, 1, 0], 1.0, 2.0, dx=dx, density=2.0, align_lattice=False
        ),
        2.0 * math.pi,
        lambda dx: _tube_cylinder(1.0, 0.0, 2.0, 3**0.5 / 2 * dx, 3**0.5 / 2 * dx),
    ),
}


# Observed-rate floor for curved boundaries: at least the Gauss circle problem's (van der Corput:
# lattice-count error O(R^(2/3)), so relative error O(dx^(4/3)); the ball in 3D does better), less
# 0.13 for the fluctuations of lattice counts (measured 1.44-2.09 with 7 to 11 samples a level).
# The planar caps of a cylinder cut out of the global lattice at the rational normal (1, 1, 0)
# give a coherent O(dx) error whose fitted rate fluctuates (0.7-1.1): for it the pointwise bound,
# itself O(dx), is the convergence check.
MIN_RATE = {"cylinder_global_lattice": None}


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_shape_mass_within_lattice_bound_and_converges(name):
    make, volume, bound = SHAPES[name]
    density = 2.0
    levels = np.array([1.0 / 6, 1.0 / 12, 1.0 / 24])
    mean_err = []
    for dx0 in levels:
        errs = []
        # Lattice counts fluctuate with dx: average |error| over dx within +-15 % of dx0.
        for dx in dx0 * np.linspace(0.85, 1.15, 7):
            p = make(dx)
            assert np.ptp(p.m) == 0.0
            err = abs(_total(p) - density * volume)
            assert err <= density * bound(dx)
            errs.append(err / (density * volume))
        mean_err.append(np.mean(errs))
    rate = np.polyfit(np.log(levels), np.log(mean_err), 1)[0]
    if MIN_RATE.get(name, 1.2) is not None:
        assert rate > MIN_RATE.get(name, 1.2)
    assert mean_err[-1] < mean_err[0]


def test_shape_masses_are_lattice_cells():
    assert gen.sphere([0, 0, 0], 1.0, dx=0.1, density=2.0).m[0] == pytest.approx(2e-3, 1e-14)
    p = gen.disc([0, 0], 4.0, inner_radius=3.0, dx=0.2, density=2.0)
    assert p.m[0] == pytest.approx(0.08, rel=1e-14) and p.h[0] == pytest.approx(0.24, rel=1e-14)
    r = np.linalg.norm(p.x, axis=1)
    assert r.min() >= 3.0 and r.max() <= 4.0
    q = gen.sphere([0.5], 1.0, dx=0.1, density=2.0)  # a segment in 1D: exactly 20 cells
    assert q.n == 20 and _total(q) == pytest.approx(4.0, rel=1e-14)


def test_exact_mass_rescales_equal_masses():
    p = gen.sphere([0, 0, 0], 1.0, dx=0.15, density=3.0, exact_mass=True)
    assert np.ptp(p.m) < 1e-18
    assert abs(_total(p) / (3.0 * 4.0 / 3.0 * math.pi) - 1.0) < 1e-12
    q = gen.disc([0, 0], 4.0, inner_radius=3.0, dx=0.2, density=1.0, exact_mass=True)
    assert abs(_total(q) / (7.0 * math.pi) - 1.0) < 1e-12
    c = gen.cylinder([0, 0, 0], [0, 0, 1], 1.0, 2.0, dx=0.1, density=1.0, exact_mass=True)
    assert abs(_total(c) / (2.0 * math.pi) - 1.0) < 1e-12


def test_cylinder_lattice_follows_axis():
    """The cylinder's own lattice: layers fill the axis exactly, spacing dx across it."""
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    c0 = np.array([1.0, -2.0, 0.5])
    p = gen.cylinder(c0, 3 * axis, 0.5, 1.05, dx=0.1, density=1.0, part=4)
    w = (p.x - c0) @ axis
    layers = np.unique(np.round(w, 12))
    dz = 1.05 / 10  # round(1.05 / 0.1) = 10 layers
    np.testing.assert_allclose(layers, (np.arange(10) + 0.5) * dz, atol=1e-12)
    radial = p.x - c0 - w[:, None] * axis
    assert np.linalg.norm(radial, axis=1).max() <= 0.5 + 1e-12
    # Every particle has a neighbour at exactly dx across the axis: a square lattice in the layer.
    d = np.linalg.norm(p.x[:, None] - p.x[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    np.testing.assert_allclose(d.min(axis=1), 0.1, rtol=1e-12)
    np.testing.assert_allclose(p.m, 0.1 * 0.1 * dz)
    np.testing.assert_allclose(p.h, 1.2 * (0.01 * dz) ** (1 / 3))
    # Along a coordinate axis the frame is a permutation: lattice coordinates are exact.
    q = gen.cylinder([0, 0, 0], [-2, 0, 0], 0.3, 0.4, dx=0.1, density=1.0)
    assert q.x[:, 0].max() < 0 and q.x[:, 0].min() > -0.4
    frac = q.x[:, 1:] / 0.1 - 0.5
    np.testing.assert_allclose(frac, np.round(frac), atol=1e-12)


# --- DOLFINx meshes ------------------------------------------------------------------------------
def _mesh_volume(msh) -> float:
    import ufl
    from dolfinx import fem

    one = fem.Constant(msh, 1.0)
    form = fem.form(one * ufl.dx(domain=msh, metadata={"quadrature_degree": 6}))
    return msh.comm.allreduce(fem.assemble_scalar(form))


def _distort(msh, kind: str) -> None:
    x = msh.geometry.x
    if kind == "affine":
        a = np.array([[1.0, 0.3, -0.2], [0.1, 0.9, 0.4], [0.0, -0.3, 1.2]])[: msh.geometry.dim]
        x[:, : msh.geometry.dim] = x[:, : msh.geometry.dim] @ a[:, : msh.geometry.dim].T
    elif kind == "warped":
        x[:, 0] += 0.3 * x[:, 1] * x[:, -1]
        x[:, 1] *= 1.0 + 0.5 * x[:, 0]


@pytest.mark.parametrize(
    ("cell", "nq", "distortion"),
    [
        ("hexahedron", 1, None),
        ("hexahedron", 2, None),
        ("hexahedron", 3, None),
        ("hexahedron", 2, "affine"),
        ("hexahedron", 3, "warped"),
        ("tetrahedron", 1, None),
        ("tetrahedron", 1, "warped"),
        ("quadrilateral", 2, "warped"),
        ("triangle", 1, "affine"),
    ],
)
def test_from_mesh_total_mass(cell, nq, distortion):
    from dolfinx import mesh

    ct = getattr(mesh.CellType, cell)
    if ct in (mesh.CellType.hexahedron, mesh.CellType.tetrahedron):
        msh = mesh.create_box(WORLD, [[0, 0, 0], [1.0, 2.0, 0.5]], [3, 4, 2], ct)
        dim, vol0 = 3, 1.0
    else:
        msh = mesh.create_rectangle(WORLD, [[0, 0], [1.0, 2.0]], [3, 4], ct)
        dim, vol0 = 2, 2.0
    _distort(msh, distortion)
    density = 1.3e3
    p = gen.from_mesh(msh, density=density, nq=nq, part=2)
    ncells = msh.topology.index_map(dim).size_global
    per_cell = nq**dim if cell in ("hexahedron", "quadrilateral") else 1
    assert WORLD.allreduce(p.n) == ncells * per_cell
    volume = _mesh_volume(msh)
    if distortion is None:
        assert abs(volume - vol0) < 1e-12
    if distortion == "affine":
        a = np.array([[1.0, 0.3, -0.2], [0.1, 0.9, 0.4], [0.0, -0.3, 1.2]])[:dim, :dim]
        assert abs(volume - vol0 * abs(np.linalg.det(a))) < 1e-12
    assert abs(_total(p, WORLD) / (density * volume) - 1.0) < 1e-12
    np.testing.assert_allclose(p.h, 1.2 * (p.m / density) ** (1.0 / dim), rtol=1e-14)
    assert (p.part == 2).all()
    gids = np.concatenate(WORLD.allgather(p.gid))
    np.testing.assert_array_equal(np.sort(gids), np.arange(ncells * per_cell))
    if distortion is None and per_cell > 1:
        # Undistorted: equal masses, particles at the centres of a uniform sub-grid.
        assert np.ptp(p.m) < 1e-12 * p.m[0]
        if cell == "hexahedron":
            sub = np.array([1.0 / 3, 2.0 / 4, 0.5 / 2]) / nq
            frac = p.x / sub - 0.5
            np.testing.assert_allclose(frac, np.round(frac), atol=1e-10)


@pytest.mark.serial
def test_from_mesh_single_cell_positions():
    """One 1 x 2 x 3 hex, nq = 2: eight particles at the octant centres, mass density * 6 / 8."""
    from dolfinx import mesh

    msh = mesh.create_box(
        MPI.COMM_SELF, [[0, 0, 0], [1, 2, 3]], [1, 1, 1], mesh.CellType.hexahedron
    )
    p = gen.from_mesh(msh, density=2.0, nq=2, gid_start=50)
    expect = np.array([[a, b, c] for a in (0.25, 0.75) for b in (0.5, 1.5) for c in (0.75, 2.25)])
    order = np.lexsort(np.round(p.x, 12).T[::-1])
    np.testing.assert_allclose(p.x[order], expect, atol=1e-14)
    np.testing.assert_allclose(p.m, 1.5, rtol=1e-14)
    np.testing.assert_array_equal(p.gid, 50 + np.arange(8))


def test_from_mesh_bad_input():
    from dolfinx import mesh

    msh = mesh.create_unit_square(MPI.COMM_SELF, 2, 2, mesh.CellType.triangle)
    with pytest.raises(ValueError, match="from_mesh: nq=2"):
        gen.from_mesh(msh, density=1.0, nq=2)
    with pytest.raises(ValueError, match="from_mesh: nq must"):
        gen.from_mesh(msh, density=1.0, nq=0)
    with pytest.raises(ValueError, match="from_mesh: density"):
        gen.from_mesh(msh, density=0.0)


# --- MPI split of the lattice generators ---------------------------------------------------------
@pytest.mark.parametrize(
    "make",
    [
        lambda comm: gen.box([0, 0, 0], [1, 0.7, 0.4], dx=0.1, density=2.0, comm=comm),
        lambda comm: gen.disc([0, 0], 4.0, inner_radius=3.0, dx=0.25, density=2.0, comm=comm),
        lambda comm: gen.sphere(
            [0, 0, 0], 0.5, dx=0.1, density=2.0, exact_mass=True, gid_start=7, comm=comm
        ),
    ],
)
def test_lattice_generators_split_over_ranks(make):
    serial = make(None)
    local = make(WORLD)
    if WORLD.size > 1:
        assert local.n < serial.n
    gids = np.concatenate(WORLD.allgather(local.gid))
    xs = np.concatenate(WORLD.allgather(local.x))
    order = np.argsort(gids)
    np.testing.assert_array_equal(gids[order], serial.gid)
    np.testing.assert_array_equal(xs[order], serial.x)
    assert abs(_total(local, WORLD) / _total(serial) - 1.0) < 1e-12


# --- regularity ----------------------------------------------------------------------------------
def _polar_disc(radius, n_rings, n_sectors, density, part, gid_start):
    """Lacome's Mesh 2: a polar mesh of a disc, one particle per cell (areas grow with r)."""
    dr = radius / n_rings
    r = (np.arange(n_rings) + 0.5) * dr
    th = (np.arange(n_sectors) + 0.5) * 2 * np.pi / n_sectors
    rr, tt = np.meshgrid(r, th, indexing="ij")
    x = np.stack([rr * np.cos(tt), rr * np.sin(tt)], axis=-1).reshape(-1, 2)
    area = (rr * dr * 2 * np.pi / n_sectors).ravel()
    return ParticleSet(
        dim=2,
        x=x,
        v=None,
        m=density * area,
        rho=density,
        h=1.2 * np.sqrt(area),
        part=part,
        gid=gid_start + np.arange(x.shape[0]),
    )


@pytest.mark.serial
def test_regularity_flags_polar_mesh_not_lattice():
    mesh2 = _polar_disc(1.0, 12, 48, 1.0, part=7, gid_start=10_000)
    mesh1 = gen.disc([3.0, 0.0], 1.0, dx=1.0 / 12, density=1.0, part=5)
    both = ParticleSet.concatenate([mesh1, mesh2])
    with pytest.warns(gen.IrregularParticlesWarning, match=r"part 7: .*mass spread") as rec:
        rep = gen.check_regularity(both)
    assert len(rec) == 1 and "part 5" not in str(rec[0].message)
    np.testing.assert_array_equal(rep.parts, [5, 7])
    np.testing.assert_array_equal(rep.irregular_parts, [7])
    np.testing.assert_array_equal(rep.n_particles, [mesh1.n, mesh2.n])
    assert rep.mass_spread[0] == 0.0 and rep.spacing_spread[0] < 1e-12
    # Areas grow with the ring radius (k + 1/2) dr; the support 2h = 2.4 sqrt(area) of a ring-1
    # particle (1.06 dr) reaches rings 0 and 2: mass spread 2.5 / 0.5 - 1 = 4, the largest.
    assert abs(rep.mass_spread[1] - 4.0) < 1e-12
    assert rep.n_irregular[0] == 0 and rep.n_irregular[1] > mesh2.n // 4
    assert f"{rep.n_irregular[1]} of {mesh2.n}" in str(rec[0].message)
    assert not rep.regular
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rep5 = gen.check_regularity(both, part=5)
    assert rep5.regular and rep5.parts.tolist() == [5]


@pytest.mark.serial
def test_regularity_parts_are_separate():
    """Adjacent parts of different masses are fine; the same part id with both is not."""
    a = gen.box([0, 0], [1, 1], dx=0.1, density=1.0, part=1)
    b = gen.box([1, 0], [2, 1], dx=0.05, density=1.0, part=2, gid_start=1000)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rep = gen.check_regularity(ParticleSet.concatenate([a, b]))
    assert rep.regular and rep.mass_spread.max() < 1e-12
    b.part[:] = 1
    with pytest.warns(gen.IrregularParticlesWarning, match="part 1"):
        rep = gen.check_regularity(ParticleSet.concatenate([a, b]))
    assert abs(rep.mass_spread[0] - 3.0) < 1e-12  # (0.1 / 0.05)^2 - 1
    assert abs(rep.spacing_spread[0] - 1.0) < 1e-12


@pytest.mark.serial
def test_regularity_isolated_particle():
    p = gen.box([0, 0], [1, 1], dx=0.1, density=1.0, part=3)
    far = ParticleSet(dim=2, x=[[5.0, 5.0]], v=None, m=p.m[0], rho=1.0, h=p.h[0], gid=[999], part=3)
    with pytest.warns(gen.IrregularParticlesWarning, match="1 have no neighbour"):
        rep = gen.check_regularity(ParticleSet.concatenate([p, far]))
    assert rep.n_isolated.tolist() == [1] and rep.n_irregular.tolist() == [1]


def test_regularity_reduces_over_ranks():
    p = gen.box([0, 0, 0], [1, 1, 1], dx=0.125, density=1.0, part=1, comm=WORLD)
    # Perturb one particle's mass on the last rank only: all ranks must warn alike.
    if WORLD.rank == WORLD.size - 1:
        p.m[0] *= 1.2
    with pytest.warns(gen.IrregularParticlesWarning, match="part 1"):
        rep = gen.check_regularity(p, comm=WORLD)
    assert rep.n_particles.tolist() == [512]
    assert abs(rep.mass_spread[0] - 0.2) < 1e-12
    # Within one rank's block: the particle and its same-rank neighbours (at least 6).
    assert rep.n_irregular[0] >= 7


def test_sphere_shells_converges_to_the_ball() -> None:
    """Concentric shells: exact mass, a sphere for a surface, inertia converging at order 2.

    Oracles: the ball's mass 4 pi R^3 / 3 (exact by construction) and moment sum m |x|^2 =
    3/5 M R^2, whose shell-midpoint error falls as dr^2; the outer shell's points are uniform on
    the sphere of radius R - dr / 2 (second moment r^2 I / 3, and Archimedes: a uniform density
    on a sphere is uniform in z, so a polar cap of height d holds the fraction d / 2r of them;
    a cut lattice has a flat face there instead). A shell generator that put equal counts on
    every shell, or bunched its points at the poles, fails these.
    """
    from fenics_sph.sph.generators import sphere_shells

    radius = 1.0
    errors = []
    for n in (6, 12, 24):
        dr = radius / n
        ps = sphere_shells((0.0, 0.0, 0.0), radius, dx=dr, density=2.0)
        mass = float(ps.m.sum())
        assert mass == pytest.approx(2.0 * 4.0 * np.pi / 3.0, rel=1e-12)
        errors.append(abs(float(np.sum(ps.m * np.sum(ps.x**2, axis=1))) / (0.6 * mass) - 1.0))
        r = np.linalg.norm(ps.x, axis=1)
        outer = ps.x[r > radius - dr]
        ro = radius - 0.5 * dr
        np.testing.assert_allclose(np.linalg.norm(outer, axis=1), ro, rtol=1e-12)
        moment = outer.T @ outer / outer.shape[0] * 3.0 / ro**2
        np.testing.assert_allclose(moment, np.eye(3), atol=2e-4)
        cap = np.count_nonzero(outer[:, 2] < -ro + 2.0 * dr)
        assert cap == pytest.approx(outer.shape[0] * 2.0 * dr / (2.0 * ro), rel=0.02)
        inner = ps.m[r > 2.5 * dr] / 2.0
        np.testing.assert_allclose(inner, dr**3, rtol=0.03)
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert orders.min() > 1.9, (errors, orders)
