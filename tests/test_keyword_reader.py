"""Tests of the LS-DYNA keyword deck reader and writer (fenics_sph.keyword).

Expected numbers come from the decks' own text through a deliberately naive parser written here
(whitespace splitting of the data lines of one keyword), or were checked by hand in the deck.
"""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest

from fenics_sph.keyword import (
    KeywordError,
    SolidShape,
    UnsupportedKeywordWarning,
    deck_differences,
    parse_deck,
    read_deck,
    write_deck,
)
from fenics_sph.keyword import model as m
from fenics_sph.keyword.cards import KEYWORDS
from fenics_sph.keyword.errors import UnresolvedReferenceWarning
from fenics_sph.keyword.lexer import format_float, parse_float, split_card

#: no communicator, part or mesh here: under mpiexec one rank runs each test (conftest)
pytestmark = pytest.mark.comm_free

DECKS = Path(__file__).parent / "data" / "decks"
LOCAL = Path(__file__).parent / "data" / "decks"
EPS = np.finfo(float).eps


def _data_lines(path: Path, keyword: str) -> list[str]:
    """Data lines of every block whose keyword starts with ``keyword`` (an independent oracle)."""
    out: list[str] = []
    inside = False
    for line in path.read_text(encoding="latin-1").splitlines():
        if line.startswith("*"):
            inside = line[1:].split()[0].upper().startswith(keyword)
        elif inside and not line.startswith("$") and line.strip():
            out.append(line)
    return out


def _read(path: Path, **kw) -> m.Deck:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_deck(path, **kw)


# --------------------------------------------------------------------------- the real decks

#: deck -> (SPH particles, solids, shells, density for MASS < 0 read by hand from its material)
REAL = {
    "bird_strike_composite_wing.k": (701, 0, 2304, 1.0e-9),
    "taylor_bar_sph_lstc.k": (2000, 1, 0, 8.9e-3),
    "lasso_sph_test_2d.k": (25, 0, 0, 2.71e-3),
    "taylor_bar_fe_mesh_pydyna.k": (0, 768, 0, 0.0),
    "pydyna_isph_generated.k": (0, 0, 0, 0.0),
}


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_deck_counts_and_masses(name):
    path = DECKS / name
    n_sph, n_solid, n_shell, density = REAL[name]
    deck = _read(path)
    node_lines = _data_lines(path, "NODE")
    assert len(deck.nodes) == len(node_lines)
    assert deck.nodes.ids.tolist() == [int(ln[:8]) for ln in node_lines]
    assert len(deck.sph) == n_sph == len(_data_lines(path, "ELEMENT_SPH"))
    assert len(deck.solids) == n_solid
    assert len(deck.shells) == n_shell
    masses = np.array([float(ln[16:32]) for ln in _data_lines(path, "ELEMENT_SPH")])
    expected = np.where(masses < 0, -masses * density, masses)
    assert deck.sph.mass.sum() == pytest.approx(expected.sum(), rel=100 * EPS)
    np.testing.assert_allclose(deck.sph.mass, expected, rtol=10 * EPS)


def test_bird_strike_values():
    deck = _read(DECKS / "bird_strike_composite_wing.k")
    # MASS = -15625 (a volume) x RO 1e-9 of MAT_NULL 6, the bird's material.
    assert deck.sph.mass[0] == pytest.approx(1.5625e-5, rel=EPS)
    assert deck.parts[6].eosid == 6 and isinstance(deck.materials[6], m.MatNull)
    assert deck.eos[6].c == 1483000 and deck.eos[6].gamao == 0.28
    sec = deck.sections[6]
    assert (sec.cslh, sec.hmin, sec.hmax) == (1.2, 0.2, 2.0)  # written as 0: defaults
    (contact,) = deck.contacts
    assert (contact.cid, contact.ssid, contact.sstyp, contact.msid, contact.mstyp) == (
        345,
        7,
        4,
        8,
        2,
    )
    assert contact.title == "Body Interaction"
    assert len(deck.node_sets[7].ids) == 701
    assert deck.control_bulk_viscosity.type == -2
    assert (deck.control_hourglass.ihq, deck.control_hourglass.qh) == (5, 0.1)
    assert deck.control_sph.maxv == 1e18 and deck.control_sph.nmneigh == 150
    assert deck.control_timestep.tssfac == 0.9
    assert deck.shells.offset[0] == 2.5
    assert len(deck.shells.layers[0]) == 10 and deck.shells.layers[0][0] == (7, 0.5, 116.722)
    assert isinstance(deck.materials[1], m.OtherProperty) and deck.materials[1].ro == 1.49e-9
    assert deck.parameter_duplication == 4
    assert "INITIAL_VELOCITY_GENERATION" in deck.not_simulated


