"""Symmetry planes of total-Lagrangian SPH (``*BOUNDARY_SPH_SYMMETRY_PLANE`` with FORM 7 / 8).

* a half body with a plane is the mirrored whole body: a jittered, plastically flowing,
  viscous, hourglass-controlled block cut by the plane x = 0 (and, for a corner, y = 0) moves
  as the same half of the whole block modelled without planes, particle for particle, to
  round-off, and its energies are half the whole's;
* the face particles' kernel support is complete: their moment matrix is the identity and the
  boundary term sum_j V_j g_ij vanishes at the plane, as in the interior;
* a plane is a fixed end of a bar: the quarter-wave period 4 L / c of a fixed-free bar
  (PR 0, exactly 1D) converges at second order;
* a deck's plane builds the images; a plane whose normal points out of the body, or planes
  that are not orthogonal, are refused naming the card;
* a checkpoint of a part with a plane continues exactly (on the run's ranks).
"""

from __future__ import annotations

from mpi4py import MPI

import numpy as np
import pytest
from deck_helpers import tl_elastic_deck
from restart_helpers import stopped_and_restarted

from fenics_sph.materials.strength import Elastic, Material, PlasticKinematic
from fenics_sph.simulation import Simulation
from fenics_sph.sph.generators import box
from fenics_sph.sph.options import ArtificialViscosity
from fenics_sph.sph.particles import ParticleSet
from fenics_sph.sph.symmetry import SymmetryPlane
from fenics_sph.sph.total_lagrangian import TotalLagrangianSPHPart

RHO = 7800.0
E = 200e9
MAT = Material(PlasticKinematic(RHO, e=E, pr=0.3, sigy=200e6, etan=1e9))


def _half_and_whole(corner: bool):
    """A jittered block in x, y > 0 (y only with ``corner``) and its mirrored whole."""
    dx = 0.01
    hi = [0.05, 0.04, 0.03]
    half = box([0.0, 0.0, 0.0], hi, dx=dx, density=RHO)
    rng = np.random.default_rng(5)
    half.x[:] += 0.2 * dx * rng.uniform(-1.0, 1.0, half.x.shape)
    half.x[:, :2] = np.abs(half.x[:, :2])  # stay on the planes' side
    half.v[:] = 20.0 * rng.normal(size=half.v.shape)
    maps = [np.array([1.0, 1.0, 1.0]), np.array([-1.0, 1.0, 1.0])]
    if corner:
        maps += [np.array([1.0, -1.0, 1.0]), np.array([-1.0, -1.0, 1.0])]
    pieces = []
    for k, s in enumerate(maps):
        piece = ParticleSet(dim=3, x=half.x * s, v=half.v * s, m=half.m, rho=half.rho,
                            h=half.h, gid=np.arange(half.n) + k * half.n)  # fmt: skip
        pieces.append(piece)
    planes = [SymmetryPlane((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))]
    if corner:
        planes.append(SymmetryPlane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0)))
    return half, ParticleSet.concatenate(pieces), planes, len(maps)


@pytest.mark.parametrize(("corner", "quadratic"), [(False, False), (True, False), (True, True)])
def test_half_body_is_the_mirrored_whole(corner, quadratic):
    """With ``quadratic`` the image rows' mirrored weights and the stable step's factor (whose
    bound reads an image row's sums as its source's) are the whole body's too."""
    half, whole, planes, copies = _half_and_whole(corner)
    visc = ArtificialViscosity(alpha=1.0, beta=2.0)
    part_h = TotalLagrangianSPHPart(half, MAT, viscosity=visc, hourglass=0.1,
                                    symmetry_planes=planes, quadratic=quadratic)  # fmt: skip
    part_w = TotalLagrangianSPHPart(whole, MAT, viscosity=visc, hourglass=0.1,
                                    quadratic=quadratic)  # fmt: skip
    assert part_h.stable_dt() == pytest.approx(part_w.stable_dt(), rel=1e-12)
    assert part_h.n_owned == half.n and part_h.n_images > 0
    sims = [Simulation([p], comm=MPI.COMM_SELF, progress=False) for p in (part_h, part_w)]
    for sim in sims:
        sim.run(np.inf, max_steps=40)
    n = half.n
    scale_x = float(np.abs(part_w.x).max())
    scale_v = float(np.abs(part_w.v).max())
    np.testing.assert_allclose(part_h.x, part_w.x[:n], rtol=0.0, atol=1e-12 * scale_x)
    np.testing.assert_allclose(part_h.v, part_w.v[:n], rtol=0.0, atol=1e-9 * scale_v)
    assert part_w.plastic_work > 0.0 and part_w.viscous_energy > 0.0
    eh, ew = sims[0].energies(), sims[1].energies()
    for key in ("kinetic", "internal", "plastic", "viscous", "hourglass"):
        assert copies * eh[key] == pytest.approx(ew[key], rel=1e-8), key


