"""The ``fenics-sph`` command: run an LS-DYNA keyword deck (SPH and solid parts), or describe it.

::

    fenics-sph run deck.k [--out DIR] [--end-time T] [--strict] [--no-progress] [--json FILE]
                          [--restart [CHECKPOINT]] [--checkpoint-every N|T]
    fenics-sph info deck.k [--strict] [--json FILE]
    fenics-sph --version

``run`` works under ``mpiexec -n N`` too (the SPH particles are distributed over the ranks,
DOLFINx distributes the solid and shell parts, rank 0 prints and writes the tables). A deck
that cannot be read or simulated prints its ``file:line: *KEYWORD: ...`` message and exits
with code 2; a run that goes unstable exits with code 3; a run stopped by SIGINT or SIGTERM
writes its final state and a checkpoint and exits with 130 or 143 (on every rank).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from mpi4py import MPI

from fenics_sph import __version__

__all__ = ["EXIT_DECK_ERROR", "EXIT_UNSTABLE", "check_arguments", "main"]

# OpenMP waits: the package's bounded spin (GOMP_SPINCOUNT, see fenics_sph/__init__.py), not
# the passive waits this module used to set against OMP_WAIT_POLICY=active's endless spin (which
# made threaded runs 10x slower on a busy 2-core host). The shipped deck on 2 threads: 2.7-3.0 s
# bounded against 3.6-3.8 s passive on a quiet host, 4.7-5.6 s against 5.1-5.3 s beside two
# busy processes.

#: Exit code of a deck that cannot be read or simulated (argparse's usage errors use 2 too).
EXIT_DECK_ERROR = 2
#: Exit code of a run stopped by an instability.
EXIT_UNSTABLE = 3


def _say(comm: MPI.Comm, *text: str, file: Any = None) -> None:
    if comm.rank == 0:
        print(*text, file=file or sys.stdout, flush=True)


def _read(path: str, strict: bool) -> Any:
    """The deck; the reader's warning about skipped keywords is listed by ``info`` instead."""
    from fenics_sph.keyword import read_deck
    from fenics_sph.keyword.errors import UnsupportedKeywordWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnsupportedKeywordWarning)
        return read_deck(path, strict=strict)


