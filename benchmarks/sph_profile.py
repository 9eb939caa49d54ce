# # Profile: where an SPH step spends its time
#
# Runs a case of `benchmarks/sph_step.py` and times every kernel the part calls (the module
# functions of fenics_sph.sph._dynamics_kernels that part.py reaches as `_k.<name>`, the
# neighbour search, the mirror-ghost refreshes), printing each one's share of the step.
# Run: `python benchmarks/sph_profile.py [--case dam_break_2d] [--n 20000] [--threads 1]`.

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numba

sys.path.insert(0, str(Path(__file__).resolve().parent))
import sph_step  # the cases of benchmarks/sph_step.py

import fenics_sph.sph.part as part_mod
from fenics_sph.io.summary import write_figures
from fenics_sph.simulation import Simulation

SECONDS: dict[str, float] = defaultdict(float)
CALLS: dict[str, int] = defaultdict(int)


def _timed(name: str, fn: Any) -> Any:
    def wrapper(*args: Any, **kw: Any) -> Any:
        tic = time.perf_counter()
        try:
            return fn(*args, **kw)
        finally:
            SECONDS[name] += time.perf_counter() - tic
            CALLS[name] += 1

    if hasattr(fn, "call_rows"):  # (a jit_variants kernel called with its rows)

        def call_rows(rows: int, *args: Any) -> Any:
            tic = time.perf_counter()
            try:
                return fn.call_rows(rows, *args)
            finally:
                SECONDS[name] += time.perf_counter() - tic
                CALLS[name] += 1

        wrapper.call_rows = call_rows  # type: ignore[attr-defined]
    return wrapper


def instrument() -> None:
    """Wrap the kernels part.py calls (module attributes, looked up at every call)."""
    k = part_mod._k
    for name in dir(k):
        fn = getattr(k, name)
        if callable(fn) and not isinstance(fn, type) and not name.startswith("__"):
            if hasattr(fn, "py_func") or name in ("forces", "velocity_gradient_half"):
                setattr(k, name, _timed(name, fn))
    for name in ("refresh_kinematics", "refresh_state", "make_mirror_ghosts"):
        if hasattr(part_mod, name):
            setattr(part_mod, name, _timed(name, getattr(part_mod, name)))
    for meth in ("_rebuild", "compute_forces", "_advance", "_check", "stable_dt"):
        cls = part_mod.SPHPart
        setattr(cls, meth, _timed(f"SPHPart.{meth}", getattr(cls, meth)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument(
        "--case", default="dam_break_2d", choices=["dam_break_2d", "dam_break_3d", "lattice_3d"]
    )
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--reorder", choices=["on", "off"], default=None)
    ap.add_argument("--json", type=str, default=None)
    args = ap.parse_args()
    sph_step.REORDER = None if args.reorder is None else args.reorder == "on"
    numba.set_num_threads(args.threads)
    make = getattr(sph_step, "dam_break" if args.case == "dam_break_2d" else args.case)
    gravity = {"dam_break_2d": (0.0, -9.81), "dam_break_3d": (0.0, 0.0, -9.81)}.get(args.case)
    part = make(args.n, 1.3)
    sim = Simulation([part], comm=MPI.COMM_SELF, gravity=gravity, progress=False)
    sim.run(1e9, max_steps=5)  # compile, first build
    instrument()
    tic = time.perf_counter()
    sim.run(1e9, max_steps=args.steps)
    total = time.perf_counter() - tic
    print(f"{args.case}: {part.n_owned} particles, {args.threads} thread(s), {args.steps} steps: "
          f"{1e3 * total / args.steps:.3f} ms a step, load {os.getloadavg()[0]:.2f}")  # fmt: skip
    figures: dict[str, tuple[float, str]] = {"ms_per_step": (1e3 * total / args.steps, "ms")}
    for name, sec in sorted(SECONDS.items(), key=lambda kv: -kv[1]):
        ms = 1e3 * sec / args.steps
        print(f"  {name:32s} {ms:8.3f} ms a step {100 * sec / total:6.1f} %  "
              f"({CALLS[name]} calls)")  # fmt: skip
        figures[f"{name}_ms_per_step"] = (ms, "ms")
    if args.json:
        write_figures(args.json, figures, case=args.case, threads=args.threads)


if __name__ == "__main__":
    main()
