# # Benchmark: the SPH force pass of this checkout against another revision's, in one process
#
# Captures the force pass's arguments at one step of `benchmarks/sph_step.py`'s 2D dam break
# (about 20 000 water particles, Tait, gravity, viscosity, the gather formulation), then calls
# this checkout's force kernel and the one of `--against REV` (its
# `fenics_sph/sph/_dynamics_kernels.py`, taken with `git show` into a temporary folder and
# compiled there; the other modules are this checkout's) on that same state, in shuffled order,
# `--rounds` times each. CPU time of the process, not wall time: on a shared host the wall clock
# mostly measures the other processes. Both kernels run on one thread; `--variant` picks the
# serial or the parallel (`prange`) compile of each. Kernels of before 2026-12-23 14:39 (no
# conduction or dissipative-acceleration outputs) get the arguments they know.
# Run: `python benchmarks/force_pass_ab.py --against c947bad [--variant parallel] [--json F]`.

from __future__ import annotations

import argparse
import importlib.util
import inspect
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import sph_step  # the cases of benchmarks/sph_step.py

import fenics_sph.sph.part as part_mod
from fenics_sph.io.summary import write_figures
from fenics_sph.simulation import Simulation

REPO = Path(__file__).resolve().parent.parent


def capture(n_target: int) -> list[Any]:
    """The arguments of the force pass at the fifth step of the 2D dam break (copies)."""
    k = part_mod._k
    seen: list[Any] = []
    orig = k.forces

    def spy(*args: Any) -> None:
        seen[:] = [a.copy() if isinstance(a, np.ndarray) else a for a in args]
        orig(*args)

    part = sph_step.dam_break(n_target, 1.3)
    sim = Simulation([part], comm=MPI.COMM_SELF, gravity=(0.0, -9.81), progress=False)
    sim.run(1e9, max_steps=4)
    k.forces = spy
    try:
        sim.run(1e9, max_steps=1)
    finally:
        k.forces = orig
    return seen


def load_revision(rev: str, folder: Path) -> Any:
    """The dynamics-kernel module of git revision ``rev``, compiled from ``folder``."""
    src = subprocess.run(
        ["git", "-C", str(REPO), "show", f"{rev}:fenics_sph/sph/_dynamics_kernels.py"],
        check=True, capture_output=True, text=True,
    ).stdout  # fmt: skip
    path = folder / "dynamics_kernels_rev.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("dynamics_kernels_rev", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def forces_kernel(mod: Any, args: list[Any]) -> Any:
    """The force kernel of module ``mod`` the pass on ``args`` runs (by dimension, and plain)."""
    dim = args[2]
    if dim in mod._FORCES:  # before the plain fluid loop: one kernel a dimension
        return mod._FORCES[dim]
    plain = not (args[15] > 0.0 or args[23] > 0.0
                 or np.any(args[6] & (mod.RENORMALIZED | mod.GRADH)))  # fmt: skip
    return mod._FORCES[dim, bool(plain)]


def caller(kern: Any, variant: str, args: list[Any]) -> Any:
    """A call of one force kernel (a jit_variants kernel or a plain dispatcher) on ``args``."""
    if hasattr(kern, "serial"):
        kern = kern.serial if variant == "serial" else kern.parallel
    # (then, since 2026-12-24, the force and velocity outputs)
    (theta, dtheta, dim, support, pk, cmat, form, active, off, idx, n, alpha, beta, eps,
     rstress, as_n, as_dp, buf, acc, edot, evisc, mu_max, adiss, alpha_u, eint, pres,
     econd) = args[:27]  # fmt: skip
    acc = acc.copy()
    head = [theta, dtheta, support, pk, cmat, form, active, off, idx, n, alpha, beta, eps,
            rstress, as_n, as_dp]  # fmt: skip
    n_params = len(inspect.signature(getattr(kern, "py_func", kern)).parameters)
    if n_params == 21:  # before the conduction and dissipative-acceleration outputs
        tail = [np.zeros((buf.shape[0], buf.shape[1], dim + 3)), acc, edot.copy(),
                evisc.copy(), mu_max.copy()]  # fmt: skip
    else:
        tail = [np.zeros_like(buf), acc, edot.copy(), evisc.copy(), mu_max.copy(),
                adiss.copy(), alpha_u, eint, pres, econd.copy()]  # fmt: skip
        if n_params == 28:  # the force m a and the velocities written in the reduction
            tail += [np.zeros_like(acc), np.zeros_like(acc)]
    call_args = head + tail

    def run() -> np.ndarray:
        kern(*call_args)
        return acc

    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--against", required=True, help="git revision of the other force kernel")
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--rounds", type=int, default=60)
    ap.add_argument("--variant", choices=["serial", "parallel"], default="serial")
    ap.add_argument("--json", type=str, default=None)
    args = ap.parse_args()
    numba.set_num_threads(1)
    state = capture(args.n)
    pairs = state[9].size
    with tempfile.TemporaryDirectory() as tmp:
        other = load_revision(args.against, Path(tmp))
        runs = {
            "this": caller(forces_kernel(part_mod._k, state), args.variant, state),
            args.against: caller(forces_kernel(other, state), args.variant, state),
        }
        refs = {name: fn().copy() for name, fn in runs.items()}  # compile, and the results
        cpu: dict[str, list[float]] = {name: [] for name in runs}
        for _ in range(args.rounds):
            order = list(runs)
            random.shuffle(order)
            for name in order:
                tic = time.process_time()
                runs[name]()
                cpu[name].append(time.process_time() - tic)
    dev = np.abs(refs["this"] - refs[args.against]).max() / np.abs(refs["this"]).max()
    med = {name: 1e3 * float(np.median(t)) for name, t in cpu.items()}
    print(f"force pass, 2D dam break, {state[10]} particles, {pairs} half-list pairs, "
          f"{args.variant} variant, 1 thread, {args.rounds} shuffled rounds, "
          f"load {os.getloadavg()[0]:.2f}")  # fmt: skip
    for name, t in cpu.items():
        ms = 1e3 * np.asarray(t)
        p20 = np.percentile(ms, 20)
        print(f"  {name:12s} CPU median {med[name]:7.3f} ms  (20th percentile {p20:7.3f}), "
              f"{1e6 * med[name] / pairs:6.2f} ns a pair")  # fmt: skip
    ratio = med[args.against] / med["this"]
    print(f"  time of {args.against} / this: {ratio:.3f}; accelerations differ by {dev:.1e} "
          f"(relative to the largest)")  # fmt: skip
    if args.json:
        write_figures(args.json, {
            "this_ms": (med["this"], "ms"), "other_ms": (med[args.against], "ms"),
            "other_over_this": (ratio, "1"), "max_relative_difference": (dev, "1"),
        }, against=args.against, variant=args.variant, n=args.n)  # fmt: skip


if __name__ == "__main__":
    main()
