# # Benchmark: a first run (cold Numba cache) against the same run with a warm cache
#
# Runs `fenics-sph run` of the deck `make demo` runs twice in fresh processes, both with
# `NUMBA_CACHE_DIR` pointing at one new empty folder: the first process compiles every kernel
# it calls (what a new user waits for), the second loads them from that cache. Prints the cold
# and warm wall seconds and their ratio. Run:
# `python benchmarks/cold_start.py [--deck DECK] [--json FILE]`.

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEMO_DECK = ROOT / "demos" / "decks" / "sph_projectile_plate.k"


def timed_run(deck: Path, out: Path, cache_dir: Path) -> float:
    """Wall seconds of one `fenics-sph run DECK --out OUT --no-progress` in a new process."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    cmd = [
        sys.executable, "-m", "fenics_sph.cli",
        "run", str(deck), "--out", str(out), "--no-progress",
    ]  # fmt: skip
    tic = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - tic


def measure(deck: Path) -> tuple[float, float]:
    """Cold and warm wall seconds of the run of ``deck`` (one empty cache, two processes)."""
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
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args(argv)
    cold, warm = measure(args.deck)
    ratio = cold / warm
    print(f"cold {cold:.1f} s, warm {warm:.1f} s, ratio {ratio:.1f} ({args.deck.name})")
    if args.json:
        from fenics_sph.io.summary import write_figures

        write_figures(
            args.json,
            {
                "cold_seconds": (cold, "s"),
                "warm_seconds": (warm, "s"),
                "ratio": (ratio, "cold/warm"),
            },
            deck=args.deck.name,
            numba_num_threads=os.environ.get("NUMBA_NUM_THREADS", "default"),
        )


if __name__ == "__main__":
    main()
