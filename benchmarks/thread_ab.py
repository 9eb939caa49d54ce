# # Benchmark: why the pair passes of the 2D dam break scale as they do on 2 threads
#
# Captures the force pass's and the velocity gradient's arguments at one step of
# `benchmarks/sph_step.py`'s 2D dam break, then times, interleaved in one process (best of
# `--rounds`, wall clock), the parallel variants on 1 and 2 threads, and the pieces that can
# keep a second thread from paying off: an empty parallel region (thread wake-up), the
# reduction of the per-thread buffers alone, and each half of the rows alone on one thread
# (the static split's load balance).
# Run: `python benchmarks/thread_ab.py [--n 20000] [--rounds 40]`.

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

from mpi4py import MPI

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import sph_step  # the cases of benchmarks/sph_step.py

import fenics_sph.simulation as simulation
import fenics_sph.sph.part as part_mod
from fenics_sph.simulation import Simulation

k = part_mod._k


def capture(n_target: int) -> dict[str, list[Any]]:
    """The arguments of the force and velocity-gradient passes at the fifth step (copies)."""
    seen: dict[str, list[Any]] = {}
    names = ("forces", "velocity_gradient_half", "pack", "particle_dt", "advance_state")
    orig = {name: getattr(k, name) for name in names}

    def spy(name: str) -> Any:
        def fn(*args: Any) -> Any:
            return call_rows(None, *args)

        def call_rows(rows: int | None, *args: Any) -> Any:
            call = orig[name] if rows is None else lambda *a: orig[name].call_rows(rows, *a)
            if name == "pack" and args[9] != 0:
                return call(*args)  # the full pack only
            seen[name] = [a.copy() if isinstance(a, np.ndarray) else a for a in args]
            return call(*args)

        fn.call_rows = call_rows  # type: ignore[attr-defined]
        return fn

    part = sph_step.dam_break(n_target, 1.3)
    sim = Simulation([part], comm=MPI.COMM_SELF, gravity=(0.0, -9.81), progress=False)
    sim.run(1e9, max_steps=4)
    for name in names:
        setattr(k, name, spy(name))
    try:
        sim.run(1e9, max_steps=1)
    finally:
        for name in names:
            setattr(k, name, orig[name])
    return seen


@numba.njit(parallel=True, cache=True)
def empty_region(a):
    for i in numba.prange(a.shape[0]):
        a[i] += 1.0


@numba.njit(parallel=True, cache=True, fastmath=True)
def reduce_only(buf, out):
    nt = buf.shape[0]
    for i in numba.prange(buf.shape[1]):
        for c in range(buf.shape[2]):
            s = 0.0
            for t in range(nt):
                s += buf[t, i, c]
                buf[t, i, c] = 0.0
            out[i, c] = s


def best(fn: Any, rounds: int) -> float:
    return min(fn() for _ in range(rounds))


