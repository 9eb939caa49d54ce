# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: light
# ---

# # A water column opening an elastic rubber gate (SPH water on FE bricks)
#
# The fluid-structure experiment of Antoci, Gallati and Sibilla (2007, *Computers & Structures*
# 85, 879-890, "Numerical simulation of fluid-structure interaction by SPH"): a column of water
# 0.1 m wide and 0.14 m high stands in a tank behind a rubber gate. The gate, 0.079 m long and
# 0.005 m thick, is clamped at its top and free at its bottom, where a small gap separates it
# from the floor; above the clamp a rigid wall holds the rest of the water. At t = 0 the water
# pushes the gate open and flows out under it; the experiment filmed the horizontal and vertical
# displacement of the gate's free end. SI units.
#
# ## Where the data come from
#
# * Geometry: water 0.1 x 0.14 m, gate 0.079 m long and 0.005 m thick, density 1100 kg/m$^3$:
#   Antoci et al. (2007). The same data are coded in SPHinXsys'
#   ``tests/2d_examples/test_2d_elastic_gate/elastic_gate.cpp`` (tank 0.5 m long, gate clamped
#   above 79 mm, no gap, $\rho_s$ = 1100 kg/m$^3$, $E$ = 7.8 MPa, $\nu$ = 0.47) and documented
#   in CoCoNuT's ``examples/breaking_dam`` (``A`` = 0.1 m, ``H`` = 0.14 m, ``L`` = 0.079 m,
#   ``S`` = 0.005 m, a clearance ``G`` = 0.0025 m under the gate, $E$ = 10 MPa, $\nu$ = 0.49).
#   The demo takes the 2.5 mm gap (``--gap``) and a tank 0.5 m long (``--tank``).
# * Rubber: $E$ = 12 MPa, $\nu$ = 0.4 is the set usually quoted for Antoci et al.'s plate
#   (``--e``, ``--nu``). What bends the gate is the plane-strain modulus $E / (1 - \nu^2)$:
#   14.3 MPa for this set, 13.1 MPa for CoCoNuT's; $\nu$ = 0.49 would also cut the time step
#   by 2.6 (the rubber's wave speed grows with its bulk modulus).
# * The experimental points ``ANTOCI_2007_EXPERIMENT`` below are an **approximate reading** of
#   the measured curves as they are reproduced in the later literature (peak horizontal
#   displacement about 0.04 m near t = 0.15-0.2 s, vertical about 0.012 m), good to a few
#   millimetres and about 0.01 s. The sources reachable from this project's tools held the
#   set-up but not the numeric table (a Chrono FSI validation script reads it from
#   ``ref_data/Ex10X.txt``, ``Ex10Y.txt``, which were not available); replace them by a
#   digitisation of the paper's Fig. before quoting agreement better than that.
#
# ## The model (a thin 3D slab of the 2D experiment)
#
# * Water: a 3D SPH slab ``--layers`` particles thick (default 2) between two
#   :class:`~fenics_sph.sph.symmetry.SymmetryPlane` s at z = 0 and z = W (the slab is then a
#   plane flow), *MAT_NULL with the Tait EOS ($\gamma$ = 7); symmetry planes also at the floor,
#   the left wall and the far end of the 0.5 m tank (free-slip walls, as in
#   ``demo_dam_break.py``), with frictionless stonewalls on the same planes as a safety net.
#   The initial density is hydrostatic; Monaghan viscosity $\alpha$ = 0.1.
# * Numerical sound speed $c_0 = 10\sqrt{2 g H}$ = 16.6 m/s (10 x the free-fall speed from the
#   column top), so the density varies by about 1 %.
# * Gate: one-point hexahedra (:class:`~fenics_sph.fem.SolidPart`, MAT_ELASTIC, stiffness
#   hourglass control), ``--gate-layers`` across the thickness (default 2) and
#   ``--gate-cells`` along the free length (default 16), one element across the slab with its
#   z velocity held at zero (plane strain). The mesh continues above the clamp to y = 0.15 m
#   with all those nodes fixed: this fixed part is the rigid wall that holds the upper water.
#   Measured for the gate alone (a cantilever under a uniform load, against Euler-Bernoulli
#   plane strain with $D = E t^3 / 12 (1 - \nu^2)$): 2 x 16 bricks give 0.88 of the static
#   tip deflection and 0.96 of the first period, 4 x 32 bricks 0.99 and 1.00.
# * Coupling: :class:`~fenics_sph.coupling.NodesToSurfaceContact` between the particles and
#   all exterior faces of the gate (contact thickness half the particle spacing, penalty
#   SLSFAC = ``--slsfac``); gravity 9.81 m/s$^2$ on both.
# * Time step: the smaller of the rubber's ($L / c$ with $c \approx$ 150 m/s) and the water's
#   ($h / c_0$); with these defaults the rubber's, about 1.4e-5 s.
#
# ## A quasi-static estimate
#
# The hydrostatic load $\rho g (H - y)$ on the cantilever of length $L$ (clamp at depth
# $d_c = H - L - \mathrm{gap}$) bends its tip by
# $\delta_{qs} = \rho g (d_c L^4 / 8 + 11 L^5 / 120) / D$ = 0.037 m (linear, no outflow), the
# size of the measured opening. A suddenly applied load overshoots its static deflection at
# most twice; the outflow under the opening gate unloads it, and the water's added mass makes
# it open far more slowly than its dry first period (68 ms) suggests.
#
# ## Stability: the whole experiment at the default resolution
#
# The coarse run used to blow up between t = 0.07 and 0.21 s (0.107 s with the defaults): in
# one step the contact energy jumped from 1e-6 J to 0.123 J, ``k t^2 / 2`` of one particle (a
# particle given the whole contact thickness t as its penetration; real ones are 1-40 um deep), the
# gate's corner nodes (1.7e-5 kg) were kicked to 58 m/s, and the tip element inverted. Below
# the tip's upstream corner, where the jet runs, the corner edge is the nearest point of both
# the upstream and the bottom face. The tie went to the lower-numbered face, the upstream one;
# in a thin wedge along its plane (the bent element is slightly warped, its z = 0 and z = W
# nodes 3.5 um apart; at an acute edge the wedge is wide) a particle outside the gate is a few
# micrometres behind that plane, and the negative plane distance counted as a penetration of
# at least t. The time step was not the cause: the gate's mesh (with its clamp) has
# ``2 / omega_max`` = 1.63e-5 s, the element estimate gives 1.64e-5 s (TSSFAC 0.9: 1.47e-5 s),
# penalty springs of twice the demo's stiffness on every upstream node lower it by 5 %, and
# TSSFAC = 0.5 had the same jump. :class:`~fenics_sph.coupling.NodesToSurfaceContact` now gives
# such a tie to the face the particle is farthest in front of and measures the gap to the edge
# (``tests/test_contact.py::test_outside_an_acute_edge``).
#
# Measured with ``--t-end 0.4`` at the default resolution (29748 steps, 5 CPU-minutes on the
# development host): the energy ratio stays in [1.0004, 1.0034] from t = 0.02 s on (energy
# balance error 0.18 % of the gravity work), the deepest penetration is 1.6 % of the contact
# thickness, no particle passes the gate. The tip opens to 0.0374 m at t = 0.113 s (vertical
# 0.011 m; the experiment: about 0.04 m and 0.012 m at 0.15-0.2 s; the quasi-static estimate
# 0.037 m), closes to 0.023 m at 0.24 s and is at 0.026 m at 0.4 s (the experiment: 0.024 m).
# It opens earlier than the measured gate, and the column drains slowly (0.105 m high at 0.4 s)
# through an opening one or two particles high; whether a finer set
# (``--dx 2.5e-3 --gate-layers 4 --gate-cells 32``) moves the peak to the measured time was not
# run.
#
# Run ``python demos/demo_water_gate.py`` (coarse: dx = 5 mm, about a minute, to t = 0.1 s: the
# first opening), ``--t-end 0.4`` for the whole experiment (four times as long),
# ``mpiexec -n 2 python demos/demo_water_gate.py`` in parallel (the gate is distributed, the
# water replicated).