def _threads_per_rank(comm: MPI.Comm) -> int:
    """Share the cores between ranks (one Numba thread a rank unless the user chose)."""
    import numba

    if comm.size > 1 and "NUMBA_NUM_THREADS" not in os.environ:
        numba.set_num_threads(max(1, numba.get_num_threads() // comm.size))
    return int(numba.get_num_threads())


def _write_json(comm: MPI.Comm, path: str | None, data: dict[str, Any]) -> None:
    if path is None or comm.rank != 0:
        return
    p = Path(path)
    if p.parent != Path():
        p.parent.mkdir(parents=True, exist_ok=True)

    def clean(x: Any) -> Any:
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {str(k): clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        return x

    p.write_text(json.dumps(clean(data), indent=2, sort_keys=True) + "\n")


def _info(args: argparse.Namespace, comm: MPI.Comm) -> int:
    from fenics_sph.deck.build import build_simulation, mesh_report, mesh_summary

    deck = _read(args.deck, args.strict)
    mesh = mesh_summary(deck)
    if mesh is not None:  # an include file: describe it, it cannot be built alone
        _say(comm, mesh_report(deck, mesh))
        _write_json(comm, args.json, {"mesh_only": mesh, "warnings": list(deck.warnings)})
        return 0
    _, info = build_simulation(deck, comm=comm, strict=args.strict, end_time=args.end_time)
    _say(comm, info.report())
    _write_json(comm, args.json, {"info": info.to_dict()})
    return 0


def _run(args: argparse.Namespace, comm: MPI.Comm) -> int:
    from fenics_sph.deck.build import build_simulation
    from fenics_sph.errors import InstabilityError

    threads = _threads_per_rank(comm)
    deck = _read(args.deck, args.strict)
    out = Path(args.out) if args.out else Path(f"{Path(args.deck).stem}_out")
    restart = _restart_file(args, out, comm)
    from fenics_sph.simulation import _SlowStartNotice

    # the build compiles too (the materials' functions, the element lanes): the same one line
    notice = _SlowStartNotice() if not args.no_progress and comm.rank == 0 else None
    try:
        sim, info = build_simulation(
            deck, comm=comm, output_dir=out, end_time=args.end_time, strict=args.strict,
            progress=not args.no_progress,
        )  # fmt: skip
    finally:
        if notice is not None:
            notice.cancel()
    _setup_checkpoints(sim, deck, args, comm)
    if restart is not None:
        from fenics_sph.io.checkpoint import CheckpointError

        try:
            sim.restart(restart)
        except CheckpointError as err:
            _say(comm, f"fenics-sph: cannot restart: {err}", file=sys.stderr)
            return EXIT_DECK_ERROR
        _say(comm, f"restart from {restart}: t = {sim.t:.6g}, step {sim.step_count}")
    elif comm.rank == 0 and (out / "fenics_sph_manifest.json").is_file():
        from fenics_sph.io.checkpoint import read_manifest

        n_old = len(read_manifest(out).get("files", []))
        _say(comm, f"{out}: removing the {n_old} files of the earlier run there (its manifest "
                   "lists them; --restart would continue it)")  # fmt: skip
    _say(
        comm,
        f"{info.deck}: {info.n_particles} SPH particles in {len(info.parts)} part(s), "
        f"{info.n_elements} FE elements in {len(info.fe_parts)} part(s) ("
        + (", ".join(f"{q.kind} {q.pid}" for q in info.fe_parts) or "none")
        + "), "
        f"{len(info.contacts)} contact(s), {info.dim}D, end time {info.end_time:g}, first dt "
        f"{info.dt_estimate:.4g} ({comm.size} rank(s) x {threads} thread(s))",
    )
    for issue in info.not_simulated:
        _say(comm, f"not simulated: {issue}")
    for text in info.warnings + info.formulation_warnings:
        _say(comm, f"warning: {text}")
    if restart is not None and not info.end_time > sim.t:
        _say(comm, f"fenics-sph: the checkpoint is at t = {sim.t:.6g}, past the end time "
                   f"{info.end_time:g}: give a later --end-time", file=sys.stderr)  # fmt: skip
        return EXIT_DECK_ERROR
    try:
        res = sim.run(info.end_time, max_steps=info.max_steps)
    except InstabilityError as err:
        _say(comm, f"fenics-sph: unstable: {err}", file=sys.stderr)
        return EXIT_UNSTABLE
    if res.stopped_by is not None:
        import signal

        name = signal.Signals(res.stopped_by).name
        _say(comm, f"fenics-sph: stopped by {name} at t = {res.time:.6g} (step {res.steps}); "
                   f"final state, histories and checkpoint {res.checkpoint} written in {out} "
                   "(--restart continues)", file=sys.stderr)  # fmt: skip
        return 128 + int(res.stopped_by)
    e = res.energies
    eroded = e.get("eroded_internal", 0.0) + e.get("eroded_kinetic", 0.0)
    eroded_text = (f", eroded internal {e['eroded_internal']:.6g}, eroded kinetic "
                   f"{e['eroded_kinetic']:.6g}" if eroded else "")  # fmt: skip
    _say(
        comm,
        f"done: t = {res.time:.6g} in {res.steps} steps ({res.wall_seconds:.1f} s), energy "
        f"ratio {e['energy_ratio']:.4f} (kinetic {e['kinetic']:.6g}, internal "
        f"{e['internal']:.6g}, hourglass {e['hourglass']:.6g}, contact {e['contact']:.6g}, "
        f"rigid wall {e['wall']:.6g}{eroded_text})",
    )
    labels = {
        "particles_sph_pvd": "ParaView series",
        "glstat": "energies (glstat)",
        "energies_png": "energy plot",
        "particles_final": "final particle states",
        "nodes_final": "final FE node states",
        "matsum": "per-part energies and momenta (matsum)",
        "simulation_pvd": "ParaView series of all parts",
    }
    for key, path in res.files.items():
        _say(comm, f"  {labels.get(key, key)}: {path}")
    figures = {
        "end_time": (res.time, "deck time unit"),
        "steps": (float(res.steps), ""),
        "energy_ratio": (e["energy_ratio"], ""),
        "kinetic_energy": (e["kinetic"], "deck energy unit"),
        "internal_energy": (e["internal"], "deck energy unit"),
        "hourglass_energy": (e["hourglass"], "deck energy unit"),
        "contact_energy": (e["contact"], "deck energy unit"),
        "wall_seconds": (res.wall_seconds, "s"),
    }
    _write_json(
        comm,
        args.json,
        {
            "figures": {k: {"value": v, "unit": u} for k, (v, u) in figures.items()},
            "info": info.to_dict(),
            "run": {
                "time": res.time, "steps": res.steps, "dt": res.dt, "energies": res.energies,
                "wall_seconds": res.wall_seconds, "files": res.files, "ranks": comm.size,
                "threads": threads,
            },
        },
    )  # fmt: skip
    return 0


def _writable_target(path: Path, *, directory: bool) -> str | None:
    """Why ``path`` cannot be written (as a folder or as a file), or None if it can.

    Checks what exists: the path itself, then the nearest existing parent, which must be a
    writable folder (the missing ones are created).
    """
    if path.exists():
        if directory and not path.is_dir():
            return "exists and is not a folder"
        if not directory and path.is_dir():
            return "is a folder, not a file"
        if not os.access(path, os.W_OK | (os.X_OK if directory else 0)):
            return "is not writable"
        return None
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        return f"cannot be created: {parent} is not a folder"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"cannot be created: {parent} is not writable"
    return None


def check_arguments(args: argparse.Namespace) -> str | None:
    """What is wrong with the command line, checked before any deck is read, or None.

    ``--end-time`` must be a number > 0 (``inf`` only for a deck with a step limit, ENDCYC,
    which the builder checks); ``--out`` a folder that exists and is writable or can be created
    (not an existing file); ``--json`` a file that can be written.

    Returns:
        A one-line message naming the option, or None.
    """
    end = getattr(args, "end_time", None)
    if end is not None and not end > 0.0:
        return f"--end-time must be a time > 0, got {end:g}"
    out = getattr(args, "out", None)
    if out is not None:
        why = _writable_target(Path(out), directory=True)
        if why:
            return f"--out {out}: {why}"
    if getattr(args, "json", None) is not None:
        why = _writable_target(Path(args.json), directory=False)
        if why:
            return f"--json {args.json}: {why}"
    return None


def _restart_file(args: argparse.Namespace, out: Path, comm: MPI.Comm) -> Path | None:
    """The checkpoint ``--restart`` names (or the newest in ``out``); None without it."""
    if args.restart is None:
        return None
    from fenics_sph.io.checkpoint import CheckpointError, latest

    if args.restart != "":
        return Path(args.restart)
    found = comm.bcast(latest(out) if comm.rank == 0 else None, root=0)
    if found is None:
        raise CheckpointError(f"--restart: no checkpoint_*.npz in {out}")
    return found


def _checkpoint_every(text: str) -> tuple[int, float]:
    """``--checkpoint-every``: an integer is a step count, a number with '.' or 'e' a time."""
    try:
        if text.strip().lstrip("+").isdigit():
            steps = int(text)
            if steps > 0:
                return steps, 0.0
        else:
            dt = float(text)
            if dt > 0.0 and math.isfinite(dt):
                return 0, dt
    except ValueError:
        pass
    raise argparse.ArgumentTypeError(
        f"must be a step count (an integer > 0) or a time (> 0, with '.' or 'e'), got {text!r}"
    )


def _setup_checkpoints(sim: Any, deck: Any, args: argparse.Namespace, comm: MPI.Comm) -> None:
    """The deck's hash and the checkpoint intervals (``--checkpoint-every``, D3DUMP CYCL)."""
    import dataclasses

    from fenics_sph.io.checkpoint import sha256_file

    sim.source_sha256 = comm.bcast(sha256_file(args.deck) if comm.rank == 0 else None, root=0)
    sim.source_name = Path(args.deck).name
    steps, dt = 0, 0.0
    dump = getattr(deck, "d3dump", None)
    if dump is not None and dump.cycl > 0:
        steps = max(1, round(dump.cycl))
    if args.checkpoint_every is not None:
        steps, dt = args.checkpoint_every
    if sim.output is not None:
        sim.output = dataclasses.replace(sim.output, checkpoint_steps=steps, checkpoint_dt=dt)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fenics-sph",
        description="Run an LS-DYNA keyword deck (SPH and solid parts) with fenics_sph.",
    )
    parser.add_argument("--version", action="version", version=f"fenics-sph {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a deck")
    run.add_argument("deck", help="LS-DYNA keyword deck (.k)")
    run.add_argument(
        "--out", default=None,
        help="output directory (default: <deck>_out); the run lists its files in "
             "DIR/fenics_sph_manifest.json, and a new run into DIR first removes the files an "
             "earlier manifest lists (and nothing else)",
    )  # fmt: skip
    run.add_argument(
        "--restart", nargs="?", const="", default=None, metavar="CHECKPOINT",
        help="continue from CHECKPOINT (default: the newest DIR/checkpoint_*.npz); the output "
             "series in DIR are continued, --end-time may change",
    )  # fmt: skip
    run.add_argument(
        "--checkpoint-every", type=_checkpoint_every, default=None, metavar="N|T",
        help="write a checkpoint every N steps (an integer) or every T time (with '.' or 'e'); "
             "default: *DATABASE_BINARY_D3DUMP CYCL; one is always written at the end and when "
             "SIGINT/SIGTERM stops the run (exit code 130/143)",
    )  # fmt: skip
    run.add_argument("--end-time", type=float, default=None, help="end time (default: ENDTIM)")
    run.add_argument("--strict", action="store_true",
                     help="refuse decks with anything that is not simulated")  # fmt: skip
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--json", default=None, help="write the run's figures as JSON")
    info = sub.add_parser("info", help="describe what a deck would run")
    info.add_argument("deck", help="LS-DYNA keyword deck (.k)")
    info.add_argument("--strict", action="store_true", help="as for run")
    info.add_argument("--end-time", type=float, default=None,
                      help="as for run (a deck without ENDTIM needs one)")  # fmt: skip
    info.add_argument("--json", default=None, help="write the description as JSON")
    return parser


_COMMANDS: dict[str, Callable[[argparse.Namespace, MPI.Comm], int]] = {
    "info": _info,
    "run": _run,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``fenics-sph``; returns the exit code.

    Args:
        argv: The arguments (default: ``sys.argv[1:]``).
    """
    from fenics_sph.io.checkpoint import CheckpointError
    from fenics_sph.keyword.errors import KeywordError

    args = _parser().parse_args(argv)
    comm = MPI.COMM_WORLD
    problem = comm.bcast(check_arguments(args) if comm.rank == 0 else None, root=0)
    if problem is not None:
        _say(comm, f"fenics-sph: {problem}", file=sys.stderr)
        return EXIT_DECK_ERROR
    try:
        return _COMMANDS[args.command](args, comm)
    except (KeywordError, CheckpointError) as err:
        _say(comm, f"fenics-sph: {err}", file=sys.stderr)
        return EXIT_DECK_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
