"""The cost of a checkpoint: seconds and bytes per million particles, and of a restart.

An elastic-plastic SPH block (3D lattice, PlasticKinematic, Gruneisen-free hypoelastic law) of
``--particles`` particles takes two steps; then :meth:`Simulation.checkpoint` writes the whole
state (gathered to rank 0 in global-id order, one ``.npz``) ``--repeat`` times, and a new
Simulation restarts from it. Figures (best of the repeats):

* ``checkpoint_seconds_per_million``, ``checkpoint_bytes_per_million``,
  ``checkpoint_bytes_per_particle``
* ``restart_seconds_per_million`` (read, verify, redistribute, rebuild the neighbour lists)

Run:  .venv/bin/python benchmarks/checkpoint.py [--particles 2e5] [--repeat 3] [--json FILE]
      (also under mpiexec -n 2: the gather to rank 0 is part of the figure)
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "passive")

from mpi4py import MPI

from fenics_sph.materials import Material, PlasticKinematic
from fenics_sph.simulation import Output, Simulation
from fenics_sph.sph.generators import box
from fenics_sph.sph.part import SPHPart


def model(n: int, comm: MPI.Comm, out: Path) -> Simulation:
    side = max(2, round(n ** (1.0 / 3.0)))
    dx = 1.0 / side
    ps = box((0, 0, 0), (1, 1, 1), dx=dx, density=7850.0, velocity=(0.0, 0.0, -10.0))
    mat = Material(PlasticKinematic(7850.0, e=210e9, pr=0.3, sigy=0.4e9, etan=1e9))
    part = SPHPart(ps, mat, comm=comm)
    output = Output(out, dt_out=0.0, plot=False, final_csv=False, checkpoint_at_end=False)
    return Simulation([part], comm=comm, output=output, progress=False)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=float, default=2e5)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    tmp = Path(comm.bcast(tempfile.mkdtemp(prefix="ckpt_bench_") if comm.rank == 0 else None))
    sim = model(int(args.particles), comm, tmp)
    sim.run(1.0, max_steps=2)
    n = int(comm.allreduce(sim.parts[0].n_owned, op=MPI.SUM))
    best = float("inf")
    path = ""
    for _ in range(args.repeat):
        comm.Barrier()
        tic = time.perf_counter()
        path = sim.checkpoint(tmp / "bench.npz")
        best = min(best, comm.allreduce(time.perf_counter() - tic, op=MPI.MAX))
    size = Path(path).stat().st_size if comm.rank == 0 else 0
    size = int(comm.bcast(size, root=0))
    again = model(int(args.particles), comm, tmp / "again")
    comm.Barrier()
    tic = time.perf_counter()
    again.restart(path)
    t_restart = comm.allreduce(time.perf_counter() - tic, op=MPI.MAX)
    per = 1e6 / n
    figures = {
        "particles": (float(n), ""),
        "ranks": (float(comm.size), ""),
        "checkpoint_seconds_per_million": (best * per, "s"),
        "checkpoint_bytes_per_million": (size * per, "B"),
        "checkpoint_bytes_per_particle": (size / n, "B"),
        "restart_seconds_per_million": (t_restart * per, "s"),
    }
    if comm.rank == 0:
        for k, (v, u) in figures.items():
            print(f"{k:34s} {v:14.6g} {u}")
        if args.json:
            data = {"figures": {k: {"value": v, "unit": u} for k, (v, u) in figures.items()}}
            Path(args.json).write_text(json.dumps(data, indent=2) + "\n")


if __name__ == "__main__":
    main()
