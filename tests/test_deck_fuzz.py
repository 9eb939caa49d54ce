"""Fuzzing the deck reader and builder: mutated real decks give a simulation or a located error.

Beyond :mod:`test_keyword_fuzz` (character edits of data lines, read only), each deck of
``tests/data/decks`` and ``demos/decks`` (and the FE Taylor bar mesh with a head of part,
section and material, so that its mutations reach the solid builder) is mutated at four levels
and then read *and* built (:func:`~fenics_sph.deck.build.build_simulation` with an end
time, no step taken):

- bytes: any byte value (NUL, form feed, 0x85, UTF-16 halves, ...) flipped, inserted or deleted
  anywhere, and the file cut at a random byte;
- structure: keyword blocks dropped, duplicated or swapped, ``*END`` removed;
- references: an id field (the first field of a card, the PID of an element) changed by one
  digit;
- physical values: a field set to 0, a negative, a huge or a tiny number, ``nan`` text or a
  number cut mid-way.

A matrix of single-field edits (every 10-column field of the control, part and material cards
of three buildable decks set to 0 and to -1, 560 decks) adds the values a user mistypes.

The outcome must be a built simulation or a :class:`KeywordError`; an error that names a line
(every error of a mutated card) gives it as ``file:line:``. The random generator is seeded, so
the decks are the same on every run.
"""

from __future__ import annotations

import random
import re
import warnings
from collections.abc import Callable
from pathlib import Path

from mpi4py import MPI

import pytest

from fenics_sph.deck.build import build_simulation
from fenics_sph.keyword import KeywordError, parse_deck

DECKS = Path(__file__).parent / "data" / "decks"
DEMO_DECKS = Path(__file__).parents[1] / "demos" / "decks"

#: A head that makes the FE Taylor bar mesh (a mesh-only include file) a deck that builds, so
#: that mutations of the mesh reach the solid builder (copper, mm, ms, g).
_FE_HEAD = """*KEYWORD
*CONTROL_TERMINATION
      0.08
*PART
copper bar
         1         1         1
*SECTION_SOLID
         1         1
*MAT_PLASTIC_KINEMATIC
         1   8.96e-3  117000.0      0.35     400.0     100.0       1.0
*INITIAL_VELOCITY_GENERATION
         1         2
       0.0       0.0    -227.0
"""


def _fe_taylor_bar() -> str:
    mesh = (DECKS / "taylor_bar_fe_mesh_pydyna.k").read_text(encoding="latin-1")
    body = [ln for ln in mesh.split("\n") if ln.strip().upper() not in ("*KEYWORD", "*END")]
    return _FE_HEAD + "\n".join(body).rstrip("\n") + "\n*END\n"


#: deck -> (its path, its text, mutated decks made from it, whether it builds unmutated). The
#: decks that build get most of the budget (their mutations reach the builder); the reader's
#: test decks that stop at a deliberate error, or hold no elements, get fewer; the large decks
#: cost 0.2-1 s each to read and build.
SEEDS: dict[str, tuple[Path, Callable[[], str], int, bool]] = {
    name: (path, lambda path=path: path.read_text(encoding="latin-1"), count, builds)
    for name, path, count, builds in (
        ("lasso_sph_test_2d.k", DECKS / "lasso_sph_test_2d.k", 1200, True),
        ("format_traps.k", DECKS / "format_traps.k", 800, True),
        ("long_format.k", DECKS / "long_format.k", 500, True),
        ("pydyna_isph_generated.k", DECKS / "pydyna_isph_generated.k", 300, False),
        ("solids_shells.k", DECKS / "solids_shells.k", 300, False),
        ("include_main.k", DECKS / "include_main.k", 150, False),
        ("plus_suffix.k", DECKS / "plus_suffix.k", 80, False),
        ("eos_tabulated.k", DECKS / "eos_tabulated.k", 80, False),
        ("include_bad.k", DECKS / "include_bad.k", 30, False),
        ("taylor_bar_sph_lstc.k", DECKS / "taylor_bar_sph_lstc.k", 120, True),
        ("taylor_bar_fe_mesh_pydyna.k", DECKS / "taylor_bar_fe_mesh_pydyna.k", 30, False),
        ("bird_strike_composite_wing.k", DECKS / "bird_strike_composite_wing.k", 12, True),
        ("sph_projectile_plate.k", DEMO_DECKS / "sph_projectile_plate.k", 30, True),
        ("fracture_bar.k", DECKS / "fracture_bar.k", 120, True),
        ("fracture_shell_strip.k", DECKS / "fracture_shell_strip.k", 40, True),
    )
}
SEEDS["fe_taylor_bar (mesh + head)"] = (DECKS / "fe_taylor_bar.k", _fe_taylor_bar, 250, True)