def test_taylor_bar_values():
    deck = _read(DECKS / "taylor_bar_sph_lstc.k")
    mat = deck.materials[2]
    assert isinstance(mat, m.MatElasticPlasticHydro)
    assert (mat.ro, mat.g, mat.sigy) == (8.9e-3, 37593.0, 180.0)  # Fortran exponents
    plp = deck.materials[1]
    assert (plp.e, plp.fail) == (1.0e5, 1.0e21)  # FAIL written 0: default
    assert (plp.eps2, plp.es3) == (0.4982001, 280.0)
    assert deck.eos[2].s1 == pytest.approx(1.4970001, rel=EPS)
    sec = deck.sections[2]
    assert (sec.cslh, sec.hmin, sec.hmax, sec.death) == (1.2, 0.2, 2.0, 1e20)  # short card
    box = deck.boxes[1]  # glued: "1-4.0000000 4.0000000-4.0000000 ..."
    assert (box.xmn, box.xmx, box.ymn, box.zmx) == (-4.0, 4.0, -4.0, 21.0)
    assert deck.nodes.coords[0].tolist() == [-10.0, -10.0, -7.0]  # glued in *NODE
    assert deck.nodes.tc[0] == 7
    (wall,) = deck.rigid_walls
    assert wall.boxid == 1 and wall.normal.tolist() == [0.0, 0.0, 1.0]
    (vel,) = deck.initial_velocities
    assert (vel.nsid, vel.boxid, vel.vz) == (1, 1, -100.0)
    assert deck.node_sets[1].ids == tuple(range(9, 2009))  # *SET_NODE_LIST_GENERATE
    assert deck.control_termination.endtim == 0.2
    assert deck.databases["GLSTAT"].dt == 4.0e-4
    assert deck.d3plot.dt == 2.0e-3
    assert deck.control_sph.ncbs == 1  # "0" -> default
    assert deck.title == "Taylor test problem"
    assert deck.solids.shape.tolist() == [SolidShape.HEX]


def test_lasso_values():
    deck = _read(DECKS / "lasso_sph_test_2d.k")
    assert deck.control_sph.idim == 2
    assert deck.parts[101].title == ""  # a blank title line is a card
    assert deck.sections[101].cslh == 1.3
    (wall,) = deck.rigid_walls
    # "       0.01.00000E20": BIRTH 0.0 glued to DEATH 1e20.
    assert (wall.rwid, wall.birth, wall.death, wall.xh) == (1, 0.0, 1e20, 1.0)
    assert deck.initial_velocities[0].vx == -50.0
    assert deck.materials[1].sigy == 117.0 and deck.materials[1].etan == 6.8


def test_ten_node_solids():
    path = DECKS / "taylor_bar_fe_mesh_pydyna.k"
    deck = _read(path)
    lines = _data_lines(path, "ELEMENT_SOLID")
    heads, nodes = lines[0::2], lines[1::2]
    assert deck.solids.eid.tolist() == [int(h.split()[0]) for h in heads]
    assert deck.solids.nodes.tolist() == [[int(v) for v in n.split()] for n in nodes]
    distinct = [len(set(n.split()[:8])) for n in nodes]
    assert deck.solids.shape.tolist() == distinct
    assert deck.solids.ten_node_format
    assert deck.warnings and "part 1 is not defined" in deck.warnings[0]  # mesh-only deck