def test_plane_completes_the_face_support():
    dx = 0.01
    ps = box([0.0, 0.0, 0.0], [0.06, 0.06, 0.06], dx=dx, density=RHO)
    mat = Material(Elastic(RHO, e=E, pr=0.3))
    plane = SymmetryPlane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    for planes in ((), (plane,)):
        part = TotalLagrangianSPHPart(ps, mat, symmetry_planes=planes)
        n = part.n_owned
        i = int(np.argmin(np.linalg.norm(part.X[:n] - [0.03, 0.03, 0.0], axis=1)))  # face centre
        k = slice(part.offsets[i], part.offsets[i + 1])
        j = part.indices[k]
        moment = np.einsum("k,ka,kb->ab", part.vol0[j], part._X[j] - part._X[i], part._g[k])
        boundary = np.einsum("k,ka->a", part.vol0[j], part._g[k]) * dx
        np.testing.assert_allclose(moment, np.eye(3), atol=1e-12)  # FORM 8 either way
        if planes:
            assert np.abs(boundary).max() < 1e-12
        else:  # the one-sided support of a face particle
            assert abs(boundary[2]) > 0.1


def _fixed_free_period(nx: int) -> float:
    """A bar on x in [0, L] with a plane at x = 0 in its quarter-wave mode: period / exact - 1."""
    length = 0.1
    dx = length / nx
    ps = box([0.0, 0.0, 0.0], [length, 3 * dx, 3 * dx], dx=dx, density=RHO)
    mode = np.sin(0.5 * np.pi * ps.x[:, 0] / length)
    ps.v[:, 0] = mode
    part = TotalLagrangianSPHPart(ps, Material(Elastic(RHO, e=E, pr=0.0)),
                                  viscosity=ArtificialViscosity.none(),
                                  symmetry_planes=[SymmetryPlane((0.0, 0.0, 0.0),
                                                                 (1.0, 0.0, 0.0))])  # fmt: skip
    sim = Simulation([part], comm=MPI.COMM_SELF, progress=False)
    weight = part.m * mode
    ts: list[float] = []
    qs: list[float] = []
    sim.add_callback(lambda s: (ts.append(s.t - 0.5 * s.dt),
                                qs.append(float(weight @ part.v[:, 0]))))  # fmt: skip
    exact = 4.0 * length / np.sqrt(E / RHO)
    sim.run(1.3 * exact)
    t, q = np.array(ts), np.array(qs)
    k = np.flatnonzero(np.sign(q[1:]) != np.sign(q[:-1]))
    zeros = t[k] - q[k] * (t[k + 1] - t[k]) / (q[k + 1] - q[k])
    return float(2.0 * (zeros[1] - zeros[0]) / exact - 1.0)


def test_plane_is_a_fixed_end():
    errs = [abs(_fixed_free_period(nx)) for nx in (10, 20, 40)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[1] < 5e-3, errs
    assert (orders > 1.5).all(), (errs, orders)


def _deck(head_x: float, second: str = "") -> str:
    plane = "*BOUNDARY_SPH_SYMMETRY_PLANE\n" + "       0.0" * 3 + f"{head_x:10.1f}"
    plane += "       0.0" * 2
    return tl_elastic_deck((6, 3, 3), plane + "\n" + second)


def test_deck_symmetry_plane():
    from fenics_sph.deck.build import build_simulation
    from fenics_sph.keyword import KeywordError, parse_deck

    sim, info = build_simulation(parse_deck(_deck(1.0), source="bar.k"), comm=MPI.COMM_WORLD)
    (part,) = sim.parts
    # the reach 2 h = 24 holds two layers of 9
    assert isinstance(part, TotalLagrangianSPHPart) and part.n_images == 18
    assert info.n_symmetry_planes == 1 and part.n_owned == 54
    with pytest.raises(KeywordError, match=r"BOUNDARY_SPH_SYMMETRY_PLANE.*behind"):
        build_simulation(parse_deck(_deck(-1.0), source="bar.k"), comm=MPI.COMM_WORLD)
    oblique = ("*BOUNDARY_SPH_SYMMETRY_PLANE\n" + "       0.0" * 3 + "       1.0       1.0"
               + "       0.0\n")  # fmt: skip
    with pytest.raises(KeywordError, match=r"BOUNDARY_SPH_SYMMETRY_PLANE.*orthogonal"):
        build_simulation(parse_deck(_deck(1.0, oblique), source="bar.k"), comm=MPI.COMM_WORLD)


def test_restart_with_a_plane(tmp_path):
    """A checkpoint of a part with a plane continues exactly (the images follow the restored
    particles)."""

    def make():
        half, _, planes, _ = _half_and_whole(False)
        part = TotalLagrangianSPHPart(half, MAT, symmetry_planes=planes)
        return part, Simulation([part], comm=MPI.COMM_WORLD, progress=False)

    (full_part, full), (part_b, b) = stopped_and_restarted(make, tmp_path, 30)
    np.testing.assert_allclose(part_b.x, full_part.x, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(part_b.v, full_part.v, rtol=1e-12, atol=1e-12)
    for key in ("kinetic", "internal", "hourglass", "viscous", "plastic"):
        assert b.energies()[key] == pytest.approx(full.energies()[key], rel=1e-12, abs=1e-300)