# +
import argparse
import math
import time
from pathlib import Path

from mpi4py import MPI

import dolfinx
import numpy as np

from fenics_sph.coupling import NodesToSurfaceContact
from fenics_sph.coupling.walls import RigidWall
from fenics_sph.fem import SolidPart
from fenics_sph.fem.bcs import FixedNodes
from fenics_sph.fem.solid import ElementFormulation
from fenics_sph.io.summary import write_figures
from fenics_sph.materials.eos import Tait
from fenics_sph.materials.strength import Elastic, Material, Null
from fenics_sph.simulation import Output, Simulation
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.generators import box
from fenics_sph.sph.options import ArtificialViscosity, DensityUpdate
from fenics_sph.sph.part import SPHPart
from fenics_sph.sph.symmetry import SymmetryPlane

G = 9.81
RHO_W = 1000.0
GAMMA = 7.0
#: Approximate reading of Antoci et al. (2007)'s measured free-end displacements (see above):
#: columns t [s], horizontal dx [m], vertical dy [m]. Uncertain by a few mm and about 0.01 s.
ANTOCI_2007_EXPERIMENT = np.array([
    [0.00, 0.000, 0.000],
    [0.04, 0.005, 0.001],
    [0.08, 0.022, 0.004],
    [0.12, 0.035, 0.009],
    [0.16, 0.040, 0.012],
    [0.20, 0.040, 0.0125],
    [0.24, 0.036, 0.011],
    [0.28, 0.032, 0.009],
    [0.32, 0.028, 0.008],
    [0.36, 0.026, 0.0075],
    [0.40, 0.024, 0.007],
])  # fmt: skip