def test_pydyna_generated_nonstrict_warns_and_strict_raises():
    path = DECKS / "pydyna_isph_generated.k"
    text = path.read_text()
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        deck = read_deck(path)
    messages = [str(w.message) for w in record if w.category is UnsupportedKeywordWarning]
    assert len(messages) == 1
    unresolved = [w for w in record if w.category is UnresolvedReferenceWarning]
    assert len(unresolved) == 1 and "part 1 of set 4" in str(unresolved[0].message)
    unsupported = [
        "DATABASE_SPHMASSFLOW",
        "DEFINE_SPH_MESH_BOX",
        "DEFINE_SPH_MESH_SURFACE",
        "PART_INERTIA",
        "MAT_SPH_INCOMPRESSIBLE_FLUID",
        "CONSTRAINED_RIGID_BODIES",
    ]
    for kw in unsupported:
        for number, line in enumerate(text.splitlines(), start=1):
            if line.startswith(f"*{kw}"):
                assert f"*{kw} ({path}:{number})" in messages[0]
    assert deck.control_sph.form == 13 and deck.control_sph.boxid == 1
    assert deck.control_sph.dt == 1e20  # glued "11.00000E20"
    assert deck.body_loads[0].direction == "Z" and deck.body_loads[0].lcid == 4
    assert deck.curves[4].points == ((0.0, 9810.0), (100.0, 9810.0))
    assert any("part 1 of set 4 is not defined" in w for w in deck.warnings)
    with pytest.raises(KeywordError, match=r"pydyna_isph_generated\.k:16: \*DATABASE_SPHMASSFLOW"):
        read_deck(path, strict=True)


def test_bird_strike_loads_fast_enough_for_arrays():
    # A structural check of the array layout (the time is measured in benchmarks/).
    deck = _read(DECKS / "bird_strike_composite_wing.k")
    assert deck.nodes.coords.dtype == np.float64 and deck.nodes.coords.shape == (2957, 3)
    assert deck.shells.nodes.dtype == np.int64 and deck.shells.nodes.shape == (2304, 4)


# --------------------------------------------------------------------------- format traps


def test_numbers():
    cases = {
        "8.90000-3": 8.9e-3,
        "1.00000+5": 1.0e5,
        ".44736E-02": 4.4736e-3,
        "-.1000-2": -1.0e-3,
        "1.5d3": 1500.0,
        "  2 ": 2.0,
        "-15625": -15625.0,
    }
    for text, value in cases.items():
        assert parse_float(text) == value
    for bad in ("1.x-3", "nan", "inf", "1_0", "1e999", "--1"):
        with pytest.raises(ValueError):
            parse_float(bad)
    assert split_card("4000.0002.0000e+11", (8, 10)) == ["4000.000", "2.0000e+11"]
    assert split_card("1,,3.5", (10, 10, 10, 10)) == ["1", "", "3.5", ""]


@pytest.mark.parametrize(
    "value", [1e20, -1.23456e-6, 0.00271, 1.092736e-4, 0.5, -218.0, 1.5625e-5, 123456.7]
)
@pytest.mark.parametrize("width", [10, 16, 20])
def test_format_float_round_trips(value, width):
    text = format_float(value, width)
    assert text is not None and len(text) <= width and parse_float(text) == value
    assert format_float(1.0 / 3.0, 10) is None  # 16 digits cannot fit in 10 columns


def test_format_traps_deck():
    deck = _read(LOCAL / "format_traps.k")
    sph = deck.control_sph  # lower-case keywords, trailing text, glued fields
    assert (sph.ncbs, sph.boxid, sph.dt, sph.idim, sph.form, sph.maxv) == (1, 1, 1e20, 3, 2, 1e15)
    assert deck.control_termination.endtim == 2.0e-3
    assert deck.control_timestep.tssfac == 0.9
    el = deck.materials[1]
    assert el.title == "aluminium, with a comma in its title"
    assert (el.ro, el.e, el.pr, el.da) == (2.7e-3, 6.89e4, 0.33, 0.0)  # glued, Fortran
    pk = deck.materials[2]  # *MAT_003 in comma format
    assert isinstance(pk, m.MatPlasticKinematic) and pk.keyword == "MAT_PLASTIC_KINEMATIC"
    assert (pk.ro, pk.e, pk.pr, pk.sigy, pk.etan, pk.beta) == (
        7.85e-3,
        2.1e5,
        0.3,
        250.0,
        1000.0,
        0.0,
    )
    assert deck.eos[1].c1 == 2200.0
    assert (deck.sections[1].cslh, deck.sections[1].hmax) == (1.2, 2.0)
    assert (deck.sections[11].cslh, deck.sections[11].hmin, deck.sections[11].hmax) == (
        1.5,
        0.3,
        3.0,
    )
    assert deck.parts[1].title == "" and deck.parts[1].eosid == 1
    assert deck.nodes.coords[2].tolist() == [3.0, 1.0, 0.0]  # leading dot
    assert deck.nodes.coords[3].tolist() == [1.0, 1.0, 0.0]  # comma line
    ro1, ro2 = 2.7e-3, 7.85e-3
    expected = [1e-3 * ro1, 1e-3 * ro1, 1e-3, 2.7e-6, 2.5, 1.0 * ro2]
    np.testing.assert_allclose(deck.sph.mass, expected, rtol=4 * EPS)
    assert deck.sph.mass_input[1] == -1e-3
    assert deck.node_sets[1].ids == (1, 2, 3, 4)
    wall = deck.rigid_walls[0]
    assert (wall.rwid, wall.nsid, wall.death, wall.zt, wall.fric) == (7, 1, 1e20, -2.0, 0.1)
    assert deck.sph_symmetry_planes[0].vhz == -1.0
    assert deck.databases["GLSTAT"].dt == 1e-4
    assert deck.title.startswith("format traps")


