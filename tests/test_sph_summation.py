"""The summation density's lattice normalisation and grad-h factor (issue 15, Sod's stall).

On a uniform 1D lattice at CSLH 1.2 the cubic spline's discrete moments are off:
S = sum_k W(k dx, 1.2 dx) dx = 1.0018 and the first moment M1 = 1.0224. The part must scale its
masses so the summation density of the lattice is the given density, and the grad-h factor
Omega = 1 + d ln rho / d ln h must equal M1 / S, which makes the pressure gradient consistent
with the summation density.
"""

from __future__ import annotations

from pathlib import Path

from mpi4py import MPI

import numpy as np
import pytest

from fenics_sph.materials.eos import IdealGas
from fenics_sph.materials.strength import Material, Null
from fenics_sph.sph import _dynamics_kernels as _k
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.kernels import CUBIC_SPLINE
from fenics_sph.sph.options import DensityUpdate
from fenics_sph.sph.part import SPHPart
from fenics_sph.sph.particles import ParticleSet
from fenics_sph.sph.symmetry import SymmetryPlane

EPS = np.sqrt(np.finfo(float).eps)


def _lattice_moments(cslh: float) -> tuple[float, float]:
    k = np.arange(-5, 6)
    q = np.abs(k) / cslh
    s = sum(CUBIC_SPLINE.theta(float(v), 1) for v in q) / cslh
    m1 = -sum(abs(float(kk)) * CUBIC_SPLINE.dtheta(abs(kk) / cslh, 1) for kk in k)
    return s, m1 / cslh**2


@pytest.mark.parametrize("cslh", [1.2, 1.5, 2.0])
def test_lattice_density_is_exact_and_omega_is_the_moment_ratio(cslh):
    """A closed tube at rest: the summation density equals the given one, and Omega = M1 / S
    (on every rank when distributed: the median and the ghosts' C cross the ranks)."""
    n = 60
    dx = 1.0 / n
    x = (np.arange(n) + 0.5) * dx
    rho0 = 2.0
    ps = ParticleSet(1, x.reshape(-1, 1), None, rho0 * dx, np.full(n, rho0),
                     np.full(n, cslh * dx), e=np.full(n, 2.5))  # fmt: skip
    part = SPHPart(
        ps,
        Material(Null(1.0, mu=0.0, pc=-np.inf), IdealGas(1.0, gamma=1.4)),
        formulation=Formulation.GATHER,
        density=DensityUpdate.SUMMATION,
        symmetry_planes=(SymmetryPlane((0.0,), (1.0,)), SymmetryPlane((1.0,), (-1.0,))),
        comm=MPI.COMM_WORLD,
    )  # fmt: skip (distributed under mpiexec)
    s, m1 = _lattice_moments(cslh)
    assert part.m[0] == pytest.approx(rho0 * dx / s, rel=EPS)
    part.compute_forces(0.0, 0.0)
    part.compute_forces(1e-6, 1e-6)  # one step at rest: the summation density at work
    np.testing.assert_allclose(part.ps.rho[:n], rho0, rtol=EPS)
    np.testing.assert_allclose(part._omega, m1 / s, rtol=EPS)
    np.testing.assert_allclose(part._cmat[:n, 0, 0], s / m1, rtol=EPS)
    # at rest on a lattice with mirror ends every force balances
    np.testing.assert_allclose(part.f, 0.0, atol=EPS * rho0 * dx * 2.5)


def test_summation_density_omega_against_a_finite_difference_in_h():
    """Omega_i = 1 + (h_i / rho_i) d rho_i / d h_i (1D) on a random cloud, by differences."""
    rng = np.random.default_rng(7)
    n = 40
    x = np.sort(rng.uniform(0.0, 1.0, n)).reshape(-1, 1)
    m = rng.uniform(0.5, 1.5, n) / n
    h = np.full(n, 0.06)
    form = np.zeros(n, np.int8)
    active = np.ones(n, np.bool_)
    offsets = np.arange(0, n * (n - 1) + 1, n - 1, dtype=np.int64)
    indices = np.array([j for i in range(n) for j in range(n) if j != i], np.int32)

    def rho_of(hh):
        out = np.empty(n)
        om = np.empty(n)
        _k.summation_density(CUBIC_SPLINE.theta, CUBIC_SPLINE.dtheta, 1, 2.0, x, m, hh, form,
                             active, offsets, indices, n, out, om)  # fmt: skip
        return out, om

    rho, omega = rho_of(h)
    dh = 1e-6
    drho = (rho_of(h + dh)[0] - rho_of(h - dh)[0]) / (2 * dh)
    expected = np.clip(1.0 + h / rho * drho, 0.5, 2.0)
    np.testing.assert_allclose(omega, expected, rtol=1e-6)


def _sod_sim(out, n: int = 90):
    from mpi4py import MPI

    from fenics_sph.simulation import Output, Simulation
    from fenics_sph.sph.options import ArtificialConductivity

    n_left = round(n * 8 / 9)
    n_right = n - n_left
    x = np.concatenate([-0.5 + (np.arange(n_left) + 0.5) * 0.5 / n_left,
                        (np.arange(n_right) + 0.5) * 0.5 / n_right])  # fmt: skip
    rho = np.where(x < 0.0, 1.0, 0.125)
    p = np.where(x < 0.0, 1.0, 0.1)
    m = 0.5 / n_left
    gas = ParticleSet(1, x.reshape(-1, 1), None, m, rho, 1.2 * m / rho, e=p / (0.4 * rho))
    part = SPHPart(gas, Material(Null(1.0, mu=0.0, pc=-np.inf), IdealGas(1.0, gamma=1.4)),
                   density=DensityUpdate.SUMMATION, conductivity=ArtificialConductivity(1.0),
                   symmetry_planes=(SymmetryPlane((-0.5,), (1.0,)),
                                    SymmetryPlane((0.5,), (-1.0,))))  # fmt: skip
    return Simulation([part], comm=MPI.COMM_WORLD, output=Output(out, dt_out=1.0),
                      progress=False), part  # fmt: skip


def test_a_restarted_summation_density_run_is_the_uninterrupted_run(tmp_path):
    """Omega (in C) and the conduction rates survive a checkpoint: 40 steps straight and
    20 + 20 with a restart give the same particles to 1e-12."""
    from mpi4py import MPI

    d = Path(MPI.COMM_WORLD.bcast(str(tmp_path), root=0))
    full, pf = _sod_sim(d / "full")
    ref = full.run(0.2, max_steps=40)
    first, _ = _sod_sim(d / "cont")
    half = first.run(0.2, max_steps=20)
    again, pa = _sod_sim(d / "cont")
    again.restart(half.checkpoint)
    res = again.run(0.2, max_steps=20)
    assert res.steps == ref.steps == 40 and res.time == ref.time
    for a, b in ((pa.x, pf.x), (pa.v, pf.v), (pa.ps.rho[: pa.n_owned], pf.ps.rho[: pf.n_owned]),
                 (pa.ps.e[: pa.n_owned], pf.ps.e[: pf.n_owned])):  # fmt: skip
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * float(np.abs(b).max()))
