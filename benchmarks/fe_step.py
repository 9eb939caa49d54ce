"""Cost of one explicit step of a brick part, beside dolfinx's assembly of the 2x2x2 UFL form.

    python benchmarks/fe_step.py [--sizes 20 40] [--steps 30] [--repeats 5] [--clock cpu]
        [--json FILE]
    NUMBA_NUM_THREADS=1 mpiexec -n 2 python benchmarks/fe_step.py

For n^3 hexahedra: ms per step of ``compute_forces``, ``stable_dt`` with its reduction over the
ranks and the central-difference update of the owned nodes (the ghosts are refreshed by the
next ``compute_forces``), as :class:`fenics_sph.Simulation` calls them, for the one-point
(ELFORM 1, stiffness hourglass) and fully integrated (2 x 2 x 2) elements with an elastic
material; element updates per second, in total and per core (ranks x Numba threads; ranks
alone for dolfinx's single-threaded assembly); and the time of ``dolfinx.fem.assemble_vector``
of the total-Lagrangian Neo-Hooke residual at quadrature degree 2 (the same 8 Gauss points).
Each figure is the best of ``--repeats`` means over ``--steps`` steps (this host's timings are
noisy); the load average is printed before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import time

from mpi4py import MPI

import dolfinx
import numba
import numpy as np

import fenics_sph  # noqa: F401  (loads MPI before dolfinx)
from fenics_sph.fem import ElementFormulation, NeoHookean, SolidPart
from fenics_sph.fem.reference import neo_hooke_form
from fenics_sph.materials import Elastic
from fenics_sph.simulation import _drift, _kick

#: The clock of :func:`_time`: wall time, or this process's CPU time (``--clock cpu``: on a
#: host shared with other jobs, wall time counts the time the process waits for a core, which
#: made the ratios of one run swing 2x at a load of 10 on 2 cores; CPU time does not).
_CLOCK = {"wall": time.perf_counter, "cpu": time.process_time}


def _time(fn, steps, comm, repeats, clock=time.perf_counter):
    fn()
    best = float("inf")
    for _ in range(repeats):
        comm.Barrier()
        t0 = clock()
        for _ in range(steps):
            fn()
        comm.Barrier()
        best = min(best, comm.allreduce((clock() - t0) / steps, op=MPI.MAX))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[20, 40])
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", type=str, default=None)
    parser.add_argument("--clock", choices=sorted(_CLOCK), default="wall")
    args = parser.parse_args()
    clock = _CLOCK[args.clock]
    comm = MPI.COMM_WORLD
    threads = numba.get_num_threads()
    if comm.rank == 0:
        print(f"ranks={comm.size} numba_threads={threads} "
              f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY', '')} clock={args.clock} "
              f"load average {os.getloadavg()[0]:.2f}")  # fmt: skip
    mat = Elastic(7800.0, e=210.0e9, pr=0.3)
    figures: dict[str, dict[str, float | str]] = {}
    for n in args.sizes:
        msh = dolfinx.mesh.create_box(comm, [[0, 0, 0], [1, 1, 1]], [n, n, n],
                                      dolfinx.mesh.CellType.hexahedron)  # fmt: skip
        ncells = msh.topology.index_map(3).size_global
        times = {}
        for label, form in (("one_point", ElementFormulation.ONE_POINT),
                            ("full_2x2x2", ElementFormulation.FULL)):  # fmt: skip
            part = SolidPart(msh, mat, element=form)
            part.set_velocity(lambda x: np.stack([x[1], -x[0], 0.5 * x[2]]))
            dt = 0.9 * comm.allreduce(part.stable_dt(), op=MPI.MIN)
            state = {"t": 0.0}

            def step(part=part, dt=dt, state=state):
                part.compute_forces(state["t"], dt)
                # the driver asks for it every step and reduces it over the ranks
                comm.allreduce(part.stable_dt(), op=MPI.MIN)
                _kick(part.v, part.f, part.m, dt, part.n_owned)  # the driver's update
                part.constrain(state["t"], part.v[: part.n_owned])
                _drift(part.x, part.v, dt, part.n_owned)
                state["t"] += dt

            times[label] = _time(step, args.steps, comm, args.repeats, clock)
        u = dolfinx.fem.Function(dolfinx.fem.functionspace(msh, ("Lagrange", 1, (3,))))
        u.x.array[:] = 1e-3 * np.sin(np.arange(u.x.array.size))
        nh = NeoHookean(7800.0, e=210.0e9, pr=0.3)
        form = neo_hooke_form(u, nh.mu, nh.lmbda, quadrature_degree=2)
        vec = dolfinx.fem.assemble_vector(form)

        def assemble(form=form, vec=vec):
            vec.array[:] = 0.0
            dolfinx.fem.assemble_vector(vec.array, form)
            vec.scatter_reverse(dolfinx.la.InsertMode.add)

        times["ufl_neo_hooke_2x2x2"] = _time(assemble, args.steps, comm, args.repeats, clock)
        for label, t in times.items():
            rate = ncells / t
            # dolfinx assembles on one thread per rank; the Numba kernels use all threads
            cores = comm.size * (1 if label.startswith("ufl") else threads)
            figures[f"{label}_{n}^3_ms_per_step"] = {"value": 1e3 * t, "unit": "ms"}
            figures[f"{label}_{n}^3_updates_per_s_per_core"] = {
                "value": rate / cores, "unit": "element updates / s / core"}  # fmt: skip
            if comm.rank == 0:
                print(
                    f"{n}^3 {label:22s} {1e3 * t:9.3f} ms/step  {rate / 1e6:8.3f} M elem/s  "
                    f"{rate / cores / 1e6:8.3f} M elem/s/core"
                )
        for label in ("one_point", "full_2x2x2"):
            speedup = times["ufl_neo_hooke_2x2x2"] / times[label]
            figures[f"{label}_{n}^3_speedup_vs_ufl"] = {"value": speedup, "unit": "x"}
            # per core: the Numba step on `threads` cores against dolfinx's one
            figures[f"{label}_{n}^3_speedup_vs_ufl_per_core"] = {
                "value": speedup / threads, "unit": "x"}  # fmt: skip
            if comm.rank == 0:
                print(f"{n}^3 {label} step vs UFL assembly: {speedup:.2f} x faster "
                      f"({speedup / threads:.2f} x per core)")  # fmt: skip
    if comm.rank == 0:
        print(f"load average {os.getloadavg()[0]:.2f}")
    figures["ranks"] = {"value": comm.size, "unit": "MPI ranks"}
    figures["threads"] = {"value": threads, "unit": "Numba threads per rank"}
    if args.json and comm.rank == 0:
        with open(args.json, "w") as fh:
            json.dump({"figures": figures}, fh, indent=2)


def shells(sizes, steps, repeats, json_path, clock=time.perf_counter) -> None:
    """Shell element updates per second (``--shell-sizes``; ``--shell-sizes 0`` skips them).

    For n x n Belytschko-Tsay quadrilaterals and 2 n^2 C0 triangles (elastic, 2 points through
    the thickness, a bending velocity field): ms per step of ``compute_forces``, ``stable_dt``
    (reduced) and the driver's central-difference update of translations and rotations,
    element updates per second per core. The figures are added to the ``--json`` file of
    :func:`main`.
    """
    from fenics_sph.fem.shell import ShellPart, shell_rectangle

    comm = MPI.COMM_WORLD
    threads = numba.get_num_threads()
    mat = Elastic(7800.0, e=210.0e9, pr=0.3)
    figures: dict[str, dict[str, float | str]] = {}
    for n in (k for k in sizes if k > 0):
        for cell in ("quadrilateral", "triangle"):
            part = ShellPart(shell_rectangle(comm, (0, 0), (1, 1), (n, n), cell=cell), mat,
                             thickness=0.01)  # fmt: skip
            ncells = comm.allreduce(part.n_cells, op=MPI.SUM)
            part.set_velocity(lambda x: np.stack([0 * x[0], 0 * x[0], np.sin(3 * x[0] + x[1])]))
            dt = 0.9 * comm.allreduce(part.stable_dt(), op=MPI.MIN)
            state = {"t": 0.0}

            def step(part=part, dt=dt, state=state):
                part.compute_forces(state["t"], dt)
                comm.allreduce(part.stable_dt(), op=MPI.MIN)  # as the driver does
                no = part.n_owned
                _kick(part.v, part.f, part.m, dt, no)
                _kick(part.omega, part.moment, part.inertia, dt, no)
                part.constrain(state["t"], part.v[:no])
                _drift(part.x, part.v, dt, no)
                state["t"] += dt

            t = _time(step, steps, comm, repeats, clock)
            rate = ncells / t
            per_core = rate / (comm.size * threads)
            label = f"shell_{'bt_quad' if cell == 'quadrilateral' else 'c0_tri'}_{ncells}"
            figures[f"{label}_ms_per_step"] = {"value": 1e3 * t, "unit": "ms"}
            figures[f"{label}_updates_per_s_per_core"] = {
                "value": per_core, "unit": "element updates / s / core"}  # fmt: skip
            if comm.rank == 0:
                print(f"{ncells:8d} {cell:13s} shells {1e3 * t:9.3f} ms/step  "
                      f"{rate / 1e6:8.3f} M elem/s  {per_core / 1e6:8.3f} "
                      "M elem/s/core")  # fmt: skip
    if comm.rank == 0:
        print(f"load average {os.getloadavg()[0]:.2f}")
    if json_path and comm.rank == 0 and figures:
        data = {"figures": {}}
        if os.path.exists(json_path):
            with open(json_path) as fh:
                data = json.load(fh)
        data["figures"].update(figures)
        with open(json_path, "w") as fh:
            json.dump(data, fh, indent=2)


if __name__ == "__main__":
    import sys

    _extra = argparse.ArgumentParser(add_help=False)
    _extra.add_argument("--shell-sizes", type=int, nargs="+", default=[100, 200])
    _shell_args, _rest = _extra.parse_known_args()
    sys.argv = sys.argv[:1] + _rest
    main()
    _main_args = argparse.ArgumentParser(add_help=False)
    _main_args.add_argument("--steps", type=int, default=30)
    _main_args.add_argument("--repeats", type=int, default=5)
    _main_args.add_argument("--json", type=str, default=None)
    _main_args.add_argument("--clock", type=str, default="wall")
    _known = _main_args.parse_known_args()[0]
    shells(_shell_args.shell_sizes, _known.steps, _known.repeats, _known.json, _CLOCK[_known.clock])
