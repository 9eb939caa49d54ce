"""SPH fluids against reference solutions: Sod's shock tube, a resting column, a dam break.

Each test runs the library directly with the options of the matching demo (demos/demo_sod.py,
demos/demo_dam_break.py), coarse enough to take a few seconds. The parts are not distributed:
under mpiexec every rank runs the same model, and the results must agree on all ranks.
"""

from __future__ import annotations

import math

from mpi4py import MPI

import numpy as np
import pytest

from fenics_sph.analytic import MARTIN_MOYCE_1952, l1_error, sod_shock_tube
from fenics_sph.coupling.walls import RigidWall
from fenics_sph.materials.eos import IdealGas, Tait
from fenics_sph.materials.strength import Material, Null
from fenics_sph.simulation import Simulation
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.generators import box
from fenics_sph.sph.options import ArtificialViscosity, DensityUpdate
from fenics_sph.sph.part import SPHPart
from fenics_sph.sph.particles import ParticleSet
from fenics_sph.sph.symmetry import SymmetryPlane

G = 9.81
RHO_WATER = 1000.0


def _same_on_all_ranks(value: float) -> float:
    """Every rank holds the whole (undistributed) part: the answers must be identical."""
    comm = MPI.COMM_WORLD
    lo = comm.allreduce(value, op=MPI.MIN)
    hi = comm.allreduce(value, op=MPI.MAX)
    assert lo == hi, f"ranks disagree: {lo} != {hi}"
    return value


# --- (a) Sod's shock tube ------------------------------------------------------------------------
def _sod_l1(
    n: int,
    cslh: float = 2.0,
    formulation: Formulation = Formulation.AVERAGED,
    viscosity: ArtificialViscosity | None = None,
) -> float:
    """L1(rho) at t = 0.2 of Sod's tube with n equal-mass particles (8 : 1 left : right)."""
    n_left = round(n * 8 / 9)
    n_right = n - n_left
    x = np.concatenate([
        -0.5 + (np.arange(n_left) + 0.5) * 0.5 / n_left,
        (np.arange(n_right) + 0.5) * 0.5 / n_right,
    ])  # fmt: skip
    rho = np.where(x < 0.0, 1.0, 0.125)
    p = np.where(x < 0.0, 1.0, 0.1)
    m = 0.5 / n_left
    gas = ParticleSet(1, x.reshape(-1, 1), None, m, rho, cslh * m / rho, e=p / (0.4 * rho))
    part = SPHPart(
        gas,
        Material(Null(1.0, mu=0.0, pc=-np.inf), IdealGas(1.0, gamma=1.4)),
        formulation=formulation,
        viscosity=viscosity if viscosity is not None else ArtificialViscosity(0.5, 1.0),
        density=DensityUpdate.SUMMATION,
        symmetry_planes=(SymmetryPlane((-0.5,), (1.0,)), SymmetryPlane((0.5,), (-1.0,))),
    )
    summary = Simulation([part], comm=MPI.COMM_WORLD, progress=False).run(0.2)
    xs = part.x[:, 0]
    exact = sod_shock_tube(xs, summary.time)
    return _same_on_all_ranks(l1_error(xs, part.ps.rho[: part.n_owned], exact["rho"]))


def test_sod_density_error_and_convergence():
    """Sod's tube: L1(rho) <= 6e-3 with 450 particles, and at least 15 % lower with 900.

    6e-3 bounds the measured 3.7e-3 (averaged formulation, CSLH 2, viscosity (0.5, 1)) with room
    for round-off and small changes in the time stepping. A wrong EOS, energy equation or
    viscosity moves the star state or the shock by more than that. Requiring -15 % catches a
    discretisation whose error has stopped converging (averaged particles get no grad-h
    term, and at CSLH 2 the mass calibration changes nothing).
    """
    e450 = _sod_l1(450)
    e900 = _sod_l1(900)
    assert e450 <= 6.0e-3, f"L1(rho) = {e450:.3e} with 450 particles"
    assert e900 < 0.85 * e450, f"L1(rho): {e450:.3e} (450) -> {e900:.3e} (900)"