def test_eos_with_16_column_cards():
    eos = _read(LOCAL / "eos_tabulated.k").eos[1]
    assert isinstance(eos, m.EOSTabulated) and eos.title == "water table"
    assert (eos.gama, eos.v0, eos.ev2, eos.ev10) == (0.28, 1.0, -0.01, -0.0900000000001)
    assert (eos.c1, eos.c2, eos.c10, eos.t10) == (-10.0, 100.0, 900.0, 2.0)  # c1 fills 16


def test_long_format():
    deck = _read(LOCAL / "long_format.k")
    assert deck.long_format
    assert deck.nodes.coords[0, 0] == 1.2345678901234567  # 20 columns hold 17 digits
    assert deck.eos[1].gamao == 0.28 and deck.eos[1].c == 1483000.0
    assert deck.parts[1].eosid == 1 and deck.sections[1].cslh == 1.3
    np.testing.assert_allclose(deck.sph.mass, [15625e-9, 15625e-9], rtol=EPS)
    plus = _read(LOCAL / "plus_suffix.k")
    assert plus.nodes.coords.tolist() == [[1.2345678901234567, 0.0, 0.0], [1.0, 2.0, 3.0]]


def test_include_and_parameters():
    deck = _read(LOCAL / "include_main.k")
    assert deck.parameters == {"DENS": 2.7e-3, "NPID": 1, "CSLH": 1.2, "HALF": 1.35e-3}
    assert deck.sections[1].cslh == pytest.approx(1.2, rel=EPS)
    assert deck.parts[1].pid == 1
    np.testing.assert_allclose(deck.sph.mass, [2.0 * 2.7e-3, 1.35e-3 * 2.7e-3], rtol=EPS)
    assert deck.nodes.ids.tolist() == [1, 2]


def test_include_error_names_the_included_file():
    with pytest.raises(KeywordError) as info:
        _read(LOCAL / "include_bad.k")
    err = info.value
    assert err.file.endswith("include/bad_mesh.k") and err.line == 4
    assert str(err).endswith("bad_mesh.k:4: *NODE: field Z: '1.x-3' is not a number")


