# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: light
# ---

# # Sod's shock tube with SPH (1D)
#
# Sod's Riemann problem (Toro's Test 1): an ideal gas with $\gamma = 1.4$ at rest, the left
# state $(\rho, u, p) = (1, 0, 1)$ on $-0.5 < x < 0$ and the right state $(0.125, 0, 0.1)$ on
# $0 < x < 0.5$. At $t = 0.2$ a rarefaction runs to the left, and a contact discontinuity and a
# shock run to the right. The exact solution (``fenics_sph.analytic.sod_shock_tube``, Toro 2009
# ch. 4) gives the reference; the figure of merit is the L1 error of the density over the tube.
# Units are dimensionless.
#
# ## The model
#
# * Equal-mass particles (Lacome's "Mesh 1" rule: one neighbourhood, one mass): the right
#   side's spacing is 8 times the left's, so ``--n`` particles split 8 : 1 (400 + 50 for the
#   default 450).
# * *MAT_NULL (no strength, no tension limit) with an ideal-gas EOS; specific internal energy
#   $e = p / ((\gamma - 1) \rho)$ (2.5 left, 2.0 right).
# * Summation density $\rho_i = \sum_j m_j W_{ij}$ with $h \propto 1/\rho$: it resolves the
#   8 : 1 density jump, where the continuity equation lets the first right-hand particle reach
#   a negative density (measured).
# * Gather formulation (FORM 0), CSLH 1.2, Monaghan's viscosity (1, 2): the library's and
#   LS-DYNA's defaults.
# * The summation density's own equations (library defaults with ``DensityUpdate.SUMMATION``):
#   each part's masses are scaled once so that the summation density of the initial lattice
#   is the given one, and the pressure gradient and the energy equation of the gather
#   particles carry the grad-h factor $1/\Omega_i$, $\Omega_i = 1 - \frac{\partial h_i}
#   {\partial \rho_i} \sum_j m_j \frac{\partial W_{ij}}{\partial h_i}$ (Springel and Hernquist
#   2002; Price 2012).
# * Symmetry planes at $x = \pm 0.5$ (mirror ghosts: closed, free-slip ends; the waves do not
#   reach them by $t = 0.2$).
#
# ## Why: the cubic spline's lattice moments at CSLH 1.2
#
# On a uniform 1D lattice $\sum_j V_j W_{ij} = 1.0018$ and $\sum_j V_j (x_j - x_i) \partial_x
# W_{ij} = 1.022$ instead of 1. Since $h/\Delta x$ stays fixed as the gas expands ($h \propto
# 1/\rho$), neither shrinks with resolution: without the two corrections the density was
# 0.18 % high everywhere (a constant 3.5e-4 of L1 from the undisturbed left state alone), the
# pressure gradient 2 % steep, so the fan ran 1 % fast and the plateaus on the two sides of
# the contact sat at different pressures (0.3074 and 0.3020; exact 0.3031): the "contact
# blip". The second moment is the grad-h factor: on the lattice $\Omega = 1.0205 = 1.022 /
# 1.0018$, so with it the gradient is consistent with the summation density. With both,
# the plateaus are at 0.3026 and 0.3032 and no spike is left at the contact.
#
# ## Measured L1(rho) x 1e3 (gather, CSLH 1.2, viscosity (1, 2); ``--n``)
#
# | | 450 | 900 | 1800 | order 900-1800 |
# |---|---|---|---|---|
# | before (no grad-h, no mass calibration) | 5.06 | 4.17 | 3.94 | 0.08 |
# | grad-h and calibrated masses (default) | 3.93 | 2.07 | 1.08 | 0.94 |
# | ... with conductivity alpha_u 1 (``--conductivity 1``) | 4.50 | 2.49 | 1.38 | 0.85 |
# | before, with conductivity alpha_u 1 | 5.40 | 4.38 | 4.05 | 0.11 |
# | before, renormalized gather (FORM 1), alpha_u 1 | 5.69 | 4.06 | 2.86 | 0.51 |
#
# Price's (2008) artificial conductivity (``ArtificialConductivity``, off by default as in
# LS-DYNA, which has none) diffuses $e$ where $p$ jumps; here it only widens the contact.
# The former defaults of this demo (averaged, CSLH 2, viscosity (0.5, 1), chosen by a search
# on this case; averaged particles get no grad-h term) gave 3.7, 2.7, 2.3.
#
# Run with ``python demos/demo_sod.py`` (a few seconds), ``--n 1800`` for a finer tube,
# ``mpiexec -n 2 python demos/demo_sod.py`` in parallel (the 1D part is not distributed: each
# rank holds it and rank 0 writes).