parser = argparse.ArgumentParser(description="Water column against an elastic gate (SPH + FE)")
parser.add_argument("--width", type=float, default=0.1, help="water column width [m]")
parser.add_argument("--height", type=float, default=0.14, help="water column height H [m]")
parser.add_argument("--gate-length", type=float, default=0.079, help="free gate length L [m]")
parser.add_argument("--gate-thickness", type=float, default=0.005, help="gate thickness [m]")
parser.add_argument("--gap", type=float, default=0.0025, help="gap under the gate [m]")
parser.add_argument("--tank", type=float, default=0.5, help="tank length [m]")
parser.add_argument("--e", type=float, default=12.0e6, help="rubber Young's modulus [Pa]")
parser.add_argument("--nu", type=float, default=0.4, help="rubber Poisson's ratio")
parser.add_argument("--rho-gate", type=float, default=1100.0, help="rubber density [kg/m^3]")
parser.add_argument("--dx", type=float, default=5e-3, help="water particle spacing [m]")
parser.add_argument("--layers", type=int, default=2, help="particle layers across the slab")
parser.add_argument("--gate-layers", type=int, default=2, help="bricks across the thickness")
parser.add_argument("--gate-cells", type=int, default=16, help="bricks along the free length")
parser.add_argument("--c0-factor", type=float, default=10.0, help="c0 / sqrt(2 g H)")
parser.add_argument("--alpha", type=float, default=0.1, help="linear Monaghan viscosity")
parser.add_argument("--slsfac", type=float, default=0.1, help="contact penalty scale SLSFAC")
parser.add_argument("--vdc", type=float, default=0.0, help="contact damping, fraction of critical")
parser.add_argument("--soft", type=int, default=0, choices=(0, 1),
                    help="contact stiffness: 0 element (SLSFAC), 1 mass/dt^2 (SOFSCL)")  # fmt: skip
parser.add_argument("--tssfac", type=float, default=0.9, help="time-step scale factor TSSFAC")
parser.add_argument("--t-end", type=float, default=0.1, help="end time [s] (experiment: 0.4)")
parser.add_argument("--out", default="demo_out/water_gate", help="output directory")
parser.add_argument("--json", default=None, help="write the figures as JSON")
args, _ = parser.parse_known_args()
if not (0.0 < args.gap < args.height - args.gate_length):
    parser.error(f"need 0 < gap < H - L, got gap = {args.gap}")
if args.layers < 1 or args.gate_layers < 1 or args.gate_cells < 1:
    parser.error("--layers, --gate-layers and --gate-cells must be >= 1")
if not 0.0 < args.dx < args.gate_length / 2:
    parser.error(f"need 0 < dx < L / 2, got dx = {args.dx}")

comm = MPI.COMM_WORLD
rank0 = comm.rank == 0
out = Path(args.out)
H, a, L, thick, gap = args.height, args.width, args.gate_length, args.gate_thickness, args.gap
dx = args.dx
W = args.layers * dx  # slab width (out of plane)
y_clamp = gap + L
# -

# ## The quasi-static estimate

# +
D = args.e * thick**3 / (12.0 * (1.0 - args.nu**2))  # plane-strain plate stiffness per width
d_clamp = H - y_clamp
delta_qs = RHO_W * G * (d_clamp * L**4 / 8.0 + 11.0 * L**5 / 120.0) / D
omega1_dry = 1.875**2 * math.sqrt(D / (args.rho_gate * thick * L**4))
if rank0:
    print(f"quasi-static tip deflection under the initial hydrostatic load {delta_qs:.4f} m; "
          f"first dry period {2 * math.pi / omega1_dry * 1e3:.1f} ms")  # fmt: skip
