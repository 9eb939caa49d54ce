"""SPH solid dynamics: wave speed, conservation, plastic impact, symmetry planes.

Each test runs the explicit driver on a small particle set and asserts a physical number: the
longitudinal wave speed against sqrt((K + 4/3 G) / rho), momentum and energy conservation of a
free elastic body, the energy balance of a plastic impact on a stonewall, and a symmetry-plane
model against the mirrored full one.
"""

from __future__ import annotations

import math

from mpi4py import MPI

import numpy as np
import pytest

from fenics_sph.coupling.walls import RigidWall
from fenics_sph.materials.strength import Elastic, Material, PlasticKinematic
from fenics_sph.simulation import Simulation
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.generators import box
from fenics_sph.sph.options import ArtificialViscosity, SmoothingLength
from fenics_sph.sph.part import SPHPart
from fenics_sph.sph.symmetry import SymmetryPlane

COMM = MPI.COMM_WORLD


def _sim(part: SPHPart, **kw) -> Simulation:
    return Simulation([part], comm=COMM, progress=False, **kw)


# --- (a) longitudinal wave speed ---------------------------------------------------------------
def _lattice_gradient_factor(cslh: float) -> float:
    """sum_j dx (x_j - x_i) dW/dx(x_i - x_j) on a uniform 1D lattice: the SPH slope of x.

    1 for an exact gradient; with the cubic spline (eq. 2.1, C = 2/3) and h = 1.2 dx it is
    1.0224, so the plain (not renormalised) SPH stiffness is 1.0224^2 too large in 1D.
    """
    j = np.arange(-4, 5)
    j = j[j != 0]
    y = np.abs(j) / cslh
    dtheta = (2.0 / 3.0) * np.where(
        y <= 1.0, -3.0 * y + 2.25 * y**2, np.where(y <= 2.0, -0.75 * (2.0 - y) ** 2, 0.0)
    )
    # x_i = 0, x_j = j dx: (x_j - x_i) dtheta(|j| / cslh) / cslh^2 sign(x_i - x_j)
    return float(-np.sum(np.abs(j) * dtheta) / cslh**2)


@pytest.mark.parametrize(
    "formulation", [Formulation.AVERAGED, Formulation.RENORMALIZED_AVERAGED],
    ids=lambda f: f.name.lower(),
)  # fmt: skip
def test_uniaxial_strain_wave_speed(formulation):
    """A 1D bar hits a stonewall; the compression front runs at c = sqrt((K + 4/3 G) / rho).

    The front is where the particle velocity has fallen to half the impact speed (the middle of
    the smeared step); its position against time is fitted by least squares. The renormalised
    form differentiates linear fields exactly and must give c within 1 %; the plain one gives
    c times the lattice slope factor of the kernel (1.0224 at h = 1.2 dx, measured
    independent of dx and of the viscosity), within 0.5 %.
    """
    e, nu, rho = 1.0, 0.25, 1.0
    k = e / (3 * (1 - 2 * nu))
    g = e / (2 * (1 + nu))
    c = math.sqrt((k + 4.0 / 3.0 * g) / rho)
    v0 = 1.0e-3 * c  # strains of 1e-3: linear elasticity
    dx = 1.0 / 400
    ps = box([0.0], [1.0], dx=dx, density=rho, velocity=[-v0])
    part = SPHPart(ps, Material(Elastic(rho, e=e, pr=nu)), formulation=formulation)
    # the wall touches the first particle (the bar's end is half a spacing behind it)
    sim = _sim(part, walls=[RigidWall((0.5 * dx,), (1.0,))])
    times: list[float] = []
    fronts: list[float] = []

    def probe(s: Simulation) -> None:
        if s.step_count % 10:
            return
        x = part.x[:, 0]
        v = part.v[:, 0]
        # from the undisturbed end towards the wall: first particle slowed below v0 / 2
        stopped = np.flatnonzero(v > -0.5 * v0)
        if stopped.size == 0:
            return
        i = int(stopped.max())
        if i + 1 >= x.size:
            return
        a = (-0.5 * v0 - v[i]) / (v[i + 1] - v[i])
        times.append(s.t)
        fronts.append(x[i] + a * (x[i + 1] - x[i]))

    sim.add_callback(probe)
    sim.run(0.6 / c)
    t = np.asarray(times)
    f = np.asarray(fronts)
    sel = (t > 0.1 / c) & (f < 0.9)  # after the start-up, before the free end
    assert sel.sum() > 10
    speed = np.polyfit(t[sel], f[sel], 1)[0]
    if formulation is Formulation.RENORMALIZED_AVERAGED:
        assert speed == pytest.approx(c, rel=0.01)
    else:
        factor = _lattice_gradient_factor(1.2)
        assert factor == pytest.approx(1.0224, abs=1e-4)
        assert speed == pytest.approx(c * factor, rel=0.005)
        assert speed == pytest.approx(c, rel=0.03)