# +
import argparse
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np

from fenics_sph.analytic import l1_error, sod_shock_tube
from fenics_sph.io.summary import write_figures
from fenics_sph.materials.eos import IdealGas
from fenics_sph.materials.strength import Material, Null
from fenics_sph.simulation import Output, Simulation
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.kernels import CUBIC_SPLINE
from fenics_sph.sph.options import ArtificialConductivity, ArtificialViscosity, DensityUpdate
from fenics_sph.sph.part import SPHPart
from fenics_sph.sph.particles import ParticleSet
from fenics_sph.sph.symmetry import SymmetryPlane

GAMMA = 1.4
LEFT = (1.0, 0.0, 1.0)
RIGHT = (0.125, 0.0, 0.1)
T_END = 0.2

parser = argparse.ArgumentParser(description="Sod's shock tube with SPH")
parser.add_argument("--n", type=int, default=450, help="number of particles (8 : 1 left : right)")
parser.add_argument("--cslh", type=float, default=1.2, help="h over the particle spacing")
parser.add_argument(
    "--formulation",
    choices=[f.name.lower() for f in Formulation],
    default="gather",
    help="SPH formulation (LS-DYNA FORM 0-3)",
)
parser.add_argument("--alpha", type=float, default=1.0, help="linear Monaghan viscosity")
parser.add_argument("--beta", type=float, default=2.0, help="quadratic Monaghan viscosity")
parser.add_argument(
    "--conductivity", type=float, default=0.0, help="artificial conductivity alpha_u (Price 2008)"
)
parser.add_argument(
    "--calibrate",
    action=argparse.BooleanOptionalAction,
    default=False,
    help="divide the masses by the lattice sum here (no change: the part calibrates itself)",
)
parser.add_argument("--t-end", type=float, default=T_END, help="end time")
parser.add_argument("--out", default="demo_out/sod", help="output directory")
parser.add_argument("--json", default=None, help="write the figures as JSON")
args, _ = parser.parse_known_args()
if args.n < 18:
    parser.error(f"--n must be >= 18 (two right-hand particles at least), got {args.n}")

comm = MPI.COMM_WORLD
rank0 = comm.rank == 0
out = Path(args.out)
# -

# ## Particles
#
# Cell-centred lattices on both sides, equal masses $m = \rho_L \Delta x_L = \rho_R
# \Delta x_R$, $h = \mathrm{CSLH}\, m / \rho$. The lattice sum $S = \sum_k \Delta x\,
# W(k \Delta x, \mathrm{CSLH}\, \Delta x)$ depends on CSLH only; the part divides its masses by
# the median of (summation density / given density), which is $S$ here, so ``--calibrate``
# (dividing by $S$ beforehand) changes nothing.

# +
n_left = round(args.n * 8 / 9)
n_right = args.n - n_left
dx_left = 0.5 / n_left
dx_right = 0.5 / n_right
x = np.concatenate([
    -0.5 + (np.arange(n_left) + 0.5) * dx_left,
    (np.arange(n_right) + 0.5) * dx_right,
])  # fmt: skip
left = x < 0.0
rho = np.where(left, LEFT[0], RIGHT[0])
p = np.where(left, LEFT[2], RIGHT[2])
mass = LEFT[0] * dx_left
k = np.arange(-4, 5)
lattice_sum = float(np.sum(CUBIC_SPLINE.w(np.abs(k) * 1.0, args.cslh, 1)))
scale = lattice_sum if args.calibrate else 1.0
gas = ParticleSet(
    1, x.reshape(-1, 1), None, mass / scale, rho, args.cslh * mass / rho,
    e=p / ((GAMMA - 1.0) * rho),
)  # fmt: skip
formulation = Formulation[args.formulation.upper()]
part = SPHPart(
    gas,
    Material(Null(1.0, mu=0.0, pc=-np.inf), IdealGas(1.0, gamma=GAMMA)),
    formulation=formulation,
    viscosity=ArtificialViscosity(args.alpha, args.beta),
    conductivity=ArtificialConductivity(args.conductivity),
    density=DensityUpdate.SUMMATION,
    symmetry_planes=(SymmetryPlane((-0.5,), (1.0,)), SymmetryPlane((0.5,), (-1.0,))),
    name="gas",
)
if rank0:
    print(
        f"Sod: {part.n_owned} particles ({n_left} + {n_right}), CSLH {args.cslh:g}, "
        f"formulation {formulation.name}, viscosity ({args.alpha:g}, {args.beta:g}), "
        f"conductivity {args.conductivity:g}, "
        f"lattice sum {lattice_sum:.6f} ({'calibrated' if args.calibrate else 'not calibrated'})"
    )