# -

# ## Water

# +
c0 = args.c0_factor * math.sqrt(2.0 * G * H)
b_tait = RHO_W * c0**2 / GAMMA
column = box((0.0, 0.0, 0.0), (a, H, W), dx=dx, density=RHO_W)
column.rho[:] = RHO_W * (1.0 + RHO_W * G * (H - column.x[:, 1]) / b_tait) ** (1.0 / GAMMA)
planes = (
    SymmetryPlane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),  # floor
    SymmetryPlane((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),  # upstream end wall
    SymmetryPlane((args.tank, 0.0, 0.0), (-1.0, 0.0, 0.0)),  # downstream end wall
    SymmetryPlane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),  # slab faces: plane flow
    SymmetryPlane((0.0, 0.0, W), (0.0, 0.0, -1.0)),
)
walls = [RigidWall(pl.point, pl.normal) for pl in planes]
water = SPHPart(
    column,
    Material(Null(RHO_W, mu=0.0, pc=-np.inf), Tait(RHO_W, c0=c0, gamma=GAMMA)),
    formulation=Formulation.AVERAGED,
    viscosity=ArtificialViscosity(args.alpha, 0.0),
    density=DensityUpdate.CONTINUITY,
    symmetry_planes=planes,
    name="water",
    comm=MPI.COMM_SELF,
)
# -

# ## Gate: bricks clamped above y = gap + L, plane strain

# +
ey = L / args.gate_cells
top = max(H + 0.01, y_clamp + ey)
ny = math.ceil((top - gap) / ey - 1e-9)
msh = dolfinx.mesh.create_box(
    comm, [[a, gap, 0.0], [a + thick, gap + ny * ey, W]], [args.gate_layers, ny, 1],
    dolfinx.mesh.CellType.hexahedron,
)  # fmt: skip
gate = SolidPart(msh, Elastic(args.rho_gate, e=args.e, pr=args.nu),
                 element=ElementFormulation.ONE_POINT, name="gate")  # fmt: skip
gate.add_bc(FixedNodes(gate.locate_nodes(lambda x: x[1] >= y_clamp - 1e-9 * L)))
gate.add_bc(FixedNodes(np.arange(gate.x0.shape[0], dtype=np.int32), components=(2,)))
tip_nodes = gate.locate_nodes(lambda x: np.isclose(x[1], gap))
tip_nodes = tip_nodes[tip_nodes < gate.n_owned]
n_tip = comm.allreduce(int(tip_nodes.size))
contact = NodesToSurfaceContact(water, gate, penalty_scale=args.slsfac, soft=args.soft,
                                vdc=args.vdc, name="water-gate")  # fmt: skip
n_hex = comm.allreduce(gate.n_cells)
if rank0:
    print(f"water: {water.n_owned} particles (dx = {dx * 1e3:.3g} mm, {args.layers} layers), "
          f"c0 = {c0:.3g} m/s; gate: {n_hex} hexahedra ({args.gate_layers} x {args.gate_cells} "
          f"on the free length), E = {args.e:.3g} Pa, nu = {args.nu:g}; "
          f"{comm.size} rank(s)")  # fmt: skip
# -

# ## Probes: the gate tip, and a check that no particle crosses the gate
#
# The gate's mid-surface ``x_mid(y)`` comes from the replicated contact surface (the upstream
# and downstream face nodes at z = 0, the clamped part included). Every particle between the
# gate's tip and its top is on one side of it; a particle can change sides only by passing
# under the tip, so a change of side while beside the gate is a particle through the gate.

# +
xs0 = contact.surface_x.copy()
on_z0 = np.isclose(xs0[:, 2], 0.0)
up = np.flatnonzero(on_z0 & np.isclose(xs0[:, 0], a))
down = np.flatnonzero(on_z0 & np.isclose(xs0[:, 0], a + thick))
up = up[np.argsort(xs0[up, 1])]
down = down[np.argsort(xs0[down, 1])]
if up.size != down.size or up.size != ny + 1:
    raise RuntimeError("water-gate demo: the gate's face nodes were not found on the surface")