# --- (b) free elastic body: momentum and energy -----------------------------------------------
def _free_block(formulation: Formulation) -> tuple[SPHPart, float]:
    e, nu, rho = 1.0, 0.3, 1.0
    c = math.sqrt(e * (1 - nu) / ((1 + nu) * (1 - 2 * nu)) / rho)
    ps = box([0.0, 0.0], [1.0, 1.0], dx=1.0 / 20, density=rho)
    x, y = ps.x[:, 0], ps.x[:, 1]
    amp = 0.01 * c
    # a smooth field with shear and dilatation, and a net momentum to keep
    ps.v[:, 0] = amp * (np.sin(math.pi * y) + 0.5 * np.cos(math.pi * x) + 0.2)
    ps.v[:, 1] = amp * (np.sin(math.pi * x) * np.cos(math.pi * y) - 0.1)
    smooth = SmoothingLength(evolve=False) if formulation in (
        Formulation.GATHER, Formulation.RENORMALIZED_GATHER) else SmoothingLength()  # fmt: skip
    part = SPHPart(
        ps,
        Material(Elastic(rho, e=e, pr=nu)),
        formulation=formulation,
        viscosity=ArtificialViscosity.none(),
        smoothing=smooth,
    )
    return part, amp


@pytest.mark.parametrize("formulation", list(Formulation), ids=lambda f: f.name.lower())
def test_free_block_energy_conserved(formulation):
    """Kinetic + internal energy of a free elastic block drifts < 0.5 % over 1000 steps."""
    part, _ = _free_block(formulation)
    sim = _sim(part)
    summary = sim.run(1.0e3, max_steps=1000)
    assert summary.steps == 1000
    total = np.asarray(summary.history["total"])
    kinetic = np.asarray(summary.history["kinetic"])
    assert kinetic.min() < 0.9 * kinetic[0]  # energy does move into strain energy
    assert np.max(np.abs(total - total[0])) < 5e-3 * total[0]


@pytest.mark.parametrize(
    "formulation",
    [Formulation.AVERAGED, Formulation.RENORMALIZED_AVERAGED, Formulation.GATHER],
    ids=lambda f: f.name.lower(),
)
def test_free_block_momentum_conserved(formulation):
    """Linear momentum to round-off: averaged forms always, gather ones while h is equal.

    The SPHPart docstring: the pair force is antisymmetric for FORM 2 and 3, and for FORM 0 and
    1 as long as all smoothing lengths are equal (here h is kept at h0). The renormalised gather
    form has C_i != C_j and is not antisymmetric, so it is not in this list.
    """
    part, amp = _free_block(formulation)
    sim = _sim(part)
    p0 = sim.momentum()
    scale = float(np.sum(part.m)) * amp
    sim.run(1.0e3, max_steps=500)
    drift = np.max(np.abs(sim.momentum() - p0))
    assert drift < 1e3 * np.finfo(float).eps * scale


