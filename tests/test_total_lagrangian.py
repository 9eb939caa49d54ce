"""Total-Lagrangian SPH solids (FORM 7 / 8) inside the explicit driver.

* patch test: an affine map x = A X + b, v = B X + c of a jittered reference cloud gives
  F = A, dF/dt = B and rho = rho0 / det A at every particle, surface ones included, to
  round-off with the renormalized gradient (FORM 8); the plain gradient (FORM 7) does not;
* linear momentum of a plastically deforming, viscous, hourglass-controlled body with random
  velocities stays its initial value to round-off (the pair forces are antisymmetric);
* bodies of different part ids are not neighbours;
* energy: kinetic + internal + hourglass of a vibrating elastic bar (viscous heat included in
  the internal energy) stays within the leapfrog bound (omega dt)^2 / 2 of its initial value,
  and the error falls as dt^2;
* the period of the fundamental longitudinal mode of a free-free bar with PR = 0 (the 3D bar
  is then exactly 1D: T = 2 L / sqrt(E / rho)) converges at second order in dx;
* a checkpoint continued in a new Simulation reproduces the uninterrupted run.

The momentum and restart tests run on the run's ranks (every rank holds a copy of the part).
"""

from __future__ import annotations

from pathlib import Path

from mpi4py import MPI

import numpy as np
import pytest

from fenics_sph.materials.strength import Elastic, Material, PlasticKinematic
from fenics_sph.simulation import Simulation
from fenics_sph.sph.generators import box
from fenics_sph.sph.options import ArtificialViscosity
from fenics_sph.sph.particles import ParticleSet
from fenics_sph.sph.total_lagrangian import TotalLagrangianSPHPart

RHO = 7800.0
E = 200e9
L = 0.1


def _cloud(n: int = 8, jitter: float = 0.2, seed: int = 1):
    dx = 1.0 / n
    ps = box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], dx=dx, density=RHO)
    rng = np.random.default_rng(seed)
    ps.x[:] += jitter * dx * rng.uniform(-1.0, 1.0, ps.x.shape)
    return ps


@pytest.mark.parametrize("renormalized", [True, False])
def test_affine_patch(renormalized):
    ps = _cloud()
    part = TotalLagrangianSPHPart(ps, Material(Elastic(RHO, e=E, pr=0.3)),
                                  renormalized=renormalized)  # fmt: skip
    rng = np.random.default_rng(2)
    a = np.eye(3) + 0.3 * rng.uniform(-1.0, 1.0, (3, 3))
    b = rng.uniform(-1.0, 1.0, (3, 3))
    assert np.linalg.det(a) > 0.5
    X = part.X.copy()
    ps = part.ps  # the part's own copy
    ps.x[:] = X @ a.T + np.array([0.1, -0.2, 0.3])
    ps.v[:] = X @ b.T + np.array([1.0, 2.0, 3.0])
    part.compute_forces(0.0, 0.0)
    err_f = np.abs(part.F - a).max()
    err_fdot = np.abs(part._Fdot - b).max()
    if renormalized:
        assert part.n_singular == 0
        assert err_f < 1e-12
        assert err_fdot < 1e-12
        np.testing.assert_allclose(ps.rho, RHO / np.linalg.det(a), rtol=1e-12)
    else:
        # the uncorrected sum misses the truncated kernel at the surface
        assert err_f > 0.1


def test_momentum_conserved():
    ps = _cloud(n=6, jitter=0.15)
    rng = np.random.default_rng(3)
    ps.v[:] = 30.0 * rng.normal(size=ps.v.shape)
    mat = Material(PlasticKinematic(RHO, e=E, pr=0.3, sigy=200e6, etan=1e9))
    part = TotalLagrangianSPHPart(ps, mat)
    # the run's ranks each hold a copy of the part; the driver counts it once
    sim = Simulation([part], comm=MPI.COMM_WORLD, progress=False)
    p0 = sim.momentum()
    scale = float(np.sum(ps.m[:, None] * np.abs(ps.v)))
    sim.run(np.inf, max_steps=40)
    assert part.plastic_work > 0.0  # it did yield
    assert part.viscous_energy > 0.0
    assert part.hourglass_energy != 0.0
    np.testing.assert_allclose(sim.momentum(), p0, rtol=0.0, atol=1e-13 * scale)