side = np.zeros(water.n_owned, dtype=np.int8)  # -1 upstream, +1 downstream, 0 below the tip
crossings = 0
hist: dict[str, list[float]] = {"t": [], "dx_tip": [], "dy_tip": [], "penetration": [],
                                "contact_force_x": []}  # fmt: skip


def gate_sides() -> np.ndarray:
    """Side of every particle w.r.t. the gate's mid-surface (0 below its tip or above its top)."""
    xs = contact.surface_x
    mid = 0.5 * (xs[up] + xs[down])
    y = water.x[:, 1]
    s = np.sign(water.x[:, 0] - np.interp(y, mid[:, 1], mid[:, 0])).astype(np.int8)
    s[(y <= mid[0, 1]) | (y >= top)] = 0
    return s


def probe(s: Simulation) -> None:
    global crossings
    local = np.zeros(3)
    if tip_nodes.size:
        u = gate.x[tip_nodes] - gate.x0[tip_nodes]
        local[:2] = u[:, :2].sum(axis=0)
    tot = comm.allreduce(local, op=MPI.SUM)  # collective: every rank, every step
    hist["t"].append(s.t)
    hist["dx_tip"].append(tot[0] / n_tip)
    hist["dy_tip"].append(tot[1] / n_tip)
    hist["penetration"].append(contact.max_penetration)
    hist["contact_force_x"].append(-float(contact.force[0]))  # on the gate, downstream > 0
    if s.step_count % 10 == 0:
        new = gate_sides()
        crossings += int(np.count_nonzero((side != 0) & (new != 0) & (new != side)))
        side[:] = new


side[:] = gate_sides()
sim = Simulation(
    [water, gate], comm=comm, walls=walls, contacts=[contact], gravity=(0.0, -G, 0.0),
    tssfac=args.tssfac, output=Output(out, dt_out=args.t_end / 20), progress=False,
)  # fmt: skip
sim.add_callback(probe)
tic = time.perf_counter()
summary = sim.run(args.t_end)
wall = time.perf_counter() - tic
# -

# ## Results

# +
t = np.asarray(hist["t"])
dx_tip = np.asarray(hist["dx_tip"])
dy_tip = np.asarray(hist["dy_tip"])
k_peak = int(np.argmax(dx_tip))
# The glstat ratio total / (initial total + external work) is 0/0 at t = 0 (the water starts at
# rest with zero internal energy) and noisy while gravity has done little work: judge it after
# 5 % of the run, and measure the balance error against the final gravity work instead.
hist_t = np.asarray(summary.history["t"])
ratio = np.asarray(summary.history["energy_ratio"])[hist_t >= 0.05 * summary.time]
e_tot = np.asarray(summary.history["total"])
w_ext = np.asarray(summary.history["external_work"])
balance = float(np.max(np.abs(e_tot - e_tot[0] - w_ext)) / max(abs(w_ext[-1]), 1e-300))
pen_ratio = max(hist["penetration"]) / float(contact.thickness.min())
exp = ANTOCI_2007_EXPERIMENT
in_run = exp[:, 0] <= t[-1] + 1e-12
dev = np.interp(exp[in_run, 0], t, dx_tip) - exp[in_run, 1]
figures = {
    "water_width": (a, "m"),
    "water_height": (H, "m"),
    "gate_length": (L, "m"),
    "gate_thickness": (thick, "m"),
    "gap": (gap, "m"),
    "rubber_e": (args.e, "Pa"),
    "rubber_nu": (args.nu, "1"),
    "rubber_rho": (args.rho_gate, "kg/m^3"),
    "sound_speed": (c0, "m/s"),
    "particle_spacing": (dx, "m"),
    "particles": (float(water.n_owned), "1"),
    "hexahedra": (float(n_hex), "1"),
    "end_time": (summary.time, "s"),
    "peak_dx_tip": (float(dx_tip[k_peak]), "m"),
    "peak_dx_tip_time": (float(t[k_peak]), "s"),
    "peak_dy_tip": (float(dy_tip.max()), "m"),
    "peak_dy_tip_time": (float(t[int(np.argmax(dy_tip))]), "s"),
    "final_dx_tip": (float(dx_tip[-1]), "m"),
    "final_dy_tip": (float(dy_tip[-1]), "m"),
    "quasi_static_dx_tip": (delta_qs, "m"),
    "max_abs_deviation_dx_from_experiment": (float(np.max(np.abs(dev))), "m"),
    "particles_through_gate": (float(crossings), "1"),
    "max_penetration_over_thickness": (pen_ratio, "1"),
    "energy_ratio_min": (float(ratio.min()), "1"),
    "energy_ratio_max": (float(ratio.max()), "1"),
    "energy_balance_error": (balance, "1"),
    "gravity_work": (float(w_ext[-1]), "J"),
    "wall_energy": (summary.energies["wall"], "J"),
    "steps": (float(summary.steps), "1"),
    "wall_seconds": (wall, "s"),
}
if rank0:
    print(f"t = {summary.time:.4g} s in {summary.steps} steps ({wall:.1f} s)")
    print(f"peak horizontal tip displacement {dx_tip[k_peak]:.4f} m at t = {t[k_peak]:.4f} s; "
          f"peak vertical {dy_tip.max():.4f} m at t = {t[int(np.argmax(dy_tip))]:.4f} s "
          f"(quasi-static estimate {delta_qs:.4f} m)")  # fmt: skip
    print("   t [s]  dx_exp  dx_sph   dy_exp  dy_sph")
    for row in exp[in_run]:
        print(f"  {row[0]:5.2f}  {row[1]:6.4f}  {np.interp(row[0], t, dx_tip):6.4f}   "
              f"{row[2]:6.4f}  {np.interp(row[0], t, dy_tip):6.4f}")  # fmt: skip
    print(f"particles through the gate: {crossings}; max penetration / contact thickness "
          f"{pen_ratio:.3f}; energy ratio in [{ratio.min():.4f}, {ratio.max():.4f}], "
          f"max |E - E0 - W_gravity| / W_gravity(end) = {balance:.2e}")  # fmt: skip
