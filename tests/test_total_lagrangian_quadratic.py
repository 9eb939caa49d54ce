"""Quadratic reference gradients of the total-Lagrangian SPH part (``quadratic=True``).

* the deformation gradient of a quadratic displacement field is exact to round-off at every
  particle of a cut lattice: faces, edges, corners and an oblique cut; the linear correction
  (FORM 8's M^-T) is exact in the interior only, so the test can fail;
* a row whose quadratic moments are singular (a slab two layers thick) keeps the linear
  correction, is counted, and is still exact for affine fields;
* the stable step of a surface particle shrinks by the Gershgorin bound of its larger weights
  (interior particles keep theirs), and a free body is then stable at TSSFAC 0.9;
* linear momentum is conserved to round-off and the leapfrog energy balance holds as with the
  linear weights; every rank computes the same state (the part is replicated).
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np

from fenics_sph.materials.strength import Elastic, Material, PlasticKinematic
from fenics_sph.simulation import Simulation
from fenics_sph.sph.generators import box
from fenics_sph.sph.options import ArtificialViscosity
from fenics_sph.sph.particles import ParticleSet
from fenics_sph.sph.total_lagrangian import TotalLagrangianSPHPart

RHO = 7800.0
E = 200e9
MAT = Material(Elastic(RHO, e=E, pr=0.3))


def _cut_block(n: int = 7) -> ParticleSet:
    """A lattice cube with one corner cut off by an oblique plane."""
    dx = 1.0 / n
    ps = box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], dx=dx, density=RHO)
    return ps.subset(np.flatnonzero(ps.x.sum(axis=1) < 2.3))


def _quadratic_field(X: np.ndarray, seed: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """x = X + u(X), u quadratic; (n, 3) x and (n, 3, 3) the exact F = I + grad u."""
    rng = np.random.default_rng(seed)
    a = 0.1 * rng.uniform(-1.0, 1.0, (3, 3))
    b = 0.1 * rng.uniform(-1.0, 1.0, (3, 3, 3))
    b = b + b.transpose(0, 2, 1)  # u_a = A_ab X_b + B_abc X_b X_c / 2
    x = X + X @ a.T + 0.5 * np.einsum("abc,nb,nc->na", b, X, X)
    f = np.eye(3) + a[None] + np.einsum("abc,nc->nab", b, X)
    return x, f


def _surface_class(X: np.ndarray, dx: float) -> np.ndarray:
    """(n,) how many cube faces a particle is within half a spacing of (0 interior, 3 corner)."""
    near = (X < 0.5 * dx + 1e-9) | (X > 1.0 - 0.5 * dx - 1e-9)
    return near.sum(axis=1)


def test_quadratic_field_gradient_exact_at_faces_edges_and_corners():
    n = 7
    ps = _cut_block(n)
    err = {}
    for quadratic in (False, True):
        part = TotalLagrangianSPHPart(ps, MAT, quadratic=quadratic)
        X = part.X.copy()
        x, f_exact = _quadratic_field(X)
        part.ps.x[:] = x
        part.compute_forces(0.0, 0.0)
        err[quadratic] = np.abs(part.F - f_exact).max(axis=(1, 2))
        if quadratic:
            assert part.n_linear_rows == 0 and part.n_singular == 0
    cls = _surface_class(X, 1.0 / n)
    cut = X.sum(axis=1) > 2.3 - 2.0 / n  # within the support of the oblique cut
    for c in (1, 2, 3):
        assert (cls == c).any()
    assert cut.any()
    # exact to round-off everywhere with the quadratic weights
    assert err[True].max() < 1e-12, err[True].max()
    # the linear correction misses the curvature wherever the support is truncated
    assert err[False][cls > 0].min() > 1e-3
    assert err[False][cut].min() > 1e-3
    for c in (1, 2, 3):
        assert err[True][cls == c].max() < 1e-6 * err[False][cls == c].min()


def test_singular_quadratic_moments_keep_the_linear_correction():
    dx = 0.1
    ps = box([0.0, 0.0, 0.0], [1.0, 1.0, 2 * dx], dx=dx, density=RHO)  # two layers
    part = TotalLagrangianSPHPart(ps, MAT, quadratic=True)
    assert part.n_linear_rows == ps.n  # z^2 = dx z on both layers: no quadratic fit in z
    assert part.n_singular == 0
    lin = TotalLagrangianSPHPart(ps, MAT)
    np.testing.assert_array_equal(part._g, lin._g)
    rng = np.random.default_rng(5)
    a = np.eye(3) + 0.2 * rng.uniform(-1.0, 1.0, (3, 3))
    part.ps.x[:] = part.X @ a.T
    part.compute_forces(0.0, 0.0)
    assert np.abs(part.F - a).max() < 1e-12


def test_surface_steps_shrink_and_a_free_block_is_stable():
    dx = 0.1 / 6
    ps = box([0.0, 0.0, 0.0], [0.1, 0.1, 0.1], dx=dx, density=RHO)
    ps.v[:] = 2.0 * np.random.default_rng(6).uniform(-1.0, 1.0, ps.v.shape)
    lin = TotalLagrangianSPHPart(ps, MAT)
    part = TotalLagrangianSPHPart(ps, MAT, quadratic=True)
    np.testing.assert_array_equal(lin.dt_scale, 1.0)
    X = part.X
    inner = np.all((X > 2.0 * dx) & (X < 0.1 - 2.0 * dx), axis=1)  # a full support (2.4 dx)
    assert inner.any()
    # the interior's MLS weights are within a few % of the linear correction's stiffness
    assert part.dt_scale[inner].min() > 0.95
    cls = _surface_class(X / 0.1, dx / 0.1)
    assert part.dt_scale[cls == 3].max() < 0.8  # the corners' weights are the largest
    assert part.stable_dt() < 0.8 * lin.stable_dt()
    sim = Simulation([part], comm=MPI.COMM_SELF, progress=False)
    sim.run(np.inf, max_steps=300)
    ratio = np.array(sim.history["energy_ratio"])
    assert np.abs(ratio - 1.0).max() < 1e-3
    assert np.abs(part.F - np.eye(3)).max() < 0.01  # no mode grew


def test_momentum_and_ranks_with_quadratic_gradients():
    n = 6
    dx = 0.1 / n
    ps = box([0.0, 0.0, 0.0], [0.1, 0.1, 0.1], dx=dx, density=RHO)
    rng = np.random.default_rng(3)
    ps.x[:] += 0.1 * dx * rng.uniform(-1.0, 1.0, ps.x.shape)
    ps.v[:] = 20.0 * rng.uniform(-1.0, 1.0, ps.v.shape)
    mat = Material(PlasticKinematic(RHO, e=E * 1e-3, pr=0.3, sigy=20e6, etan=1e8))
    part = TotalLagrangianSPHPart(ps, mat, quadratic=True,
                                  viscosity=ArtificialViscosity(alpha=1.0, beta=2.0),
                                  hourglass=0.5)  # fmt: skip
    comm = MPI.COMM_WORLD
    sim = Simulation([part], comm=comm, progress=False)
    p0 = sim.momentum()
    scale = float(np.sum(ps.m[:, None] * np.abs(ps.v)))
    sim.run(np.inf, max_steps=60)
    assert part.plastic_work > 0.0 and part.viscous_energy > 0.0
    assert part.hourglass_energy != 0.0
    np.testing.assert_allclose(sim.momentum(), p0, rtol=0.0, atol=1e-13 * scale)
    # every rank advances its own copy: the same state on all of them
    states = comm.allgather(np.concatenate([part.x.ravel(), part.v.ravel()]))
    for s in states[1:]:
        np.testing.assert_array_equal(s, states[0])


def test_deck_opt_in_builds_quadratic_gradients_with_the_bar_period():
    """build_simulation(quadratic_gradients=True) on a FORM 8 deck: the part has them, info
    says how they differ from LS-DYNA's FORM 8, and the bar's period is still right."""
    from test_total_lagrangian import _bar_deck, _deck_bar_period_error

    from fenics_sph.deck.build import build_simulation
    from fenics_sph.keyword import parse_deck

    sim, info = build_simulation(parse_deck(_bar_deck(20, 8), source="bar.k"),
                                 comm=MPI.COMM_WORLD, quadratic_gradients=True)  # fmt: skip
    (part,) = sim.parts
    assert isinstance(part, TotalLagrangianSPHPart) and part.quadratic
    assert "exact for quadratic fields" in info.report()
    plain, info0 = build_simulation(parse_deck(_bar_deck(20, 8), source="bar.k"),
                                    comm=MPI.COMM_WORLD)  # fmt: skip
    assert not plain.parts[0].quadratic
    assert "exact for quadratic fields" not in info0.report()
    # the Python bar of the same lattice measured 5.8e-3 (linear: 3.0e-3), falling at second
    # order (test_bar_period_converges_at_second_order)
    assert _deck_bar_period_error(sim, part) < 1e-2


def test_bar_period_converges_at_second_order():
    """The free-free bar of tests/test_total_lagrangian.py (PR 0, 3 particles across: every
    particle is on the surface) with the quadratic gradients: period errors 5.8e-3, 1.3e-3,
    3.2e-4 at 20, 40, 80 particles along it (linear: 2.9e-3, 8.4e-4, 2.3e-4)."""
    from test_total_lagrangian import _bar

    errs = [abs(_bar(nx, viscosity=ArtificialViscosity.none(), quadratic=True)[0])
            for nx in (20, 40)]  # fmt: skip
    assert errs[0] < 1e-2
    assert np.log2(errs[0] / errs[1]) > 1.8, errs
