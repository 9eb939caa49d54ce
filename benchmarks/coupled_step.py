"""Contact search + force time per particle and its share of a coupled SPH + FE step.

The sphere-on-block model of ``demos/demo_sphere_on_block.py`` at a chosen particle count
(``--particles``, default 2e4; 1e5 runs in a few minutes here), in contact: times the parts'
forces, the contact ``apply`` and whole driver steps. Target: contact under 20 % of the step.

Run: ``python benchmarks/coupled_step.py --particles 100000 --json out.json``.
"""

from __future__ import annotations

import argparse
import math
import time

from mpi4py import MPI

import dolfinx
import numba

from fenics_sph.coupling import NodesToSurfaceContact
from fenics_sph.fem import SolidPart
from fenics_sph.io.summary import write_figures
from fenics_sph.materials.strength import Elastic, Material
from fenics_sph.simulation import Simulation
from fenics_sph.sph.approximation import Formulation
from fenics_sph.sph.generators import sphere
from fenics_sph.sph.part import SPHPart


def main() -> None:
    """Build the model, step it into contact and print the timings."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--particles", type=float, default=2e4, help="particles in the sphere")
    ap.add_argument("--cells", type=int, default=20, help="block cells along its width")
    ap.add_argument("--steps", type=int, default=20, help="timed steps")
    ap.add_argument("--json", default=None, help="write the figures as JSON")
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    R, rho, e, nu, v0 = 10e-3, 1000.0, 1e7, 0.3, 2.0
    dx = R * (4.0 / 3.0 * math.pi / args.particles) ** (1.0 / 3.0)
    nc = args.cells
    msh = dolfinx.mesh.create_box(
        comm, [[-3 * R, -3 * R, -3 * R], [3 * R, 3 * R, 0.0]], [nc, nc, max(nc // 2, 1)],
        dolfinx.mesh.CellType.hexahedron,
    )  # fmt: skip
    block = SolidPart(msh, Elastic(rho, e=e, pr=nu), name="block")
    ps = sphere([0.0, 0.0, 0.0], R, dx=dx, density=rho, velocity=[0.0, 0.0, -v0])
    ps.x[:, 2] += -ps.x[:, 2].min() + 0.3 * dx  # already in contact
    ball = SPHPart(ps, Material(Elastic(rho, e=e, pr=nu)), formulation=Formulation.AVERAGED,
                   comm=MPI.COMM_SELF)  # fmt: skip
    contact = NodesToSurfaceContact(ball, block, penalty_scale=1.0)
    sim = Simulation([ball, block], comm=comm, contacts=[contact], progress=False)
    for _ in range(3):  # compile and warm up
        sim.step()
    t_contact = 0.0
    tic = time.perf_counter()
    for _ in range(args.steps):
        sim.step()
    t_step = (time.perf_counter() - tic) / args.steps
    for _ in range(args.steps):
        t0 = time.perf_counter()
        contact.apply(sim.t, sim.dt)
        t_contact += time.perf_counter() - t0
    t_contact /= args.steps
    n = ball.n_owned
    share = t_contact / t_step
    figures = {
        "particles": (float(n), "1"),
        "contacts": (float(contact.n_contacts), "1"),
        "segments": (float(contact.facet_nodes.shape[0]), "1"),
        "step_time": (t_step, "s"),
        "contact_time": (t_contact, "s"),
        "contact_time_per_particle": (t_contact / n, "s"),
        "contact_share_of_step": (share, "1"),
    }
    if comm.rank == 0:
        print(f"{n} particles, {contact.n_contacts} in contact, "
              f"{contact.facet_nodes.shape[0]} segments, {comm.size} rank(s), "
              f"{numba.get_num_threads()} thread(s)")  # fmt: skip
        print(f"step {t_step * 1e3:.2f} ms; contact {t_contact * 1e3:.3f} ms "
              f"({t_contact / n * 1e9:.1f} ns a particle), {100 * share:.1f} % of the step "
              f"(target < 20 %)")  # fmt: skip
        if args.json:
            write_figures(args.json, figures, ranks=comm.size, threads=numba.get_num_threads(),
                          cells=nc, dx=dx)  # fmt: skip


if __name__ == "__main__":
    main()