def test_sod_gather_cslh_1_2_converges_with_the_defaults():
    """Sod with gather (FORM 0), CSLH 1.2 and the default viscosity (1, 2): L1(rho) falls at an
    observed order >= 0.8 from 900 to 1800 particles and is below 2e-3 at 1800 (issue 15).

    Measured 2.49e-3 and 1.38e-3 (order 0.85; 4.50e-3 at 450). Before the grad-h terms and the
    mass calibration it stalled at 4.17e-3, 3.94e-3 (order 0.08): the cubic spline's lattice
    moments at CSLH 1.2 (sum V W = 1.0018, first moment 1.022, Omega = 1.0205) gave a density
    0.18 % high and a pressure gradient 2 % steep at every resolution.
    """
    e900 = _sod_l1(900, 1.2, Formulation.GATHER, ArtificialViscosity())
    e1800 = _sod_l1(1800, 1.2, Formulation.GATHER, ArtificialViscosity())
    order = float(np.log2(e900 / e1800))
    assert e1800 < 2.0e-3, f"L1(rho) = {e1800:.3e} with 1800 particles"
    assert order >= 0.8, f"L1(rho): {e900:.3e} (900) -> {e1800:.3e} (1800), order {order:.2f}"


# --- (b) a resting water column ------------------------------------------------------------------
def test_resting_column_hydrostatic_pressure():
    """A 10 x 20 water column at rest: bottom pressure within 3 % of rho g (H - y).

    Walls are symmetry planes (floor and both sides); Tait water, c0 = 10 sqrt(g H0), starts
    from the hydrostatic density and settles for four acoustic periods 4 H0 / c0 with
    artificial viscosity alpha = 1. A missing or doubled gravity or pressure gradient sets the
    column moving, and its bottom pressure swings about the wrong equilibrium.

    The mirror floor excites an odd-even pattern in the lowest rows (measured: the bottom row
    4 % above hydrostatic, the second 1.5 % below). The test therefore averages over the two
    bottom rows, one wavelength of the pattern (measured: +1.3 %). The 3 % bound is the
    tolerance in the brief. The first lattice moment of the 2D cubic spline at CSLH 1.2
    (0.991) already accounts for 1 % in the bulk. H is the free surface, the top row plus
    half a spacing.
    """
    ny, nx = 20, 10
    h0 = 1.0
    dx = h0 / ny
    width = nx * dx
    c0 = 10.0 * math.sqrt(G * h0)
    water = box((0.0, 0.0), (width, h0), dx=dx, density=RHO_WATER)
    b = RHO_WATER * c0**2 / 7.0
    water.rho[:] = RHO_WATER * (1.0 + RHO_WATER * G * (h0 - water.x[:, 1]) / b) ** (1.0 / 7.0)
    planes = (
        SymmetryPlane((0.0, 0.0), (0.0, 1.0)),
        SymmetryPlane((0.0, 0.0), (1.0, 0.0)),
        SymmetryPlane((width, 0.0), (-1.0, 0.0)),
    )
    part = SPHPart(
        water,
        Material(Null(RHO_WATER, mu=0.0, pc=-np.inf), Tait(RHO_WATER, c0=c0)),
        formulation=Formulation.AVERAGED,
        viscosity=ArtificialViscosity(1.0, 0.0),
        density=DensityUpdate.CONTINUITY,
        symmetry_planes=planes,
    )
    sim = Simulation([part], comm=MPI.COMM_WORLD, gravity=(0.0, -G), progress=False)
    sim.run(4 * 4.0 * h0 / c0)
    y = part.x[:, 1]
    p = part.ps.p[: part.n_owned]
    row = np.rint((y - 0.5 * dx) / dx).astype(int)
    assert np.array_equal(np.bincount(row, minlength=ny), np.full(ny, nx)), "rows mixed"
    surface = float(y[row == ny - 1].mean()) + 0.5 * dx
    bottom = row <= 1
    ratio = _same_on_all_ranks(
        float(p[bottom].sum() / (RHO_WATER * G * (surface - y[bottom])).sum())
    )
    speed = float(np.abs(part.v).max())
    assert speed < 1e-2 * math.sqrt(G * h0), f"column not at rest: |v|max = {speed:.3g} m/s"
    assert abs(surface - h0) < 0.01 * dx, f"free surface moved to {surface:.5f} m"
    assert abs(ratio - 1.0) <= 0.03, f"bottom pressure / rho g (H - y) = {ratio:.4f}"