def test_solids_shells_and_conditions():
    deck = _read(LOCAL / "solids_shells.k")
    assert deck.solids.shape.tolist() == [8, 4, 6, 4]
    assert deck.solids.nodes[3, :4].tolist() == [1, 2, 4, 5]
    assert deck.shells.thickness[0].tolist() == [0.5, 0.5, 0.6, 0.6]
    assert deck.shells.beta[0] == 30.0
    assert deck.shells.is_triangle.tolist() == [False, True]
    shell = deck.sections[2]
    assert (shell.elform, shell.shrf, shell.nip, shell.t1) == (2, 0.833333, 3, 1.0)
    assert deck.segment_sets[1].segments == ((1, 2, 6, 5),)
    assert deck.part_sets[1].ids == (1, 2) and deck.part_sets[1].title == "all parts"
    curve = deck.curves[1]
    assert (curve.sfa, curve.sfo, curve.title) == (1.0, 2.0, "ramp")
    assert curve.values([0.5]).tolist() == [10.0]
    assert deck.body_loads[0].sf == 9.81
    assert deck.spcs[0].dofz == 1 and deck.spcs[0].dofrx == 0
    pm = deck.prescribed_motions[0]
    assert (pm.nid, pm.dof, pm.vad, pm.sf, pm.death) == (7, 3, 2, -1.0, 1e28)
    hg = deck.hourglasses[1]
    assert (hg.ihq, hg.qm, hg.q1, hg.q2, hg.qb_vdc, hg.qw) == (4, 0.1, 1.5, 0.06, 0.1, 0.1)
    assert (deck.control_hourglass.ihq, deck.control_hourglass.qh) == (6, 0.1)
    assert (deck.control_bulk_viscosity.q1, deck.control_bulk_viscosity.q2) == (1.5, 0.06)
    jc = deck.materials[3]
    assert isinstance(jc, m.MatJohnsonCook) and jc.title == "4340 steel"
    assert (jc.g, jc.e, jc.pr, jc.a, jc.b, jc.n, jc.c, jc.m, jc.tm, jc.tr, jc.epso) == (
        77000.0,
        0.0,
        0.29,
        792.0,
        510.0,
        0.26,
        0.014,
        1.03,
        1793.0,
        294.0,
        1.0,
    )
    assert (jc.cp, jc.pc, jc.spall, jc.d1, jc.d2, jc.d3, jc.d4, jc.d5, jc.efmin) == (
        4.77e8,
        -9.0e3,
        3.0,
        0.05,
        3.44,
        -2.12,
        0.002,
        0.61,
        1e-6,
    )
    (wall,) = deck.rigid_walls
    assert (wall.zt, wall.zh, wall.fric) == (-1.0, 0.0, 0.2)
    assert (wall.xhev, wall.zhev, wall.lenl, wall.lenm, wall.mass, wall.v0) == (
        1.0,
        -1.0,
        4.0,
        3.0,
        25.0,
        -3.5,
    )
    assert wall.normal.tolist() == [0.0, 0.0, 1.0]
    (vel,) = deck.initial_velocities
    assert (vel.nid, vel.vx, vel.vy, vel.vz, vel.vxr) == (7, 1.0, 2.0, 3.0, 0.0)
    assert deck.part_material(1) is deck.materials[1]
    assert deck.part_section(2) is deck.sections[2]


# --------------------------------------------------------------------------- errors

_BASE = """*KEYWORD
*MAT_ELASTIC
         1    7.8e-9    2.1e+5       0.3
*SECTION_SPH
         1
*PART
p
         1         1         1
"""


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            _BASE.replace("    7.8e-9", "   -7.8e-9"),
            "t.k:3: *MAT_ELASTIC: field RO: density must be > 0, got -7.8e-09",
        ),
        (
            _BASE.replace("*SECTION_SPH\n         1", "*SECTION_SPH\n         1      -1.2"),
            "t.k:5: *SECTION_SPH: field CSLH: must be > 0, got -1.2",
        ),
        (
            _BASE.replace("         1         1         1", "         1         2         1"),
            "t.k:8: *PART: field SECID: section 2 of part 1 is not defined",
        ),
        (
            _BASE.replace("         1         1         1", "         1         1         5"),
            "t.k:8: *PART: field MID: material 5 of part 1 is not defined",
        ),
        (
            _BASE.replace("         1         1         1", "         1         1         1  3"),
            "t.k:8: *PART: field EOSID: EOS 3 of part 1 is not defined",
        ),
        (
            _BASE.replace("2.1e+5", "2.1x+5"),
            "t.k:3: *MAT_ELASTIC: field E: '2.1x+5' is not a number",
        ),
        (
            _BASE + "*NODE\n       1     0.0\n*ELEMENT_SPH\n       2       1     1.0\n",
            "t.k:12: *ELEMENT_SPH: field NID: node 2 is not defined",
        ),
        (
            _BASE + "*NODE\n       1     0.0\n*ELEMENT_SPH\n       1       9     1.0\n",
            "t.k:12: *ELEMENT_SPH: field PID: part 9 is not defined",
        ),
        (
            _BASE + "*NODE\n       1     0.0\n       1     0.0\n",
            "t.k:11: *NODE: field NID: duplicate id 1 (first defined at t.k:10)",
        ),
        (
            _BASE + "*INITIAL_VELOCITY\n         4\n",
            "t.k:10: *INITIAL_VELOCITY: field NSID: node set 4 is not defined",
        ),
        (
            _BASE + "*MAT_NULL\n         1    1.0e-9\n",
            "t.k:10: *MAT_NULL: field MID: duplicate id 1 (first defined at t.k:2)",
        ),
        (
            _BASE + "*SECTION_SPH\n    &nope\n",
            "t.k:10: *SECTION_SPH: field SECID: undefined parameter '&nope'",
        ),
        (_BASE + "*PART\nq\n", "t.k:9: *PART: field PID: required value is blank or missing"),
        (
            _BASE + "*CONTROL_SPH\n         0         0       0.0         7\n",
            "t.k:10: *CONTROL_SPH: field IDIM: must be 3, 2 or -2, got 7",
        ),
        (
            _BASE + "*CONTROL_TIMESTEP\n       0.0      -0.5\n",
            "t.k:10: *CONTROL_TIMESTEP: field TSSFAC: must be > 0, got -0.5",
        ),
    ],
)
def test_error_messages(text, message):
    with pytest.raises(KeywordError) as info:
        parse_deck(text, source="t.k")
    assert str(info.value) == message
    assert isinstance(info.value, ValueError)


