"""Price's (2008) artificial conductivity in the SPH force pass, in isolation.

On random clouds at rest (so neither viscosity nor stress work heats anything) the conduction
heating rates of the force pass are compared with a brute-force NumPy evaluation of Price's
pair sum, checked to conserve energy (sum_i m_i de_i/dt = 0 to round-off: the pair terms are
antisymmetric) and to move heat from hot to cold (d/dt sum m e^2 / 2 < 0, a hot spot cools and
its neighbours warm).
"""

from __future__ import annotations

import numpy as np
import pytest

from fenics_sph.materials.eos import IdealGas
from fenics_sph.materials.strength import Elastic, Material, Null
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.kernels import CUBIC_SPLINE
from fenics_sph.sph.options import ArtificialConductivity
from fenics_sph.sph.part import SPHPart
from fenics_sph.sph.particles import ParticleSet

GAMMA = 1.4


def _cloud(dim: int, n_side: int, seed: int, hot: bool = False) -> ParticleSet:
    """A jittered lattice of n_side^dim particles with random densities and energies."""
    rng = np.random.default_rng(seed)
    dx = 1.0 / n_side
    axes = [(np.arange(n_side) + 0.5) * dx] * dim
    x = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    x += rng.uniform(-0.2, 0.2, x.shape) * dx
    n = x.shape[0]
    rho = rng.uniform(0.5, 2.0, n)
    m = rho * dx**dim
    h = 1.3 * dx * rng.uniform(0.9, 1.1, n)
    e = rng.uniform(1.0, 3.0, n)
    if hot:
        e[:] = 1.0
        e[np.argmin(np.sum((x - 0.5) ** 2, axis=1))] = 10.0
    return ParticleSet(dim, x, None, m, rho, h, e=e)


def _reference(ps: ParticleSet, alpha_u: float, averaged: bool) -> np.ndarray:
    """Price's sum_j m_j alpha_u v_sig (e_i - e_j) / rho_ij (x_ij / r) . gbar_ij, all pairs."""
    x, m, rho, h, e = ps.x, ps.m, ps.rho, ps.h, ps.e
    p = (GAMMA - 1.0) * rho * e
    d = ps.dim
    out = np.zeros(ps.n)
    for i in range(ps.n):
        for j in range(ps.n):
            r = float(np.linalg.norm(x[i] - x[j]))
            if i == j or r == 0.0:
                continue
            hi = 0.5 * (h[i] + h[j]) if averaged else h[i]
            hj = 0.5 * (h[i] + h[j]) if averaged else h[j]
            fij = CUBIC_SPLINE.dtheta(r / hi, d) / hi ** (d + 1) / r if r < 2 * hi else 0.0
            fji = CUBIC_SPLINE.dtheta(r / hj, d) / hj ** (d + 1) / r if r < 2 * hj else 0.0
            rb = 0.5 * (rho[i] + rho[j])
            vsig = np.sqrt(abs(p[i] - p[j]) / rb)
            out[i] += m[j] * alpha_u * vsig * (e[i] - e[j]) / rb * 0.5 * (fij + fji) * r
    return out


def _rates(ps: ParticleSet, formulation: Formulation, alpha_u: float | None) -> SPHPart:
    cond = None if alpha_u is None else ArtificialConductivity(alpha_u)
    part = SPHPart(ps, Material(Null(1.0, mu=0.0, pc=-np.inf), IdealGas(1.0, gamma=GAMMA)),
                   formulation=formulation, conductivity=cond)  # fmt: skip
    part.compute_forces(0.0, 0.0)
    return part


@pytest.mark.parametrize("dim", [1, 2])
@pytest.mark.parametrize("formulation", [Formulation.GATHER, Formulation.AVERAGED])
def test_conductivity_matches_price_sum_and_conserves_energy(dim, formulation):
    """The force pass's conduction rates equal the brute-force pair sum; sum m de/dt = 0."""
    ps = _cloud(dim, 40 if dim == 1 else 9, seed=3 + dim)
    ref = _reference(ps.owned(), 0.7, formulation is Formulation.AVERAGED)
    part = _rates(ps, formulation, 0.7)
    ref = ref[part.ps.gid[: part.n_owned]]  # (the part stores its particles in cell order)
    rates = part._econd
    scale = float(np.max(np.abs(ref)))
    assert scale > 0.0
    np.testing.assert_allclose(rates, ref, rtol=0.0, atol=1e-12 * scale)
    flux = float(np.sum(np.abs(part.m * rates)))
    assert abs(float(np.sum(part.m * rates))) < 1e-13 * flux
    # heat flows from hot to cold: the energy's variance falls
    assert float(np.sum(part.m * part.ps.e[: part.n_owned] * rates)) < 0.0
    # at rest nothing else heats: the rates the energy equation gets are the conduction's
    assert np.all(part._edot == 0.0)


@pytest.mark.parametrize("dim", [1, 2])
def test_hot_spot_cools_and_neighbours_warm(dim):
    """One hot particle in a cloud at e = 1: it loses heat, only its neighbours gain it."""
    ps = _cloud(dim, 31 if dim == 1 else 9, seed=11, hot=True)
    part = _rates(ps, Formulation.GATHER, 1.0)
    rates = part._econd
    e = part.ps.e[: part.n_owned]
    ih = int(np.argmax(e))
    assert rates[ih] < 0.0
    others = np.delete(np.arange(part.n_owned), ih)
    assert np.all(rates[others] >= 0.0)
    assert np.count_nonzero(rates[others]) >= 2
    m = part.m
    assert float(np.sum(m[others] * rates[others])) == pytest.approx(-m[ih] * rates[ih], rel=1e-13)


def test_conductivity_is_off_by_default_and_switched_on_by_the_option():
    """No conduction unless asked (as in LS-DYNA), for a gas and a solid alike."""
    gas = _rates(_cloud(1, 20, seed=1), Formulation.GATHER, None)
    assert gas.conductivity.alpha == 0.0
    assert np.all(gas._econd == 0.0)
    on = _rates(_cloud(1, 20, seed=1), Formulation.GATHER, 1.0)
    assert np.any(on._econd != 0.0)
    ps = _cloud(1, 20, seed=1)
    solid = SPHPart(ps, Material(Elastic(1.0, e=10.0, pr=0.3), IdealGas(1.0, gamma=GAMMA)))
    assert solid.conductivity.alpha == 0.0
    solid.compute_forces(0.0, 0.0)
    assert np.all(solid._econd == 0.0)


def test_distributed_conduction_rates_are_the_serial_ones():
    """On the ranks of COMM_WORLD the conduction rates of every particle (by global id) equal
    the brute-force pair sum of the whole cloud (MPI ghosts carry e and p)."""
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    ps = _cloud(2, 10, seed=5)
    ref = _reference(ps.owned(), 1.0, averaged=False)
    part = SPHPart(ps, Material(Null(1.0, mu=0.0, pc=-np.inf), IdealGas(1.0, gamma=GAMMA)),
                   conductivity=ArtificialConductivity(1.0), comm=comm)  # fmt: skip
    part.compute_forces(0.0, 0.0)
    gid = np.concatenate(comm.allgather(part.ps.gid[: part.n_owned]))
    rates = np.concatenate(comm.allgather(part._econd[: part.n_owned].copy()))
    assert np.array_equal(np.sort(gid), np.arange(ps.n))
    out = np.empty(ps.n)
    out[gid] = rates
    np.testing.assert_allclose(out, ref, rtol=0.0, atol=1e-12 * float(np.max(np.abs(ref))))