#: The errors about a whole file, which have no line to give; every other error must have one.
_WHOLE_FILE = (
    "the file is empty",
    "the file is UTF-16 encoded",
    "no keyword line",
    "no *ELEMENT_SPH particles, *ELEMENT_SOLID or *ELEMENT_SHELL elements",
    "the deck defines no *PART",
    "no part can be simulated",  # (it lists each part's reason with its file:line)
)

_VALUES = ("0", "-1", "-1e30", "1e30", "1e-30", "nan", "-0.5", "1.092735e-0", "inf", "1e400")
_LOCATED = re.compile(r"^[^\n]*:\d+: ")


def _blocks(lines: list[str]) -> list[tuple[int, int]]:
    """(start, stop) line ranges of the keyword blocks."""
    starts = [i for i, ln in enumerate(lines) if ln.startswith("*")]
    if not starts:
        return []
    return list(zip(starts, [*starts[1:], len(lines)], strict=True))


def _data_lines(lines: list[str]) -> list[int]:
    return [i for i, ln in enumerate(lines) if ln.strip() and not ln.startswith(("*", "$"))]


def _field_edit(line: str, rng: random.Random, value: str) -> str:
    if "," in line:
        parts = line.split(",")
        parts[rng.randrange(len(parts))] = value
        return ",".join(parts)
    width = rng.choice((8, 10, 16, 20))
    k = rng.randrange(max(1, min(8, len(line) // width + 1)))
    return (
        line[: k * width].ljust(k * width) + value.rjust(width)[-width:] + line[(k + 1) * width :]
    )


def _mutate_text(text: str, rng: random.Random) -> str:
    kind = rng.choice(("byte", "cut", "block", "end", "reference", "value", "value", "reference"))
    if kind == "byte":
        data = bytearray(text.encode("latin-1"))
        for _ in range(rng.randint(1, 4)):
            pos = rng.randrange(len(data) + 1)
            byte = rng.choice(
                (0, 9, 10, 11, 12, 13, 0x1C, 0x1E, 0x85, 0xFF, 0xFE, rng.randrange(256))
            )
            op = rng.randrange(3)
            if op == 0 and pos < len(data):
                data[pos] = byte
            elif op == 1:
                data.insert(pos, byte)
            elif pos < len(data):
                del data[pos]
        return data.decode("latin-1")
    if kind == "cut":
        return text[: rng.randrange(len(text) + 1)]
    lines = text.split("\n")
    if kind == "end":
        return "\n".join(ln for ln in lines if not ln.upper().startswith("*END"))
    if kind == "block":
        blocks = _blocks(lines)
        if len(blocks) < 2:
            return text
        a, b = rng.sample(blocks, 2)
        op = rng.randrange(3)
        if op == 0:
            out = lines[: a[0]] + lines[a[1] :]
        elif op == 1:
            out = lines[: a[1]] + lines[a[0] : a[1]] + lines[a[1] :]
        else:
            (a, b) = sorted((a, b))
            out = lines[: a[0]] + lines[b[0] : b[1]] + lines[a[1] : b[0]] + lines[a[0] : a[1]]
            out += lines[b[1] :]
        return "\n".join(out)
    data = _data_lines(lines)
    if not data:
        return text
    i = rng.choice(data)
    line = lines[i]
    if kind == "reference":
        digits = [k for k, c in enumerate(line[:20]) if c.isdigit()]
        if digits:
            k = rng.choice(digits)
            line = line[:k] + rng.choice("0123456789") + line[k + 1 :]
    else:
        line = _field_edit(line, rng, rng.choice(_VALUES))
    lines[i] = line
    return "\n".join(lines)


def _check(text: str, source: str) -> str:
    """Read and build one deck: ``"built"``, or ``"error"`` for a located KeywordError."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            deck = parse_deck(text, source=source)
            build_simulation(deck, comm=MPI.COMM_SELF, end_time=1e-6)
        except KeywordError as err:
            if err.line is not None:
                assert _LOCATED.match(str(err)), str(err)
            else:
                assert err.what.startswith(_WHOLE_FILE), f"no line: {err}"
            return "error"
    return "built"


def mutated_decks(name: str, count: int, seed: int = 16) -> list[str]:
    """``count`` mutated versions of seed deck ``name`` (1-4 mutations each), reproducibly."""
    text = SEEDS[name][1]()
    rng = random.Random(f"{seed}:{name}")
    out = []
    for _ in range(count):
        t = text
        for _ in range(rng.randint(1, 4)):
            t = _mutate_text(t, rng)
        out.append(t)
    return out


def test_the_fuzzer_makes_at_least_2000_decks_from_every_vendored_deck():
    vendored = {p.name for p in [*DECKS.glob("*.k"), *DEMO_DECKS.glob("*.k")]}
    assert vendored <= set(SEEDS)
    assert sum(count for _, _, count, _ in SEEDS.values()) >= 2000


@pytest.mark.serial
@pytest.mark.timeout(300)
@pytest.mark.parametrize("name", sorted(SEEDS))
def test_mutated_decks_build_or_fail_located(name):
    path, _, count, builds = SEEDS[name]
    outcomes = {"built": 0, "error": 0}
    for k, text in enumerate(mutated_decks(name, count)):
        try:
            outcomes[_check(text, str(path))] += 1
        except AssertionError as err:
            raise AssertionError(f"deck {k} of {name}: {err}") from err
        except Exception as err:
            raise AssertionError(f"deck {k} of {name}: {type(err).__name__}: {err}") from err
    assert sum(outcomes.values()) == count
    if builds:  # mutations of a deck that builds reach the builder: some still build
        assert outcomes["built"] >= count // 10, outcomes


def single_field_edits(text: str) -> list[str]:
    """The deck with each 10-column field of its control, part and material cards (not the
    node and element tables, not long-format or comma cards) set to 0 and to -1, one at a time.
    """
    lines = text.split("\n")
    out = []
    keyword = ""
    for i, line in enumerate(lines):
        if line.startswith("*"):
            keyword = line.upper()
            continue
        if (
            not line.strip()
            or line.startswith("$")
            or "," in line
            or keyword.startswith(("*NODE", "*ELEMENT", "*TITLE", "*KEYWORD"))
            or keyword.endswith("+")
        ):
            continue
        for k in range(0, min(len(line), 80), 10):
            for value in ("0", "-1"):
                edited = line[:k].ljust(k) + value.rjust(10) + line[k + 10 :]
                out.append("\n".join([*lines[:i], edited, *lines[i + 1 :]]))
    return out


@pytest.mark.serial
@pytest.mark.timeout(300)
@pytest.mark.parametrize(
    "name", ["lasso_sph_test_2d.k", "format_traps.k", "fe_taylor_bar (mesh + head)"]
)
def test_every_field_set_to_zero_or_negative_builds_or_fails_located(name):
    path, text, _, _ = SEEDS[name]
    decks = single_field_edits(text())
    assert len(decks) > 30
    for k, deck in enumerate(decks):
        try:
            _check(deck, str(path))
        except AssertionError as err:
            raise AssertionError(f"edit {k} of {name}: {err}") from err
        except Exception as err:
            raise AssertionError(f"edit {k} of {name}: {type(err).__name__}: {err}") from err


@pytest.mark.timeout(300)
@pytest.mark.parametrize(
    ("name", "count"), [("lasso_sph_test_2d.k", 60), ("fe_taylor_bar (mesh + head)", 30)]
)
def test_mutated_decks_fail_alike_on_every_rank(name, count):
    """Under ``mpiexec`` every rank builds or raises the same message: no rank is left waiting
    in a collective while another raises (the distributed parts are built here)."""
    comm = MPI.COMM_WORLD
    path = SEEDS[name][0]
    for k, text in enumerate(mutated_decks(name, count, seed=17)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                build_simulation(parse_deck(text, source=str(path)), comm=comm, end_time=1e-6)
                out = "built"
            except KeywordError as err:
                out = str(err)
        outs = comm.allgather(out)
        assert outs == [out] * comm.size, f"deck {k} of {name}: {outs}"