def test_only_star_in_column_one_starts_a_keyword():
    text = "*KEYWORD\n*NODE\n       1             0.0\n *ELEMENT_SPH\n"
    with pytest.raises(KeywordError) as info:
        parse_deck(text, source="t.k")
    assert str(info.value) == "t.k:4: *NODE: field NID: '*ELEMEN' is not an integer"


def test_element_sph_nend_generates_one_particle_per_defined_node():
    nodes = "".join(f"{k:8d}{float(k):16.1f}\n" for k in (1, 2, 3, 5, 9))
    text = _BASE.replace("MAT_ELASTIC", "MAT_NULL").replace("2.1e+5       0.3", "")
    text += f"*NODE\n{nodes}*ELEMENT_SPH\n       1       1            -2.0       5\n"
    text += "       9       1            0.25\n*END\n"
    deck = parse_deck(text, source="t.k")
    assert deck.sph.nid.tolist() == [1, 2, 3, 5, 9]  # node 4 is not defined: no particle
    np.testing.assert_allclose(deck.sph.mass, [2.0 * 7.8e-9] * 4 + [0.25], rtol=EPS)
    np.testing.assert_array_equal(deck.sph_coords()[:, 0], [1.0, 2.0, 3.0, 5.0, 9.0])


def test_end_stops_reading():
    text = _BASE + "*END\n*NODE\n  garbage that is never read\n"
    deck = parse_deck(text, source="t.k")
    assert len(deck.nodes) == 0 and list(deck.parts) == [1]


def test_unsupported_keywords_one_warning_and_strict():
    text = _BASE + "*CONTROL_ENERGY\n         2\n*DEFINE_SPH_MESH_BOX\n 1\n*END\n"
    with pytest.warns(UnsupportedKeywordWarning) as record:
        deck = parse_deck(text, source="t.k")
    messages = [str(w.message) for w in record if w.category is UnsupportedKeywordWarning]
    assert messages == [
        "t.k: 2 unsupported keywords were skipped: *CONTROL_ENERGY (t.k:9); "
        "*DEFINE_SPH_MESH_BOX (t.k:11)"
    ]
    assert [r.keyword for r in deck.unsupported] == ["CONTROL_ENERGY", "DEFINE_SPH_MESH_BOX"]
    with pytest.raises(KeywordError, match=r"^t\.k:9: \*CONTROL_ENERGY: unsupported keyword"):
        parse_deck(text, source="t.k", strict=True)


def test_mesh_only_deck_is_an_error_in_strict_mode():
    with pytest.raises(
        KeywordError,
        match=r"taylor_bar_fe_mesh_pydyna\.k:6: \*ELEMENT_SOLID: "
        r"field PID: part 1 is not defined",
    ):
        read_deck(DECKS / "taylor_bar_fe_mesh_pydyna.k", strict=True)
    with pytest.warns(UnresolvedReferenceWarning):
        read_deck(DECKS / "taylor_bar_fe_mesh_pydyna.k")


# --------------------------------------------------------------------------- model, writer