# --- (c) plastic impact on a stonewall --------------------------------------------------------
def test_plastic_impact_energy_balance():
    """1D uniaxial-strain impact, bilinear plasticity: W_p > 0 and E_total / E_0 within 2 %.

    The impact speed is 6 x the velocity at the Hugoniot elastic limit
    (sigma_HEL = (1 - nu) / (1 - 2 nu) sigma_y, v_HEL = sigma_HEL / (rho c)), so the wall end
    yields; the kinetic energy goes into internal energy (elastic and plastic) and the energy
    taken by the stonewall, and the glstat energy ratio has to stay at 1.
    """
    e, nu, rho, sigy = 1.0, 0.3, 1.0, 1.0e-3
    k = e / (3 * (1 - 2 * nu))
    g = e / (2 * (1 + nu))
    c = math.sqrt((k + 4.0 / 3.0 * g) / rho)
    v_hel = (1 - nu) / (1 - 2 * nu) * sigy / (rho * c)
    v0 = 6.0 * v_hel
    dx = 1.0 / 200
    ps = box([0.0], [1.0], dx=dx, density=rho, velocity=[-v0])
    mat = Material(PlasticKinematic(rho, e=e, pr=nu, sigy=sigy, etan=0.01 * e, beta=1.0))
    part = SPHPart(ps, mat, formulation=Formulation.AVERAGED, viscosity=ArtificialViscosity())
    sim = _sim(part, walls=[RigidWall((0.5 * dx,), (1.0,))])
    summary = sim.run(1.5 / c)
    en = summary.energies
    ke0 = summary.history["kinetic"][0]
    assert ke0 == pytest.approx(0.5 * v0**2, rel=1e-12)  # mass 1, speed v0
    assert en["plastic"] > 0.05 * ke0
    assert en["kinetic"] < 0.9 * ke0
    ratio = np.asarray(summary.history["energy_ratio"])
    assert np.max(np.abs(ratio - 1.0)) < 0.02


# --- (d) symmetry plane against the mirrored full model ---------------------------------------
def _velocity(x: np.ndarray) -> np.ndarray:
    """A field mirror-symmetric about x = 0: v_x odd in x, v_y even."""
    v = np.empty_like(x)
    v[:, 0] = 0.02 * np.sin(math.pi * x[:, 0]) * (1.0 + x[:, 1])
    v[:, 1] = 0.02 * np.cos(math.pi * x[:, 0]) * x[:, 1]
    return v


@pytest.mark.parametrize(
    "formulation",
    [Formulation.AVERAGED, Formulation.RENORMALIZED_GATHER],
    ids=lambda f: f.name.lower(),
)
def test_symmetry_plane_matches_full_model(formulation):
    """A half block with a SymmetryPlane at x = 0 is the x > 0 half of the full block."""
    rho, e, nu = 1.0, 1.0, 0.3
    mat = Material(Elastic(rho, e=e, pr=nu))
    dx = 1.0 / 16
    full_ps = box([-1.0, 0.0], [1.0, 1.0], dx=dx, density=rho)
    half_ps = box([0.0, 0.0], [1.0, 1.0], dx=dx, density=rho)
    full_ps.v[:] = _velocity(full_ps.x)
    half_ps.v[:] = _velocity(half_ps.x)
    kw = {"formulation": formulation, "viscosity": ArtificialViscosity()}
    full = SPHPart(full_ps, mat, **kw)
    half = SPHPart(half_ps, mat, symmetry_planes=(SymmetryPlane((0.0, 0.0), (1.0, 0.0)),), **kw)
    # match the half block's particles with the full block's x > 0 ones by position, as ids
    right = np.flatnonzero(full.x[:, 0] > 0.0)
    d = np.linalg.norm(full.x[right, None, :] - half.x[None, :, :], axis=-1)
    match_gid = full.ps.gid[right[np.argmin(d, axis=0)]][np.argsort(half.ps.gid[: half.n_owned])]
    assert np.max(np.min(d, axis=0)) < 1e-12

    sim_full = _sim(full)
    sim_half = _sim(half)
    for _ in range(100):
        sim_full.step()
        sim_half.step()
        assert sim_half.dt == pytest.approx(sim_full.dt, rel=1e-12)
    # the parts store their particles in cell order: the rows of the matched ids, now
    row_of = np.empty(full.n_owned, np.int64)
    row_of[full.ps.gid[: full.n_owned]] = np.arange(full.n_owned)
    match = row_of[match_gid[half.ps.gid[: half.n_owned]]]
    scale_x = 1.0
    scale_v = float(np.max(np.abs(full.v)))
    assert np.max(np.abs(half.x - full.x[match])) < 1e-10 * scale_x
    assert np.max(np.abs(half.v - full.v[match])) < 1e-10 * scale_v
    assert np.max(np.abs(half.ps.s[: half.n_owned] - full.ps.s[match])) < 1e-10 * max(
        float(np.max(np.abs(full.ps.s))), 1e-300
    )
    # the mirror image of the right half is the left half
    left = np.flatnonzero(full.x[:, 0] < 0.0)
    mirrored = full.x[left] * np.array([-1.0, 1.0])
    dl = np.linalg.norm(mirrored[:, None, :] - half.x[None, :, :], axis=-1)
    assert np.max(np.min(dl, axis=1)) < 1e-10
    assert sim_full.step_count == 100