# -

# ## CSV and plot

# +
if rank0:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fenics_sph.io.history import write_csv

    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "gate_tip.csv", {"t": t, "dx_tip": dx_tip, "dy_tip": dy_tip},
              comm=MPI.COMM_SELF)  # fmt: skip
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.5), width_ratios=(1.2, 1))
    ax1.plot(t, dx_tip, "-", color="C0", label="horizontal, SPH + FE")
    ax1.plot(t, dy_tip, "-", color="C1", label="vertical, SPH + FE")
    ax1.plot(exp[:, 0], exp[:, 1], "s", color="C0", mfc="none",
             label="horizontal, Antoci et al. 2007 (approx.)")  # fmt: skip
    ax1.plot(exp[:, 0], exp[:, 2], "o", color="C1", mfc="none",
             label="vertical, Antoci et al. 2007 (approx.)")  # fmt: skip
    ax1.axhline(delta_qs, color="k", ls=":", lw=1, label="quasi-static estimate")
    ax1.set_xlim(0.0, max(0.4, t[-1]))
    ax1.set_xlabel("t [s]")
    ax1.set_ylabel("free-end displacement [m]")
    ax1.legend(fontsize=8)
    n = water.n_owned
    sc = ax2.scatter(water.x[:, 0], water.x[:, 1], c=water.ps.p[:n], s=3, cmap="viridis")
    xs = contact.surface_x
    ax2.plot(xs[up, 0], xs[up, 1], "k-", lw=1.5)
    ax2.plot(xs[down, 0], xs[down, 1], "k-", lw=1.5)
    ax2.plot([a, a], [y_clamp, top], "k-", lw=3)
    ax2.set_aspect("equal")
    ax2.set_xlim(0.0, min(args.tank, 0.3))
    ax2.set_ylim(0.0, top)
    ax2.set_title(f"t = {summary.time:.3f} s")
    fig.colorbar(sc, ax=ax2, label="p [Pa]", shrink=0.8)
    fig.tight_layout()
    fig.savefig(out / "water_gate.png", dpi=120)
    plt.close(fig)
    print(f"CSV: {out / 'gate_tip.csv'}; plot: {out / 'water_gate.png'}; "
          f"ParaView: {', '.join(sorted(summary.files.values()))}")  # fmt: skip
    if args.json:
        write_figures(args.json, figures, dx=dx, layers=args.layers,
                      gate_layers=args.gate_layers, gate_cells=args.gate_cells,
                      slsfac=args.slsfac, soft=args.soft, vdc=args.vdc, tssfac=args.tssfac,
                      alpha=args.alpha,
                      tank=args.tank, ranks=comm.size,
                      threads=__import__("numba").get_num_threads())  # fmt: skip
# -