# --- (c) dam break -----------------------------------------------------------------------------
def test_dam_break_surge_front_martin_moyce():
    """Collapse of a column a x 2a (a = 0.25 m, dx = a/10): surge front against Martin & Moyce.

    The SPH front (right-most particle plus half a spacing) is compared with the Martin & Moyce
    (1952) points around T = 1.5 ... 2.5 (T = 1.22, 2.00, 2.55). Free-slip inviscid models
    run ahead of the experiment by a lag dT that is nearly constant in time. The experiment's
    release was not instantaneous, and its floor had friction. Measured: dT = 0.25 (dx = a/10)
    ... 0.30 (a/40), and the slopes over T = 1.5-2.5 agree within 2 %. Tolerances:

    * Z_SPH - Z_MM in [0, 0.45]. The upper bound is a lag of 0.3 times the front speed
      dZ/dT = 1.3, plus the data's +-0.05 in Z. The lower bound holds because the model has
      no delayed release.
    * the lag, the time by which SPH reaches each measured Z earlier, has a spread of at most
      0.08 over the three points. That is +-0.05 in Z at a speed of 1.3, at two points; the
      spread measured 0.01. A wrong gravity scales the SPH time axis: with 2 g the spread
      measured 0.40 and Z_SPH - Z_MM 0.8-1.9.
    """
    a = 0.25
    dx = a / 10
    c0 = 10.0 * math.sqrt(2.0 * G * a)
    column = box((0.0, 0.0), (a, 2.0 * a), dx=dx, density=RHO_WATER)
    b = RHO_WATER * c0**2 / 7.0
    column.rho[:] = RHO_WATER * (1.0 + RHO_WATER * G * (2 * a - column.x[:, 1]) / b) ** (1 / 7)
    planes = (
        SymmetryPlane((0.0, 0.0), (0.0, 1.0)),
        SymmetryPlane((0.0, 0.0), (1.0, 0.0)),
        SymmetryPlane((5.0 * a, 0.0), (-1.0, 0.0)),
    )
    part = SPHPart(
        column,
        Material(Null(RHO_WATER, mu=0.0, pc=-np.inf), Tait(RHO_WATER, c0=c0)),
        formulation=Formulation.AVERAGED,
        viscosity=ArtificialViscosity(0.1, 0.0),
        density=DensityUpdate.CONTINUITY,
        symmetry_planes=planes,
    )
    walls = [RigidWall(pl.point, pl.normal) for pl in planes]
    sim = Simulation([part], comm=MPI.COMM_WORLD, walls=walls, gravity=(0.0, -G), progress=False)
    tscale = math.sqrt(2.0 * G / a)
    times = [0.0]
    fronts = [float(part.x[:, 0].max()) + 0.5 * dx]

    def front(s: Simulation) -> None:
        times.append(s.t)
        fronts.append(float(part.x[:, 0].max()) + 0.5 * dx)

    sim.add_callback(front)
    sim.run(2.6 / tscale)
    t_dim = np.asarray(times) * tscale
    z = np.asarray(fronts) / a
    assert abs(z[0] - 1.0) < 1e-12
    assert np.all(np.diff(z) >= -1e-9), "the surge front went backwards"
    mm = MARTIN_MOYCE_1952[(MARTIN_MOYCE_1952[:, 0] > 1.2) & (MARTIN_MOYCE_1952[:, 0] < 2.6)]
    assert mm.shape[0] == 3
    dev = np.interp(mm[:, 0], t_dim, z) - mm[:, 1]
    lag = mm[:, 0] - np.interp(mm[:, 1], z, t_dim)
    _same_on_all_ranks(float(dev.sum()))
    assert np.all(dev >= 0.0) and np.all(dev <= 0.45), f"Z_SPH - Z_MM = {dev}"
    assert np.ptp(lag) <= 0.08, f"lag behind SPH at T = {mm[:, 0]}: {lag}"
    assert 0.0 < lag.mean() <= 0.35, f"mean lag {lag.mean():.3f}"


if __name__ == "__main__":  # pragma: no cover
    pytest.main([__file__, "-v"])
