"""SPH dynamics: walls, deactivation, instability handling, multi-part systems, symmetry ghosts."""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest

from fenics_sph.coupling.walls import RigidWall
from fenics_sph.errors import InstabilityError
from fenics_sph.materials.eos import IdealGas
from fenics_sph.materials.strength import Elastic, Material, Null
from fenics_sph.simulation import Output, Simulation
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.generators import box
from fenics_sph.sph.options import ArtificialViscosity
from fenics_sph.sph.part import Box, SPHPart
from fenics_sph.sph.symmetry import SymmetryPlane, make_mirror_ghosts

RHO = 1000.0
ELASTIC = Material(Elastic(RHO, e=1.0e7, pr=0.3))


def _block(dim: int = 2, n: int = 8, velocity=None, part: int = 0, lower=None) -> object:
    lo = np.zeros(dim) if lower is None else np.asarray(lower, float)
    return box(tuple(lo), tuple(lo + 1.0), dx=1.0 / n, density=RHO, velocity=velocity, part=part,
               gid_start=10000 * part)  # fmt: skip


def test_stonewall_stops_a_falling_block_and_closes_the_energy_balance():
    """A block dropped at 2 m/s on a stonewall: the wall takes the normal momentum and the
    energy it removes (stonewall energy) closes the balance; no particle crosses the wall."""
    ps = _block(velocity=(0.0, -2.0), lower=(0.0, 0.01))
    part = SPHPart(ps, ELASTIC, formulation=Formulation.AVERAGED,
                   viscosity=ArtificialViscosity(1.0, 1.0))  # fmt: skip
    wall = RigidWall((0.0, 0.0), (0.0, 1.0))
    sim = Simulation([part], comm=MPI.COMM_SELF, walls=[wall], progress=False)
    ke0 = 0.5 * part.m.sum() * 4.0
    res = sim.run(0.08)
    h = res.history
    assert min(part.x[:, 1]) >= -1e-12
    assert h["wall"][-1] > 0.0
    # kinetic + internal + wall energy equals the initial kinetic energy (no gravity)
    total = h["kinetic"][-1] + h["internal"][-1] + h["wall"][-1]
    assert total == pytest.approx(ke0, rel=0.02)
    assert res.energies["energy_ratio"] == pytest.approx(1.0, abs=0.02)


def test_maxv_and_box_deactivate_particles():
    """MAXV deactivates particles faster than the limit; BOXID those that leave the box."""
    ps = _block(n=6)
    ps.v[:5] = (50.0, 0.0)  # five fast particles
    part = SPHPart(ps, ELASTIC, maxv=10.0, box=Box((-0.5, -0.5), (1.02, 1.5)))
    sim = Simulation([part], comm=MPI.COMM_SELF, progress=False)
    sim.run(1.0, max_steps=3)
    fast = part.ps.gid[: part.n_owned] < 5  # (rows in cell order: the ids name the particles)
    assert not part.active[fast].any()
    # inactive particles neither move nor count in the mass
    assert part.total_mass() == pytest.approx(part.m[~fast].sum(), rel=1e-14)
    ps2 = _block(n=6, velocity=(3.0, 0.0))
    part2 = SPHPart(ps2, ELASTIC, box=Box((-0.5, -0.5), (1.0 + 1e-3, 1.5)))
    sim2 = Simulation([part2], comm=MPI.COMM_SELF, progress=False)
    sim2.run(1.0, max_steps=100)
    outside = part2.x[:, 0] > 1.0 + 1e-3
    assert outside.any()
    assert not part2.active[outside].any()


def test_instability_names_the_particle_and_writes_the_last_good_state(tmp_path):
    """A run forced past its stable time step stops with InstabilityError naming a particle,
    its part and the time, and the last good state is written as CSV."""
    comm = MPI.COMM_SELF
    ps = _block(n=8, velocity=(0.0, 0.0), part=3)
    rng = np.random.default_rng(1)
    ps.v[:] = rng.normal(0.0, 5.0, ps.v.shape)
    part = SPHPart(ps, ELASTIC, viscosity=ArtificialViscosity.none())
    real = part.stable_dt
    part.stable_dt = lambda: 8.0 * real()
    sim = Simulation([part], comm=comm, progress=False, checkpoint_every=1,
                     output=Output(tmp_path, plot=False))  # fmt: skip
    with pytest.raises(InstabilityError) as err:
        sim.run(10.0, max_steps=400)
    msg = str(err.value)
    assert "particle" in msg and "(part 3)" in msg and "t=" in msg
    assert err.value.last_good is not None
    path = err.value.last_good.split(", ")[0]
    from fenics_sph.io.history import read_csv

    good = read_csv(path)
    assert np.isfinite(good["density"]).all() and (good["density"] > 0).all()
    assert good["x"].shape[0] == ps.n