def test_bodies_do_not_interact():
    a = box([0.0, 0.0, 0.0], [0.02, 0.01, 0.01], dx=0.0025, density=RHO, part=1,
            velocity=[-20.0, 0.0, 0.0])  # fmt: skip
    b = box([0.02, 0.0, 0.0], [0.04, 0.01, 0.01], dx=0.0025, density=RHO, part=2,
            gid_start=a.n)  # fmt: skip
    a.v[:, 0] *= np.linspace(0.5, 1.0, a.n)  # a deforming body
    ps = ParticleSet.concatenate([a, b])
    mat = Material(Elastic(RHO, e=E, pr=0.3))
    part = TotalLagrangianSPHPart(ps, {1: mat, 2: mat})
    sim = Simulation([part], comm=MPI.COMM_SELF, progress=False)
    sim.run(np.inf, max_steps=10)
    ps = part.ps
    two = ps.part == 2
    assert np.abs(ps.v[~two, 0] - a.v[:, 0]).max() > 0.1  # the first body strains
    assert np.abs(ps.v[two]).max() < 1e-9  # at rest but for the round-off of F = I
    with pytest.raises(ValueError, match="no entry for part id"):
        TotalLagrangianSPHPart(ps, {1: mat})


def _bar(nx: int, *, viscosity=None, tssfac: float = 0.9):
    """A free-free bar (PR 0) in its fundamental mode; returns (period / exact - 1, sim)."""
    dx = L / nx
    ps = box([0.0, 0.0, 0.0], [L, 3 * dx, 3 * dx], dx=dx, density=RHO)
    mode = np.cos(np.pi * ps.x[:, 0] / L)
    ps.v[:, 0] = mode
    part = TotalLagrangianSPHPart(ps, Material(Elastic(RHO, e=E, pr=0.0)), viscosity=viscosity)
    sim = Simulation([part], comm=MPI.COMM_SELF, progress=False, tssfac=tssfac)
    weight = part.m * mode
    norm = float(np.sum(weight * mode))
    ts: list[float] = []
    qs: list[float] = []

    def probe(s):
        # v^{n+1/2} is recorded at t^{n+1}: its time is t - dt / 2
        ts.append(s.t - 0.5 * s.dt)
        qs.append(float(np.sum(weight * part.v[:, 0])) / norm)

    sim.add_callback(probe)
    exact = 2.0 * L / np.sqrt(E / RHO)
    sim.run(1.5 * exact)
    t = np.array(ts)
    q = np.array(qs)
    k = np.flatnonzero(np.sign(q[1:]) != np.sign(q[:-1]))
    zeros = t[k] - q[k] * (t[k + 1] - t[k]) / (q[k + 1] - q[k])
    assert zeros.size >= 2
    return 2.0 * (zeros[1] - zeros[0]) / exact - 1.0, sim


def test_bar_period_converges():
    errs = [abs(_bar(nx, viscosity=ArtificialViscosity.none())[0]) for nx in (20, 40, 80)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[0] < 5e-3
    assert errs[-1] < 4e-4
    assert (orders > 1.5).all(), (errs, orders)


def test_energy_balance():
    c = np.sqrt(E / RHO)
    omega = np.pi * c / L
    devs = []
    for tssfac in (0.9, 0.45):
        _, sim = _bar(40, tssfac=tssfac)  # LS-DYNA's default viscosity
        h = sim.history
        ratio = np.array(h["energy_ratio"])
        dt = float(np.nanmax(h["dt"]))
        dev = float(np.abs(ratio - 1.0).max())
        assert dev < 0.5 * (omega * dt) ** 2, (dev, omega * dt)
        e = sim.energies()
        assert e["viscous"] > 0.0
        devs.append(dev)
    assert devs[1] < devs[0] / 3.0


def test_restart(tmp_path):
    def make():
        dx = L / 20
        ps = box([0.0, 0.0, 0.0], [L, 3 * dx, 3 * dx], dx=dx, density=RHO)
        ps.v[:, 0] = 5.0 * np.cos(np.pi * ps.x[:, 0] / L)
        ps.v[:, 1] = 1.0 * np.sin(np.pi * ps.x[:, 0] / L)
        mat = Material(PlasticKinematic(RHO, e=E, pr=0.3, sigy=1e6, etan=1e9))
        part = TotalLagrangianSPHPart(ps, mat)
        return part, Simulation([part], comm=MPI.COMM_WORLD, progress=False)

    full_part, full = make()
    full.run(np.inf, max_steps=30)
    _, a = make()
    a.run(np.inf, max_steps=15)
    path = a.checkpoint(Path(MPI.COMM_WORLD.bcast(str(tmp_path), root=0)) / "tl.npz")
    part_b, b = make()
    b.restart(path)
    b.run(np.inf, max_steps=15)
    assert b.step_count == full.step_count == 30
    assert part_b.plastic_work > 0.0
    np.testing.assert_allclose(part_b.x, full_part.x, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(part_b.v, full_part.v, rtol=1e-12, atol=1e-12)
    for key in ("kinetic", "internal", "hourglass", "viscous", "plastic"):
        assert b.energies()[key] == pytest.approx(full.energies()[key], rel=1e-12, abs=1e-300)