def timed(fn: Any, threads: int) -> Any:
    def run() -> float:
        numba.set_num_threads(threads)
        tic = time.perf_counter()
        fn()
        return time.perf_counter() - tic

    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--rounds", type=int, default=40)
    args = ap.parse_args()
    state = capture(args.n)
    fa = state["forces"]
    ga = state["velocity_gradient_half"]
    dim = fa[2]
    n = fa[10]
    off = fa[8]
    idx = fa[9]
    plain = not (fa[15] > 0.0 or fa[23] > 0.0 or np.any(fa[6] & (k.RENORMALIZED | k.GRADH)))
    fk = k._FORCES[dim, bool(plain)].parallel
    gk = k._VELOCITY_GRADIENT[dim, bool(ga[9])].parallel
    fw = k.forces_width(dim)
    gw = k.vgrad_width(dim)

    def force_call(nt: int, offsets: Any = off) -> Any:
        a = list(fa)
        a[8] = offsets
        a[17] = np.zeros((nt, n, fw))
        del a[2]
        return lambda: fk(*a)

    def vgrad_call(nt: int, offsets: Any = ga[6]) -> Any:
        a = list(ga[:13])  # (not the step's heat booking, see velocity_gradient_half)
        a[6] = offsets
        a[10] = np.zeros((nt, n, gw))
        del a[1]
        e2, e1 = np.empty((0, dim)), np.empty(0)
        a += [False, e2, e2, e2, 0.0, 1.0, e1, e1, e1]
        return lambda: gk(*a)

    def variant(name: str, par: bool) -> Any:
        kern = getattr(k, name)
        fn = kern.parallel if par else kern.serial
        a = state[name]
        return lambda: fn(*a)

    rng = np.random.default_rng(1)
    sv = rng.standard_normal((n, dim))
    sargs = {
        "_kick": (sv, rng.standard_normal((n, dim)), 1.0 + rng.random(n), 1e-5, n),
        "_free_offset": (
            sv,
            sv.copy(),
            rng.standard_normal((n, dim)),
            1.0 + rng.random(n),
            1e-5,
            n,
        ),
        "_drift": (rng.standard_normal((n, dim)), sv, 1e-5, n),
        "_kinetic": (sv, rng.standard_normal((n, dim)), 1.0 + rng.random(n), 1e-5, n),
    }

    def sim_kernel(name: str, par: bool) -> Any:
        kern = getattr(simulation, name)
        fn = kern.parallel if par else kern.serial
        a = sargs[name]
        return lambda: fn(*a)

    half = n // 2
    first = off.copy()
    first[half:] = off[half]
    second = off.copy()
    second[: half + 1] = off[half]
    goff = ga[6]
    gfirst = goff.copy()
    gfirst[half:] = goff[half]
    gsecond = goff.copy()
    gsecond[: half + 1] = goff[half]
    rb1 = np.zeros((1, n, fw))
    rb2 = np.zeros((2, n, fw))
    rout = np.zeros((n, fw))
    ebuf = np.zeros(n)
    cases = {
        "forces 1t": timed(force_call(1), 1),
        "forces 2t": timed(force_call(2), 2),
        "forces 1t rows [0, n/2)": timed(force_call(1, first), 1),
        "forces 1t rows [n/2, n)": timed(force_call(1, second), 1),
        "vgrad 1t": timed(vgrad_call(1), 1),
        "vgrad 2t": timed(vgrad_call(2), 2),
        "vgrad 1t rows [0, n/2)": timed(vgrad_call(1, gfirst), 1),
        "vgrad 1t rows [n/2, n)": timed(vgrad_call(1, gsecond), 1),
        "reduction 1t (1 buffer)": timed(lambda: reduce_only(rb1, rout), 1),
        "reduction 2t (2 buffers)": timed(lambda: reduce_only(rb2, rout), 2),
        **{
            f"{name} {label}": timed(variant(name, par), th)
            for name in ("pack", "particle_dt", "advance_state")
            for label, par, th in (("serial", False, 1), ("par 1t", True, 1), ("par 2t", True, 2))
        },
        **{
            f"{name} {label}": timed(sim_kernel(name, par), th)
            for name in ("_kick", "_free_offset", "_drift", "_kinetic")
            for label, par, th in (("serial", False, 1), ("par 2t", True, 2))
        },
        "empty region 1t": timed(lambda: empty_region(ebuf), 1),
        "empty region 2t": timed(lambda: empty_region(ebuf), 2),
    }
    for fn in cases.values():
        fn()  # compile
    times: dict[str, list[float]] = {name: [] for name in cases}
    load0 = os.getloadavg()[0]
    for _ in range(args.rounds):
        for name, fn in cases.items():
            times[name].append(fn())
    cnt = np.diff(off[: n + 1])
    print(f"2D dam break {n} particles, {idx.size} half-list pairs "
          f"(rows [0, n/2): {cnt[:half].sum()}, [n/2, n): {cnt[half:].sum()}), "
          f"{args.rounds} interleaved rounds, best and median wall ms, load "
          f"{load0:.2f} -> {os.getloadavg()[0]:.2f}, GOMP_SPINCOUNT="
          f"{os.environ.get('GOMP_SPINCOUNT', '')} OMP_WAIT_POLICY="
          f"{os.environ.get('OMP_WAIT_POLICY', '')}")  # fmt: skip
    for name, t in times.items():
        print(f"  {name:28s} {1e3 * min(t):8.3f} {1e3 * float(np.median(t)):8.3f}")


if __name__ == "__main__":
    main()