# -

# ## Run

# +
sim = Simulation([part], comm=comm, output=Output(out, dt_out=args.t_end / 10), progress=False)
tic = time.perf_counter()
summary = sim.run(args.t_end)
wall_time = time.perf_counter() - tic
# -

# ## Error against the exact solution
#
# ``l1_error`` weights each particle by the length of tube it represents (half the distance to
# each neighbour), so the coarse right-hand side counts by its extent, not its particle count.

# +
n = part.n_owned
xs = part.x[:, 0].copy()
order = np.argsort(xs)
xs = xs[order]
sph = {
    "rho": part.ps.rho[:n][order],
    "u": part.v[:, 0][order],
    "p": part.ps.p[:n][order],
    "e": part.ps.e[:n][order],
}
exact = sod_shock_tube(xs, summary.time, gamma=GAMMA, left=LEFT, right=RIGHT)
errors = {key: l1_error(xs, sph[key], exact[key]) for key in sph}
en = summary.energies
figures = {
    "l1_density": (errors["rho"], "1"),
    "l1_velocity": (errors["u"], "1"),
    "l1_pressure": (errors["p"], "1"),
    "l1_internal_energy": (errors["e"], "1"),
    "particles": (n, "1"),
    "steps": (summary.steps, "1"),
    "energy_ratio": (en["energy_ratio"], "1"),
    "wall_seconds": (wall_time, "s"),
}
if rank0:
    print(f"t = {summary.time:.4g} in {summary.steps} steps ({wall_time:.1f} s)")
    print(
        f"L1 errors: rho {errors['rho']:.3e}, u {errors['u']:.3e}, p {errors['p']:.3e}, "
        f"e {errors['e']:.3e}"
    )
    print(f"energy ratio {en['energy_ratio']:.5f}")
# -

# ## Plot and CSV

# +
if rank0:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fenics_sph.io.history import write_csv

    out.mkdir(parents=True, exist_ok=True)
    cols = {"x": xs, **sph, **{f"{key}_exact": exact[key] for key in sph}}
    write_csv(out / "profile.csv", cols, comm=MPI.COMM_SELF)
    xf = np.linspace(-0.5, 0.5, 2001)
    fine = sod_shock_tube(xf, summary.time, gamma=GAMMA, left=LEFT, right=RIGHT)
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    labels = {"rho": "density", "u": "velocity", "p": "pressure", "e": "internal energy"}
    for ax, key in zip(axes.ravel(), sph, strict=True):
        ax.plot(xf, fine[key], "k-", lw=1, label="exact")
        ax.plot(xs, sph[key], "o", ms=2, color="C0", label="SPH")
        ax.set_ylabel(labels[key])
        ax.set_title(f"{labels[key]}: L1 error {errors[key]:.2e}", fontsize=9)
    for ax in axes[1]:
        ax.set_xlabel("x")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Sod shock tube, t = {summary.time:.3g}, {n} particles, CSLH {args.cslh:g}")
    fig.tight_layout()
    fig.savefig(out / "sod.png", dpi=120)
    plt.close(fig)
    print(
        f"ParaView: {out / 'particles_gas.pvd'}; plot: {out / 'sod.png'}; "
        f"CSV: {out / 'profile.csv'}, {out / 'particles_final_gas.csv'}"
    )
    if args.json:
        write_figures(args.json, figures, n=n, cslh=args.cslh, formulation=formulation.name,
                      alpha=args.alpha, beta=args.beta, calibrate=args.calibrate,
                      conductivity=args.conductivity,
                      ranks=comm.size)  # fmt: skip
# -