def test_layouts_match_the_model():
    """Every layout field is a model field, every model field is read from some card."""
    common = {f.name for f in dataclasses.fields(m.Entity)}
    for name, spec in KEYWORDS.items():
        fields = {f.name for f in dataclasses.fields(spec.cls)}
        in_cards = [n for c in spec.cards for n in c.fields if n]
        assert set(in_cards) <= fields, name
        fixed = {k for k, _ in spec.fixed}
        missing = fields - set(in_cards) - common - fixed
        assert not missing, (name, missing)


def _all_decks() -> list[Path]:
    return [
        *(DECKS / n for n in sorted(REAL)),
        *sorted(p for p in LOCAL.glob("*.k") if p.name not in {"include_bad.k", *REAL}),
    ]


@pytest.mark.parametrize("path", _all_decks(), ids=lambda p: p.name)
def test_round_trip(path, tmp_path):
    deck = _read(path)
    out = tmp_path / "round_trip.k"
    write_deck(deck, out)
    again = _read(out)
    assert deck_differences(deck, again) == []
    # The comparison itself must see a change of one field.
    if deck.parts:
        pid, part = next(iter(again.parts.items()))
        again.parts[pid] = dataclasses.replace(part, grav=part.grav + 1)
        assert deck_differences(deck, again) == [
            f"parts[{pid}]: {deck.parts[pid]!r} != {again.parts[pid]!r}"
        ]
    # Every value read from a fixed column fits one again: no free-format (comma) line.
    if path.name in REAL:
        assert [ln for ln in out.read_text().splitlines() if "," in ln] == []


def test_writer_falls_back_to_free_format(tmp_path):
    deck = _read(LOCAL / "format_traps.k")
    coords = deck.nodes.coords.copy()
    coords[0, 0] = 1.0 / 3.0  # 17 significant digits: too many for 16 columns
    deck.nodes = dataclasses.replace(deck.nodes, coords=coords)
    write_deck(deck, tmp_path / "free.k")
    again = _read(tmp_path / "free.k")
    assert again.nodes.coords[0, 0] == 1.0 / 3.0
    assert deck_differences(deck, again) == []


def _slow_row(reader, line, layout, kinds, keyword):
    """The general path of ``_Reader.row``: split the card, convert every field."""
    texts = split_card(line.text, layout.widths)
    return [reader.convert(t, k, line, keyword, n)
            for t, k, n in zip(texts, kinds, layout.fields, strict=True)]  # fmt: skip


def test_fixed_cards_convert_inline_as_the_general_path_does():
    """The inline conversion of fixed-format mesh cards against the general one, field by field,
    on 20 000 random cards of plain and odd field texts (Fortran exponents, signs, blanks,
    nan, inf, overflow, underscores, non-ASCII digits, reals in integer fields, text): the same
    values, or the same located error."""
    import random

    from fenics_sph.keyword.cards import ARRAY_LAYOUTS
    from fenics_sph.keyword.errors import KeywordError
    from fenics_sph.keyword.lexer import Line
    from fenics_sph.keyword.reader import _Reader

    pieces = ["1", "42", "007", "123456789012345678", "-3", "+4", "1.", "2.0", "1e3", "1.5",
              "0.25", "-1.5e-3", "1.0-3", ".5+2", "1e400", "nan", "inf", "-inf", "1_0", "x",
              "\u00b2", "\u0663", "", " ", "3.0e", "--1", "1.2.3"]  # fmt: skip
    layout = ARRAY_LAYOUTS["NODE"]
    kinds = (int, float, float, float, int, int)
    reader = _Reader("t.k", strict=False)
    rng = random.Random(11)
    compared = errors = 0
    for k in range(20000):
        fields = [rng.choice(pieces) for _ in layout.widths]
        text = "".join(f.rjust(w)[:w] for f, w in zip(fields, layout.widths, strict=True))
        line = Line(text, "t.k", k + 1)
        try:
            want: object = _slow_row(reader, line, layout, kinds, "NODE")
        except KeywordError as err:
            want = ("error", str(err))
        try:
            got: object = reader.row(line, layout, kinds, "NODE", False)
        except KeywordError as err:
            got = ("error", str(err))
        assert repr(got) == repr(want), (text, got, want)
        compared += 1
        errors += isinstance(want, tuple)
    assert compared == 20000 and 0 < errors < compared  # both outcomes were exercised
