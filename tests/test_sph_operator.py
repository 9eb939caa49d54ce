"""The time loop's velocity gradient is the public operator's (sph.approximation), every FORM.

On a jittered cloud with varied smoothing lengths and a uniform density (the time loop weighs
a neighbour by m_j / rho_i, the public operator by m_j / rho_j: the same when rho is uniform),
the L_i that an SPHPart's force pass computes for its strain rates equals
:func:`~fenics_sph.sph.approximation.velocity_gradient` to round-off, for the plain and the
renormalized, gather and averaged formulations, in 2D and 3D.
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest

from fenics_sph.materials.strength import Elastic, Material
from fenics_sph.sph.approximation import (
    Formulation,
    correction_matrices,
    formulation_spec,
    velocity_gradient,
)
from fenics_sph.sph.generators import box
from fenics_sph.sph.kernels import CUBIC_SPLINE
from fenics_sph.sph.neighbours import build_neighbours
from fenics_sph.sph.part import SPHPart
from fenics_sph.sph.particles import ParticleSet

RHO = 1000.0


def _cloud(dim: int, seed: int):
    rng = np.random.default_rng(seed)
    n = 9 if dim == 2 else 5
    ps = box(np.zeros(dim), np.ones(dim), dx=1.0 / n, density=RHO, cslh=1.3)
    ps.x += rng.uniform(-0.2, 0.2, ps.x.shape) / n  # jittered lattice
    ps.h *= rng.uniform(0.9, 1.2, ps.n)  # varied h: gather and averaged differ
    a = rng.normal(size=(dim, dim))
    ps.v[:] = ps.x @ a.T + 0.3 * np.sin(3.0 * ps.x)  # linear plus a smooth nonlinear part
    return ps


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("form", list(Formulation))
def test_time_loop_velocity_gradient_is_the_public_operator(dim: int, form: Formulation) -> None:
    ps = _cloud(dim, seed=10 * dim + int(form))
    public_ps = ps.subset(np.arange(ps.n))
    part = SPHPart(ps, Material(Elastic(RHO, e=1.0e7, pr=0.3)), formulation=form,
                   comm=MPI.COMM_SELF)  # fmt: skip
    part.compute_forces(0.0, 0.0)  # dt_prev = 0: L at the given positions and velocities
    loop = part._lgrad[: part.n_owned, :dim, :dim]

    mode = formulation_spec(form).mode
    nlist = build_neighbours(public_ps.x, public_ps.h, support=CUBIC_SPLINE.support, mode=mode)
    public = velocity_gradient(public_ps, nlist, kernel=CUBIC_SPLINE, formulation=form)
    # both see the same cloud; the part stores it in cell order: compare row by id
    np.testing.assert_array_equal(np.sort(part.ps.gid[: part.n_owned]), public_ps.gid)
    public = public[np.searchsorted(public_ps.gid, part.ps.gid[: part.n_owned])]
    scale = np.abs(public).max()
    assert scale > 1.0  # a gradient of order |a| was measured
    np.testing.assert_allclose(loop, public, rtol=0.0, atol=1e-12 * scale)


def test_singular_matrices_are_the_same_particles() -> None:
    """An isolated pair (each the other's only neighbour: a rank-1 B) is singular in both."""
    ps = _cloud(2, seed=3)
    n = ps.n
    far = ps.subset(np.array([0, 1]))
    far.x[:] = [[10.0, 10.0], [10.0 + 0.5 * ps.h[0], 10.0]]
    far.h[:] = ps.h[0]
    far.gid[:] = [n, n + 1]
    both = ParticleSet.concatenate([ps, far])
    public_ps = both.subset(np.arange(both.n))
    form = Formulation.RENORMALIZED_GATHER
    part = SPHPart(both, Material(Elastic(RHO, e=1.0e7, pr=0.3)), formulation=form)
    part.compute_forces(0.0, 0.0)
    nlist = build_neighbours(public_ps.x, public_ps.h, support=CUBIC_SPLINE.support)
    _, singular = correction_matrices(
        public_ps, nlist, kernel=CUBIC_SPLINE, formulation=form, return_singular=True
    )
    assert np.flatnonzero(singular).tolist() == [n, n + 1]
    assert part.n_singular == 2
