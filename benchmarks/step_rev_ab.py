# # Benchmark: the 2D dam-break step of this checkout against another revision's, in one process
#
# On a shared host the speed of a process can differ by half from the next one's (two modes,
# every kernel alike), so processes run one after the other cannot resolve a few per cent.
# This runs both codes in one process: the package of git revision `--against` is taken with
# `git archive` into a folder (kept under the system's temporary folder, so its Numba cache is
# compiled once) and renamed `fenics_sph_rev` there, then each run builds the dam break of
# `benchmarks/sph_step.py` (about 20 000 water particles) in both, warms both up 5 steps, and
# times segments of `--seg-steps` steps of each in turn (CPU time of the process), the order
# alternating, `--segments` segments a run and `--runs` fresh runs. Both runs advance the same
# states, so segment k of one does the work of segment k of the other. Prints each run's
# ms a step, the median and the best-sum ratio this / other, and whether the energies of the
# two runs agree to the last digit (else which differ, and by how much). A first run of both
# warms them up and is not counted.
# Run: `python benchmarks/step_rev_ab.py --against REV [--threads 1] [--runs 5] [--segments 8]`.

from __future__ import annotations

import argparse
import importlib
import os
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

from mpi4py import MPI

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import sph_step  # this checkout's cases

REPO = Path(__file__).resolve().parent.parent
NAME = re.compile(r"\bfenics_sph\b")


def revision_package(rev: str) -> Path:
    """A folder holding ``fenics_sph_rev`` and ``sph_step_rev`` of revision ``rev``."""
    commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", rev], check=True,
                            capture_output=True, text=True).stdout.strip()  # fmt: skip
    root = Path(tempfile.gettempdir()) / "fenics_sph_rev_ab" / commit
    if (root / "sph_step_rev.py").exists():
        return root
    files = ["fenics_sph", "benchmarks/sph_step.py"]
    tar = subprocess.run(["git", "-C", str(REPO), "archive", commit, *files], check=True,
                         capture_output=True).stdout  # fmt: skip
    root.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=BytesIO(tar)) as tf:
        tf.extractall(root, filter="data")
    (root / "fenics_sph").rename(root / "fenics_sph_rev")
    for path in (root / "fenics_sph_rev").rglob("*.py"):
        path.write_text(NAME.sub("fenics_sph_rev", path.read_text()))
    step = root / "benchmarks" / "sph_step.py"
    (root / "sph_step_rev.py").write_text(NAME.sub("fenics_sph_rev", step.read_text()))
    return root


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--against", required=True, help="git revision to compare with")
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--segments", type=int, default=8)
    ap.add_argument("--seg-steps", type=int, default=10)
    args = ap.parse_args()
    sys.path.insert(0, str(revision_package(args.against)))
    step_rev = importlib.import_module("sph_step_rev")
    sim_rev = importlib.import_module("fenics_sph_rev.simulation")
    import fenics_sph.simulation as sim_this

    numba.set_num_threads(args.threads)
    codes = {"this": (sph_step, sim_this), args.against: (step_rev, sim_rev)}
    per: dict[str, list[list[float]]] = {k: [] for k in codes}
    # run 0 is not counted: the first list rebuild of each code in its timed steps loaded
    # kernels from the cache (a segment 3x as long)
    for run in range(args.runs + 1):
        sims = {}
        for key, (cases, sim_mod) in codes.items():
            part = cases.dam_break(args.n, 1.3)
            sims[key] = sim_mod.Simulation([part], comm=MPI.COMM_SELF, gravity=(0.0, -9.81),
                                           progress=False)  # fmt: skip
            sims[key].run(1e9, max_steps=5)  # compile (a first run) and warm up
        seg: dict[str, list[float]] = {k: [] for k in codes}
        for s in range(args.segments):
            for key in list(codes)[:: 1 if (s + run) % 2 == 0 else -1]:
                tic = time.process_time()
                for _ in range(args.seg_steps):
                    sims[key].step()
                seg[key].append(1e3 * (time.process_time() - tic) / args.seg_steps)
        if run > 0:
            for key in codes:
                per[key].append(seg[key])
        ea, eb = sims["this"].energies(), sims[args.against].energies()
        diff = {k: (ea[k], eb[k]) for k in ea if ea[k] != eb.get(k)}
        label = f"run {run}" + (" (warm-up)" if run == 0 else "")
        times = ", ".join(f"{k} {np.mean(seg[k]):.3f}" for k in codes)
        same = "identical" if not diff else f"differ: {diff}"
        print(f"{label}: {times} ms a step (CPU); energies {same}", flush=True)
    a = np.array(per["this"])
    b = np.array(per[args.against])
    ratio = a / b
    print(f"2D dam break, {args.n} particles, {args.threads} thread(s), {args.runs} runs x "
          f"{args.segments} segments of {args.seg_steps} steps, load {os.getloadavg()[0]:.2f}: "
          f"time this / {args.against}: median of the segments {np.median(ratio):.4f}, "
          f"best segments {a.min(0).sum() / b.min(0).sum():.4f} "
          f"({a.min(0).mean():.3f} against {b.min(0).mean():.3f} ms a step)")  # fmt: skip


if __name__ == "__main__":
    main()
