# # Benchmark: a first run (cold Numba cache) against the same run with a warm cache
#
# Runs `fenics-sph run` of the deck `make demo` runs twice in fresh processes, both with
# `NUMBA_CACHE_DIR` pointing at one new empty folder: the first process compiles every kernel
# it calls (what a new user waits for), the second loads them from that cache. Prints the cold
# and warm wall seconds and their ratio, and the same for the CPU seconds of the child process
# (user + system), which a loaded host inflates far less than the wall time. With
# `--repeats N` it measures N such pairs, each with a new empty cache, and reports their medians
# (one pair's ratio moved from 5.7 to 8.8 on a quiet host within an hour). Run:
# `python benchmarks/cold_start.py [--deck DECK] [--repeats N] [--json FILE]`.

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEMO_DECK = ROOT / "demos" / "decks" / "sph_projectile_plate.k"


def _children_cpu() -> float:
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def timed_run(deck: Path, out: Path, cache_dir: Path) -> tuple[float, float]:
    """Wall and CPU seconds of one `fenics-sph run DECK --out OUT --no-progress` (new process)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    cmd = [
        sys.executable, "-m", "fenics_sph.cli",
        "run", str(deck), "--out", str(out), "--no-progress",
    ]  # fmt: skip
    cpu = _children_cpu()
    tic = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - tic, _children_cpu() - cpu


def measure(deck: Path) -> tuple[tuple[float, float], tuple[float, float]]:
    """Cold and warm (wall, CPU) seconds of the run of ``deck`` (one empty cache, two processes)."""
    with tempfile.TemporaryDirectory(prefix="fenics_sph_cold_") as tmp:
        cache = Path(tmp) / "numba_cache"
        cache.mkdir()
        cold = timed_run(deck, Path(tmp) / "out_cold", cache)
        warm = timed_run(deck, Path(tmp) / "out_warm", cache)
    return cold, warm


def main(argv: list[str] | None = None) -> None:
    """Measure, print and optionally write the figures."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--deck", type=Path, default=DEMO_DECK)
    parser.add_argument("--repeats", type=int, default=1, help="cold/warm pairs (medians)")
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats: at least 1 pair, got {args.repeats}")
    pairs = []
    for k in range(args.repeats):
        (cold, cold_cpu), (warm, warm_cpu) = measure(args.deck)
        pairs.append((cold, warm, cold_cpu, warm_cpu))
        if args.repeats > 1:
            print(f"pair {k + 1}: cold {cold:.1f} s, warm {warm:.1f} s, ratio {cold / warm:.1f}"
                  f" (CPU {cold_cpu:.1f} / {warm_cpu:.1f} s)")  # fmt: skip
    ratios = [c / w for c, w, _, _ in pairs]
    ratios_cpu = [c / w for _, _, c, w in pairs]
    cold, warm, cold_cpu, warm_cpu = (statistics.median(col) for col in zip(*pairs, strict=True))
    ratio, ratio_cpu = statistics.median(ratios), statistics.median(ratios_cpu)
    load = os.getloadavg()[0]
    what = f"median of {args.repeats} pairs, " if args.repeats > 1 else ""
    print(f"cold {cold:.1f} s, warm {warm:.1f} s, ratio {ratio:.1f} ({what}{args.deck.name})")
    print(f"CPU: cold {cold_cpu:.1f} s, warm {warm_cpu:.1f} s, ratio {ratio_cpu:.1f}"
          f" (load average {load:.2f})")  # fmt: skip
    if args.repeats > 1:
        print(f"ratio over the pairs: {min(ratios):.1f} to {max(ratios):.1f}")
    if args.json:
        from fenics_sph.io.summary import write_figures

        write_figures(
            args.json,
            {
                "cold_seconds": (cold, "s"),
                "warm_seconds": (warm, "s"),
                "ratio": (ratio, "cold/warm"),
                "ratio_min": (min(ratios), "cold/warm"),
                "ratio_max": (max(ratios), "cold/warm"),
                "cold_cpu_seconds": (cold_cpu, "s"),
                "warm_cpu_seconds": (warm_cpu, "s"),
                "ratio_cpu": (ratio_cpu, "cold/warm"),
            },
            load_average=load,
            deck=args.deck.name,
            repeats=args.repeats,
            numba_num_threads=os.environ.get("NUMBA_NUM_THREADS", "default"),
        )


if __name__ == "__main__":
    main()
