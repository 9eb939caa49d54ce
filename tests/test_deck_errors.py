"""Decks that fail safely: every mistake a located message, nothing silent (issue 16).

Each test gives a deck one mistake a user makes (an undefined id, a value outside the manual's
domain, a cut file, a file that is not a deck) and asserts the exact message, or its exact
``file:line: *KEYWORD: field NAME:`` prefix, that the reader or the builder gives.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

from mpi4py import MPI

import pytest

from fenics_sph.cli import check_arguments, main
from fenics_sph.deck.build import build_simulation
from fenics_sph.errors import InstabilityError
from fenics_sph.fem import HourglassType
from fenics_sph.keyword import KeywordError, parse_deck, read_deck
from fenics_sph.keyword.errors import TruncatedDeckWarning, UnresolvedReferenceWarning
from fenics_sph.keyword.lexer import split_lines

DECKS = Path(__file__).parent / "data" / "decks"
RANK0 = MPI.COMM_WORLD.rank == 0


def _deck(*, solid: bool = False, extra: str = "", sph_nodes: str | None = None) -> str:
    """A small deck: 8 SPH particles (part 2 'ball', unit spacing), optionally one brick."""
    nodes = sph_nodes or "".join(
        f"{k + 1:8d}{float(k & 1):16.1f}{float(k >> 1 & 1):16.1f}{float(k >> 2):16.1f}\n"
        for k in range(8)
    )
    text = (
        "*KEYWORD\n"
        "*CONTROL_TERMINATION\n"
        "     0.001\n"
        "*MAT_ELASTIC\n"
        "         1    7.8e-9    2.1e+5       0.3\n"
        "*SECTION_SPH\n"
        "         1\n"
        "*PART\n"
        "ball\n"
        "         2         1         1\n"
        "*NODE\n" + nodes + "*ELEMENT_SPH\n"
        + "".join(f"{k + 1:8d}       2          7.8e-9\n" for k in range(8))
    )  # fmt: skip
    if solid:
        corners = [(0, 0), (1, 0), (1, 1), (0, 1)]
        text += "*NODE\n" + "".join(
            f"{11 + 4 * z + k:8d}{float(x):16.1f}{float(y):16.1f}{5.0 + z:16.1f}\n"
            for z in (0, 1)
            for k, (x, y) in enumerate(corners)
        )
        text += (
            "*SECTION_SOLID\n"
            "         3         1\n"
            "*PART\n"
            "brick\n"
            "         3         3         1\n"
            "*ELEMENT_SOLID\n"
            "     360       3      11      12      13      14      15      16      17      18\n"
        )
    return text + extra + "*END\n"


def _line_of(text: str, piece: str) -> int:
    """1-based line of the first line holding ``piece``."""
    return next(i for i, ln in enumerate(split_lines(text), start=1) if piece in ln)


def _build(text: str, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        deck = parse_deck(text, source="t.k")
        return build_simulation(deck, comm=MPI.COMM_WORLD, **kw)


def _error(text: str, **kw) -> str:
    with pytest.raises(KeywordError) as info:
        _build(text, **kw)
    return str(info.value)


def test_the_base_deck_builds():
    _, info = _build(_deck(solid=True))
    assert info.n_particles == 8 and info.total_mass == pytest.approx(8 * 7.8e-9, rel=1e-12)
    assert info.n_elements == 1 and not info.warnings


# --------------------------------------------------------------------------- undefined references


def test_a_particle_of_an_undefined_part_is_located_even_when_the_reader_lets_it_through():
    # an unsupported keyword may define ids: the reader only warns, the builder must locate it
    text = _deck(extra="*CONTROL_OUTPUT\n         1\n").replace(
        "       5       2          7.8e-9", "       5       7          7.8e-9"
    )
    line = _line_of(text, "       5       7 ")
    assert _error(text) == (
        f"t.k:{line}: *ELEMENT_SPH: field PID: part 7 is not defined (no *PART with PID 7; the "
        "deck defines [2])"
    )


def test_a_misspelt_part_keyword_is_located():
    text = _deck(solid=True).replace("*PART\nbrick", "*PRAT\nbrick")
    line = _line_of(text, "     360       3")
    assert _error(text).startswith(f"t.k:{line}: *ELEMENT_SOLID: field PID: part 3 is not defined")
    # without any *PART the deck is a mesh: it says so
    assert _error(_deck().replace("*PART\n", "*PRAT\n")).startswith(
        "t.k: the deck defines no *PART: it holds only a mesh (8 node(s), 8 particle(s))"
    )


def test_the_fe_mesh_only_deck_says_it_cannot_run_alone(capsys):
    mesh = DECKS / "taylor_bar_fe_mesh_pydyna.k"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        deck = read_deck(mesh)
    with pytest.raises(KeywordError) as info:
        build_simulation(deck, comm=MPI.COMM_WORLD, end_time=1e-3)
    assert str(info.value) == (
        f"{mesh}: the deck defines no *PART: it holds only a mesh (1122 node(s), 768 solid(s)) "
        "and cannot run alone; *INCLUDE it from a deck that defines the parts, sections and "
        "materials (fenics-sph info describes it)"
    )
    with pytest.warns(UnresolvedReferenceWarning):  # the parts its elements name
        assert main(["run", str(mesh), "--end-time", "0.001", "--out", "never"]) == 2
    with pytest.warns(UnresolvedReferenceWarning):
        assert main(["info", str(mesh)]) == 0
    out = capsys.readouterr().out
    if RANK0:
        assert "a mesh only: no *PART, so it cannot run alone" in out
        # the bounding box from the *NODE columns, read here independently of the reader
        rows = mesh.read_text().split("*NODE\n", 1)[1].split("*")[0].splitlines()
        xyz = [[float(r[8 + 16 * i : 24 + 16 * i]) for i in range(3)] for r in rows if r[:1] != "$"]
        lo = ", ".join(f"{min(p[i] for p in xyz):.6g}" for i in range(3))
        hi = ", ".join(f"{max(p[i] for p in xyz):.6g}" for i in range(3))
        assert len(xyz) == 1122
        assert f"nodes: 1122, bounding box ({lo}) .. ({hi})" in out
        assert "elements: 768 ELEMENT_SOLID hex" in out
        assert not Path("never").exists()


# --------------------------------------------------------------------------- builder errors located


def test_a_zero_ply_modulus_is_located_at_its_card():
    text = (DECKS / "bird_strike_composite_wing.k").read_text(encoding="latin-1")
    row = "         1  1.49E-09    121000      8600"
    assert row in text
    text = text.replace(row, "         1  1.49E-09         0      8600", 1)
    line = _line_of(text, "         1  1.49E-09         0")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        deck = parse_deck(text, source=str(DECKS / "bird.k"))
        with pytest.raises(KeywordError) as info:
            build_simulation(deck, comm=MPI.COMM_WORLD, end_time=1e-6)
    assert str(info.value) == (
        f"{DECKS / 'bird.k'}:{line}: *MAT_ENHANCED_COMPOSITE_DAMAGE: field EA: must be > 0, got 0.0"
    )


def test_negative_bulk_viscosity_is_a_located_reader_error():
    text = _deck(extra="*CONTROL_BULK_VISCOSITY\n      -1.5      0.06\n")
    line = _line_of(text, "      -1.5")
    assert _error(text) == (
        f"t.k:{line}: *CONTROL_BULK_VISCOSITY: field Q1: must be >= 0, got -1.5"
    )


def test_an_element_inverted_at_t0_names_the_deck_element_and_its_card():
    # nodes 17 and 18 of the top face moved below the bottom face (z 5): the hexahedron's
    # volume is -0.5 (a mirrored one, top and bottom swapped, is reoriented and runs)
    text = _deck(solid=True)
    for nid in (17, 18):
        row = next(ln for ln in text.split("\n") if ln.startswith(f"{nid:8d}"))
        text = text.replace(row, row[:40] + f"{3.0:16.1f}")
    line = _line_of(text, "     360       3")
    assert _error(text) == (
        f"t.k:{line}: *ELEMENT_SOLID: field N1: part 3 'brick': element 360 is inverted or flat "
        "at t = 0 (non-positive volume): check the order of its nodes N1.. and their coordinates"
    )


def test_a_negative_maxv_is_located_at_control_sph():
    text = _deck(extra="*CONTROL_SPH\n         1         0    1.0E20         3       150         0"
                 "       0.0      -1.0\n")  # fmt: skip
    line = _line_of(text, "      -1.0")
    assert _error(text) == f"t.k:{line}: *CONTROL_SPH: field MAXV: must be > 0, got -1.0"


def test_physics_constructor_errors_become_located_card_errors():
    # HMIN 1.5 passes the reader (> 0) but SmoothingLength takes (0, 1]: the builder's one
    # mechanism re-raises at the *SECTION_SPH card, naming the field the message names
    text = _deck().replace(
        "*SECTION_SPH\n         1\n", "*SECTION_SPH\n         1       1.2       1.5       2.0\n"
    )
    line = _line_of(text, "       1.2       1.5")
    assert _error(text) == (
        f"t.k:{line}: *SECTION_SPH: field HMIN: SmoothingLength: HMIN must be in (0, 1], got 1.5"
    )


def test_an_sph_box_of_no_volume_is_located_at_its_card():
    # YMX = YMN passes the reader's YMX >= YMN, but an SPH box must have a volume
    text = _deck(extra="*CONTROL_SPH\n         1        10\n*DEFINE_BOX\n        10      -1.0"
                 "       2.0      -1.0      -1.0      -1.0       2.0\n")  # fmt: skip
    line = _line_of(text, "        10      -1.0")
    assert _error(text).startswith(
        f"t.k:{line}: *DEFINE_BOX: field YMX: Box: upper must exceed lower in every axis"
    )


# --------------------------------------------------------------------------- truncation


def test_a_missing_end_is_a_warning_in_info_and_an_error_when_strict():
    text = _deck().removesuffix("*END\n")
    last = len(split_lines(text))
    with pytest.warns(TruncatedDeckWarning, match=rf"^t\.k:{last}: \*END: the file ends without"):
        deck = parse_deck(text, source="t.k")
    assert deck.warnings == [
        f"t.k:{last}: *END: the file ends without *END: LS-DYNA reads it to its end, but a file "
        "cut short (a copy, a quota) runs with what is left; end it with *END"
    ]
    _, info = build_simulation(deck, comm=MPI.COMM_WORLD)
    assert info.warnings == deck.warnings
    assert info.to_dict()["warnings"] == deck.warnings
    assert f"warnings (1):\n  t.k:{last}: *END: the file ends without *END" in info.report()
    with pytest.raises(KeywordError, match=rf"^t\.k:{last}: \*END: the file ends without .*"
                       r"\(strict mode\)$"):  # fmt: skip
        parse_deck(text, source="t.k", strict=True)


def test_a_number_cut_by_the_end_of_the_file_is_an_error_naming_line_and_field():
    # the particle mass 1.092735e-04 cut after "e-0": read whole it is 1e4 times too heavy
    text = _deck().removesuffix("*END\n").rstrip("\n")
    text = text.rsplit("\n", 1)[0] + "\n       8       2    1.092735e-0"
    line = len(split_lines(text))
    assert _error(text).startswith(
        f"t.k:{line}: *ELEMENT_SPH: field MASS: the file ends inside this field ('1.092735e-0', "
        "15 of its 16 columns) with no *END after it"
    )
    # the same card complete (a final end of line) reads, with a warning for the missing *END
    _, info = _build(text + "4\n")
    assert info.total_mass == pytest.approx(7 * 7.8e-9 + 1.092735e-4, rel=1e-12)


def test_line_numbers_count_only_line_feeds():
    # form feed, vertical tab, 0x1C and a cp1252 ellipsis (0x85) in comments are not line ends
    text = _deck().replace(
        "*MAT_ELASTIC\n", "$ note\x0c page\x0b tab\x1c sep\x85 more\r\n*MAT_ELASTIC\n"
    )
    text = text.replace("    2.1e+5", "   -2.1e+5")
    line = _line_of(text, "   -2.1e+5")
    assert line == 6
    assert _error(text) == f"t.k:{line}: *MAT_ELASTIC: field E: must be > 0, got -210000.0"


# --------------------------------------------------------------------------- invalid values


_TRUE_SHELL = (
    "*SECTION_SHELL\n         4         2  0.833333         3\n"
    "      -1.0       1.0       1.0       1.0\n"
)


@pytest.mark.parametrize(
    ("extra", "piece", "message"),
    [
        (_TRUE_SHELL, "      -1.0", "*SECTION_SHELL: field T1: must be >= 0, got -1.0"),
        (
            "*EOS_GRUNEISEN\n         5    3940.0      1.49       0.0       0.0      1.96\n"
            "      -1.0\n",
            "      -1.0",
            "*EOS_GRUNEISEN: field V0: must be >= 0, got -1.0",
        ),
        (
            "*EOS_GRUNEISEN\n         5    3940.0     -1.49       0.0       0.0      1.96\n",
            "     -1.49",
            "*EOS_GRUNEISEN: field S1: must be >= 0, got -1.49",
        ),
        (
            "*EOS_GRUNEISEN\n         5    3940.0      1.49       0.0       0.0     -1.96\n",
            "     -1.96",
            "*EOS_GRUNEISEN: field GAMAO: must be >= 0, got -1.96",
        ),
        (
            "*CONTROL_TIMESTEP\n   -1.0e-6       0.9\n",
            "   -1.0e-6",
            "*CONTROL_TIMESTEP: field DTINIT: must be >= 0, got -1e-06",
        ),
        (
            "*CONTROL_TERMINATION\n     0.001       -10      -0.1\n",
            "       -10",
            "*CONTROL_TERMINATION: field ENDCYC: must be >= 0, got -10",
        ),
        (
            "*CONTROL_TERMINATION\n     0.001         0       5.0\n",
            "       5.0",
            "*CONTROL_TERMINATION: field DTMIN: must be in [0, 1] (a fraction of the first step), "
            "got 5.0",
        ),
        (
            "*CONTROL_HOURGLASS\n        -1       0.1\n",
            "        -1",
            "*CONTROL_HOURGLASS: field IHQ: must be one of 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, got -1",
        ),
        (
            "*CONTROL_HOURGLASS\n         5      -0.1\n",
            "      -0.1",
            "*CONTROL_HOURGLASS: field QH: must be >= 0, got -0.1",
        ),
        (
            "*HOURGLASS\n         1        -4\n",
            "        -4",
            "*HOURGLASS: field IHQ: must be one of 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, got -4",
        ),
        (
            "*MAT_PLASTIC_KINEMATIC\n         7    7.8e-9    2.1e+5       0.3     200.0\n"
            "       0.0       0.0      -0.5\n",
            "      -0.5",
            "*MAT_PLASTIC_KINEMATIC: field FS: must be >= 0, got -0.5",
        ),
        (
            "*MAT_ELASTIC_PLASTIC_HYDRO\n         7    7.8e-9     8.0e4     200.0       0.0"
            "       0.0       0.0\n       0.0      -0.1\n\n     200.0     300.0\n",
            "      -0.1",
            "*MAT_ELASTIC_PLASTIC_HYDRO: field EPS2: must be >= 0, got -0.1",
        ),
    ],
)
def test_values_outside_the_manual_domain_are_located(extra, piece, message):
    # the first *CONTROL_TERMINATION is replaced when the case brings its own
    base = _deck(extra=extra)
    if extra.startswith("*CONTROL_TERMINATION"):
        base = base.replace("*CONTROL_TERMINATION\n     0.001\n", "", 1)
    line = _line_of(base, piece)
    with pytest.raises(KeywordError) as info:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            parse_deck(base, source="t.k")
    assert str(info.value) == f"t.k:{line}: {message}"


_BRICK = "     360       3      11      12      13      14      15      16      17      18"


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        # NID 0 read as "no node" took the coordinates of the last node
        ("       1       2          7.8e-9", "       0       2          7.8e-9",
         "*ELEMENT_SPH: field NID: must be a node id > 0, got 0"),
        (_BRICK, "       0" + _BRICK[8:], "*ELEMENT_SOLID: field EID: must be an id > 0, got 0"),
        ("      11             0.0", "      -4             0.0",
         "*NODE: field NID: must be an id > 0, got -4"),
    ],
)  # fmt: skip
def test_ids_must_be_positive(old, new, message):
    text = _deck(solid=True).replace(old, new, 1)
    line = _line_of(text, new)
    with pytest.raises(KeywordError) as info:
        parse_deck(text, source="t.k")
    assert str(info.value) == f"t.k:{line}: {message}"


def test_a_negative_ply_thickness_is_located():
    text = (DECKS / "bird_strike_composite_wing.k").read_text(encoding="latin-1")
    lines = split_lines(text)
    k = next(i for i, ln in enumerate(lines) if ln.startswith("*ELEMENT_SHELL_OFFSET_COMPOSITE"))
    ply = k + 3  # element card, offset card, then the first ply card
    old = lines[ply][10:20]
    lines[ply] = lines[ply][:10] + f"-{old.strip()}".rjust(10) + lines[ply][20:]
    with pytest.raises(KeywordError) as info:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            parse_deck("\n".join(lines) + "\n", source="b.k")
    assert str(info.value) == (
        f"b.k:{ply + 1}: *ELEMENT_SHELL_OFFSET_COMPOSITE: field THICK1: a ply's thickness must "
        "be > 0, "
        f"got -{float(old)!r}"
    )


def test_all_particles_of_a_part_at_one_point_is_located():
    nodes = "".join(f"{k + 1:8d}{1.0:16.1f}{2.0:16.1f}{3.0:16.1f}\n" for k in range(8))
    text = _deck(sph_nodes=nodes)
    line = _line_of(text, "       1       2 ")
    assert _error(text) == (
        f"t.k:{line}: *ELEMENT_SPH: field NID: all 8 particles of part 2 sit at one point "
        "(1.0, 2.0, 3.0): check *NODE (coordinates cut or in the wrong columns?)"
    )


# --------------------------------------------------------------------------- *CONTROL_SPH card 2


def test_control_sph_second_card_is_read_and_reported():
    text = _deck(extra="*CONTROL_SPH\n         1\n         0         0         0         1"
                 "         1         0         1        50\n")  # fmt: skip
    line = _line_of(text, "        50")
    _, info = _build(text)
    listed = [str(i) for i in info.not_simulated]
    ierod = (f"t.k:{line}: *CONTROL_SPH: IEROD 1 is simulated as 0: failed particles lose their "
             "deviator and tension but keep their compression (LS-DYNA zeroes it too)")  # fmt: skip
    assert ierod in listed
    assert (f"t.k:{line}: *CONTROL_SPH: IAVIS 1 is not simulated: Monaghan's artificial "
            "viscosity, alpha = Q2, beta = Q1 (IAVIS 0)") in listed  # fmt: skip
    assert any(n.startswith(f"t.k:{line}: *CONTROL_SPH: ISHOW 1 is not simulated") for n in
               info.notes)  # fmt: skip
    assert any(n.startswith(f"t.k:{line}: *CONTROL_SPH: ISYMP 50") for n in info.notes)
    # the defaults (a card of blanks or zeros) report nothing
    _, plain = _build(_deck(extra="*CONTROL_SPH\n         1\n         0\n"))
    assert not [i for i in plain.not_simulated if i.keyword == "CONTROL_SPH"]


# --------------------------------------------------------------------------- deck ids in messages


def test_an_sph_instability_names_the_deck_particle_and_part_with_its_title():
    sim, _ = _build(_deck())
    part = sim.parts[0]
    part.ps.rho[: part.n_owned] = -1.0  # a broken state on every particle
    with pytest.raises(InstabilityError) as err:
        part._check(0.5)
    assert str(err.value).startswith("t=0.5: particle 1 (part 2 'ball') has density -1")


def test_an_fe_instability_names_the_deck_eid_on_any_rank_count():
    # a second brick, EID 361, beside EID 360; its kernel flag raised on the rank that owns it
    nodes = [(19, 2.0, 0.0, 5.0), (20, 2.0, 1.0, 5.0), (21, 2.0, 0.0, 6.0), (22, 2.0, 1.0, 6.0)]
    extra = "*NODE\n" + "".join(f"{n:8d}{x:16.1f}{y:16.1f}{z:16.1f}\n" for n, x, y, z in nodes)
    extra += "*ELEMENT_SOLID\n" + "".join(
        f"{n:8d}" for n in (361, 3, 12, 19, 20, 13, 16, 21, 22, 17)
    )
    sim, _ = _build(_deck(solid=True, extra=extra + "\n"))
    brick = next(p for p in sim.parts if getattr(p, "pid", None) == 3)
    local = [k for k in range(brick.n_cells) if brick.element_id(k) == 361]
    brick._err[0] = local[0] if local else -1
    assert MPI.COMM_WORLD.allreduce(len(local)) == 1
    with pytest.raises(InstabilityError) as err:
        brick._check(0.5, [0.0])
    assert str(err.value).startswith(
        "t=0.5: part 3 'brick': element 361 has a non-positive or NaN volume/Jacobian"
    )
    assert err.value.index == 361


# --------------------------------------------------------------------------- not a deck


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "the file is empty (an LS-DYNA deck starts with *KEYWORD)"),
        (b"  \n\n", "the file is empty (an LS-DYNA deck starts with *KEYWORD)"),
        (
            "*KEYWORD\n*END\n".encode("utf-16"),
            "the file is UTF-16 encoded: save it as ASCII (or UTF-8) text, as LS-DYNA reads",
        ),
        (
            b"*KEYWORD\n\x00\x01\x02binary",
            "2: the file holds NUL bytes: a binary file (a d3plot, a zip?), not a keyword deck",
        ),
        (
            b"hello\nworld\n",
            "no keyword line (a line starting with *) in the file: not an LS-DYNA keyword deck",
        ),
    ],
)
def test_files_that_are_not_decks_say_what_they_are(tmp_path, content, message):
    path = tmp_path / "x.k"
    path.write_bytes(content)
    with pytest.raises(KeywordError) as info:
        read_deck(path)
    sep = ":" if message[0].isdigit() else ": "
    assert str(info.value) == f"{path}{sep}{message}"


# --------------------------------------------------------------------------- CLI


@pytest.mark.parametrize("value", ["nan", "0", "-1e-3"])
def test_cli_refuses_an_end_time_that_is_not_a_positive_time(capsys, value):
    deck = DECKS / "lasso_sph_test_2d.k"
    assert main(["run", str(deck), f"--end-time={value}", "--out", "never"]) == 2
    err = capsys.readouterr().err
    if RANK0:
        shown = f"{float(value):g}"
        assert err == f"fenics-sph: --end-time must be a time > 0, got {shown}\n"
        assert not Path("never").exists()


def test_an_infinite_end_time_runs_only_with_a_step_limit(capsys, tmp_path):
    tmp = MPI.COMM_WORLD.bcast(tmp_path, root=0)
    endless, limited = tmp / "endless.k", tmp / "limited.k"
    if RANK0:
        endless.write_text(_deck())
        limited.write_text(_deck().replace("     0.001\n", "     0.001         3\n", 1))
    MPI.COMM_WORLD.barrier()
    line = _line_of(_deck(), "     0.001")  # the card of ENDTIM
    argv = ["--end-time=inf", "--no-progress", "--out", str(tmp / "o")]
    assert main(["run", str(endless), *argv]) == 2
    err = capsys.readouterr().err
    if RANK0:
        assert err == (
            f"fenics-sph: {endless}:{line}: *CONTROL_TERMINATION: field ENDTIM: the end time "
            "must be > 0 and finite, got inf (set ENDTIM or --end-time; an infinite end time "
            "needs a step limit, ENDCYC)\n"
        )
    assert main(["run", str(limited), *argv, "--json", str(tmp / "r.json")]) == 0
    if RANK0:
        assert json.loads((tmp / "r.json").read_text())["run"]["steps"] == 3


def test_info_on_a_deck_without_endtim_takes_end_time_as_run_does(capsys, tmp_path):
    tmp = MPI.COMM_WORLD.bcast(tmp_path, root=0)
    deck = tmp / "no_endtim.k"
    if RANK0:
        deck.write_text(_deck().replace("*CONTROL_TERMINATION\n     0.001\n", ""))
    MPI.COMM_WORLD.barrier()
    assert main(["info", str(deck)]) == 2
    err = capsys.readouterr().err
    if RANK0:
        assert err.startswith(f"fenics-sph: {deck}: field ENDTIM: the end time must be > 0")
    assert main(["info", str(deck), "--end-time", "2e-3"]) == 0
    if RANK0:
        assert "end time: 0.002" in capsys.readouterr().out


def test_cli_checks_out_and_json_before_building(capsys, tmp_path):
    tmp = MPI.COMM_WORLD.bcast(tmp_path, root=0)
    deck = str(DECKS / "lasso_sph_test_2d.k")
    a_file = tmp / "a_file"
    if RANK0:
        a_file.write_text("x")
    MPI.COMM_WORLD.barrier()
    cases = [
        (["run", deck, "--out", str(a_file)], f"--out {a_file}: exists and is not a folder"),
        (["run", deck, "--out", str(a_file / "sub")],
         f"--out {a_file / 'sub'}: cannot be created: {a_file} is not a folder"),
        (["run", deck, "--out", str(tmp / "o"), "--json", str(a_file / "r.json")],
         f"--json {a_file / 'r.json'}: cannot be created: {a_file} is not a folder"),
        (["info", deck, "--json", str(tmp)], f"--json {tmp}: is a folder, not a file"),
    ]  # fmt: skip
    for argv, message in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err
        if RANK0:
            assert err == f"fenics-sph: {message}\n"
    assert not (tmp / "o").exists()  # refused before building: nothing written


def test_check_arguments_accepts_good_ones(tmp_path):
    import argparse

    ok = argparse.Namespace(end_time=1e-3, out=str(tmp_path / "new" / "dir"), json=None)
    assert check_arguments(ok) is None


# --------------------------------------------------------------------------- hourglass default


def test_a_deck_without_hourglass_cards_gets_lsdynas_default_and_info_says_so(tmp_path):
    sim, info = _build(_deck(solid=True))
    brick = next(p for p in sim.parts if getattr(p, "pid", None) == 3)
    assert brick.hourglass.type is HourglassType.VISCOUS and brick.hourglass.qm == 0.1
    (q,) = info.fe_parts
    assert q.hourglass == "viscous QM 0.1 (LS-DYNA's default, no *HOURGLASS, IHQ 1)"
    line = _line_of(_deck(solid=True), "brick") - 1
    assert any(n.startswith(f"t.k:{line}: *PART: part 3: one-point hexahedra with viscous "
                            "hourglass control QM 0.1") for n in info.notes)  # fmt: skip
    # *HOURGLASS IHQ 0 takes *CONTROL_HOURGLASS's type
    text = _deck(
        solid=True,
        extra="*CONTROL_HOURGLASS\n         5       0.1\n*HOURGLASS\n"
        "         1         0       1.0\n",
    ).replace(
        "         3         3         1\n", "         3         3         1         0         1\n"
    )
    sim, info = _build(text)
    brick = next(p for p in sim.parts if getattr(p, "pid", None) == 3)
    assert brick.hourglass.type is HourglassType.STIFFNESS and brick.hourglass.qm == 1.0
    if RANK0:
        js = tmp_path / "i.json"
        js.write_text(json.dumps(info.to_dict()))
        assert json.loads(js.read_text())["fe_parts"][0]["hourglass"].startswith("stiffness QM 1")


def test_a_particle_on_a_brick_node_names_the_particle_card():
    """Found by the deck fuzzer: a particle whose node is also a brick's stopped the build with
    no line; the error names the *ELEMENT_SPH card and its NID."""
    text = _deck(solid=True).replace(
        "*ELEMENT_SPH\n", "*ELEMENT_SPH\n      11       2          7.8e-9\n"
    )
    with pytest.raises(KeywordError) as info:
        _build(text, end_time=1e-6)
    line = _line_of(text, "      11       2          7.8e-9")
    assert str(info.value).startswith(f"t.k:{line}: *ELEMENT_SPH: field NID: node 11 is a "
                                      "particle and a node of FE part 3")  # fmt: skip


def test_johnson_cook_bricks_without_pr_take_the_sound_speed_of_their_eos():
    """Found by the deck fuzzer: MAT 15 bricks with an EOS but no PR (and no E) ended in a
    ValueError (the strength's bulk modulus is undefined); the EOS gives it, and the part's
    reported sound speed is sqrt((K_eos + 4 G / 3) / rho) with K_eos = C1."""
    deck = (DECKS / "fracture_bar.k").read_text()
    jc = "         1    7850.0    8.0E10              0.3"
    assert deck.count(jc) == 1
    _, info = _build(deck.replace(jc, "         1    7850.0    8.0E10"))
    fe = info.fe_parts[0]
    assert fe.sound_speed == pytest.approx(math.sqrt((1.7333e11 + 4.0 / 3.0 * 8.0e10) / 7850.0))