def test_two_parts_with_different_materials_interact_and_conserve_momentum():
    """A gas part and an elastic part in one SPHPart: each part's particles get their own
    EOS, and the averaged pair forces keep the total momentum exact across the interface."""
    solid = _block(n=8, part=1, velocity=(1.0, 0.0))
    gas = _block(n=8, part=2, lower=(1.0, 0.0))
    gas.e[:] = 1.0e5 / (0.4 * RHO)
    ps = type(solid).concatenate([solid, gas])
    mats = {1: ELASTIC, 2: Material(Null(RHO, pc=-np.inf), IdealGas(RHO, gamma=1.4))}
    part = SPHPart(ps, mats, formulation=Formulation.AVERAGED,
                   viscosity=ArtificialViscosity.none())  # fmt: skip
    sim = Simulation([part], comm=MPI.COMM_SELF, progress=False)
    p0 = sim.momentum()
    sim.run(1.0, max_steps=100)
    p1 = sim.momentum()
    scale = float(np.abs(part.m[:, None] * part.v).sum())
    assert np.abs(p1 - p0).max() <= 1e-12 * scale
    # gas pressure follows the ideal gas law particle by particle
    n = part.n_owned
    g = part.ps.part[:n] == 2
    expected = 0.4 * part.ps.rho[:n][g] * part.ps.e[:n][g]
    np.testing.assert_allclose(part.ps.p[:n][g], expected, rtol=1e-12)
    # the solid particles felt the gas: their momentum changed
    assert abs(sim.momentum()[0] - (part.m[~g] * part.v[~g, 0]).sum()) > 0.0


def test_corner_of_two_symmetry_planes_gets_three_images():
    """Near a corner a particle has a mirror in each plane and one in both (the diagonal)."""
    x = np.array([[0.1, 0.2], [0.5, 0.5]])
    radius = np.array([0.3, 0.3])
    planes = (SymmetryPlane((0.0, 0.0), (1.0, 0.0)), SymmetryPlane((0.0, 0.0), (0.0, 1.0)))
    g = make_mirror_ghosts(x, radius, planes)
    assert g.n == 3
    images = np.array([g.q[k, :2, :2] @ x[g.src[k]] + g.t[k, :2] for k in range(g.n)])
    expected = {(-0.1, 0.2), (0.1, -0.2), (-0.1, -0.2)}
    assert {tuple(np.round(p, 12)) for p in images} == expected


def test_formulation_per_part_sets_flags():
    """Each part's formulation reaches its particles (gather part, averaged renormalized part)."""
    a = _block(n=4, part=1)
    b = _block(n=4, part=2, lower=(1.0, 0.0))
    ps = type(a).concatenate([a, b])
    part = SPHPart(ps, ELASTIC, formulation={1: Formulation.GATHER,
                                             2: Formulation.RENORMALIZED_AVERAGED})  # fmt: skip
    n1 = a.n
    assert (part.form[:n1] == 0).all()
    assert (part.form[n1:] == 3).all()
    with pytest.raises(ValueError, match="parts"):
        SPHPart(ps, ELASTIC, formulation={1: Formulation.GATHER})


def test_renormalized_velocity_gradient_is_exact_for_linear_motion():
    """On a jittered cloud the renormalized velocity gradient equals the imposed linear field
    (interior and boundary particles alike), which the plain one does not."""
    rng = np.random.default_rng(3)
    ps = _block(dim=3, n=7)
    ps.x[:] += rng.uniform(-0.15, 0.15, ps.x.shape) / 7
    grad = np.array([[0.3, -1.0, 0.2], [0.5, 0.1, -0.4], [0.0, 0.7, -0.2]])
    ps.v[:] = ps.x @ grad.T
    for form, exact in ((Formulation.RENORMALIZED_GATHER, True), (Formulation.GATHER, False),
                        (Formulation.RENORMALIZED_AVERAGED, True)):  # fmt: skip
        part = SPHPart(ps, ELASTIC, formulation=form)
        part.compute_forces(0.0, 0.0)
        err = np.abs(part._lgrad - np.pad(grad, ((0, 0), (0, 0)))[None]).max()
        if exact:
            assert err < 1e-11
        else:
            assert err > 1e-3


def test_bad_input_is_reported():
    ps = _block(n=4)
    with pytest.raises(ValueError, match="maxv"):
        SPHPart(ps, ELASTIC, maxv=-1.0)
    with pytest.raises(ValueError, match="rebalance must be >= 1"):
        SPHPart(ps, ELASTIC, comm=MPI.COMM_WORLD, rebalance=0.5)
    with pytest.raises(ValueError, match="TSSFAC"):
        Simulation([SPHPart(ps, ELASTIC)], comm=MPI.COMM_SELF, tssfac=1.5)
    with pytest.raises(ValueError, match="gravity"):
        Simulation([SPHPart(ps, ELASTIC)], comm=MPI.COMM_SELF, gravity=(0.0, 0.0, -9.81))
