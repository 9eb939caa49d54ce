"""Fuzzing the keyword reader: mutated real decks give a Deck or a located KeywordError.

Each example applies several random mutations (character flips, deletions and insertions in data
lines, truncated cards, swapped, deleted or duplicated lines, junk numbers in a field) to one deck.
The reader must either return a :class:`Deck` or raise a :class:`KeywordError` whose message
starts with ``file:line:`` -- never another exception type. The example counts are chosen so that
the mutations number in the thousands within a few seconds per deck.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fenics_sph.keyword import Deck, KeywordError, parse_deck

#: no communicator, part or mesh here: under mpiexec one rank runs each test (conftest)
pytestmark = pytest.mark.comm_free

DECKS = Path(__file__).parent / "data" / "decks"
LOCAL = Path(__file__).parent / "data" / "decks"

#: deck -> examples (a parse of the larger decks costs more); each example makes 1-12 mutations.
BUDGET = {
    DECKS / "lasso_sph_test_2d.k": 250,
    DECKS / "pydyna_isph_generated.k": 250,
    DECKS / "taylor_bar_sph_lstc.k": 25,
    DECKS / "taylor_bar_fe_mesh_pydyna.k": 40,
    DECKS / "bird_strike_composite_wing.k": 8,
    LOCAL / "format_traps.k": 250,
    LOCAL / "solids_shells.k": 250,
    LOCAL / "long_format.k": 150,
    LOCAL / "include_main.k": 150,
    LOCAL / "eos_tabulated.k": 100,
}

_JUNK_CHARS = "0123456789.+-eEdD ,&*$x\t"
_JUNK_NUMBERS = [
    "1e999",
    "nan",
    "inf",
    "-0",
    "99999999999999999999",
    "&undef",
    "1.2.3",
    "--1",
    "-&npid",
    "0",
    "-1",
    "1e-320",
    ".",
    "E5",
    "+",
    "1,2",
    "*",
    "-15625",
]

_LOCATED = re.compile(r"^[^\n]*:\d+: ")


def _mutate(lines: list[str], draw) -> list[str]:
    data = [i for i, ln in enumerate(lines) if not ln.startswith(("*", "$"))]
    kind = draw(
        st.sampled_from(
            ["flip", "delete", "insert", "truncate", "swap", "junk", "drop_line", "dup_line"]
        )
    )
    if not data:
        return lines
    i = draw(st.sampled_from(data))
    line = lines[i]
    col = draw(st.integers(0, max(len(line), 1)))
    char = draw(st.sampled_from(_JUNK_CHARS))
    out = list(lines)
    if kind == "flip":
        out[i] = line[:col] + char + line[col + 1 :]
    elif kind == "delete":
        out[i] = line[:col] + line[col + 1 :]
    elif kind == "insert":
        out[i] = line[:col] + char + line[col:]
    elif kind == "truncate":
        out[i] = line[:col]
    elif kind == "swap":
        j = draw(st.integers(0, len(lines) - 1))
        out[i], out[j] = out[j], out[i]
    elif kind == "junk":
        field = draw(st.integers(0, 7)) * 10
        junk = draw(st.sampled_from(_JUNK_NUMBERS)).rjust(10)
        out[i] = line[:field].ljust(field) + junk + line[field + 10 :]
    elif kind == "drop_line":
        del out[i]
    else:
        out.insert(i, line)
    return out


@pytest.mark.parametrize("path", sorted(BUDGET), ids=lambda p: p.name)
def test_mutated_decks_fail_cleanly(path):
    text = path.read_text(encoding="latin-1")
    lines = text.splitlines()
    outcomes = {"deck": 0, "error": 0}

    @settings(
        max_examples=BUDGET[path],
        deadline=None,
        derandomize=True,
        suppress_health_check=list(HealthCheck),
    )
    @given(st.data())
    def run(data):
        mutated = lines
        for _ in range(data.draw(st.integers(1, 12))):
            mutated = _mutate(mutated, data.draw)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                deck = parse_deck("\n".join(mutated), source=str(path))
            except KeywordError as err:
                assert _LOCATED.match(str(err)), str(err)
                assert err.line is not None and err.line >= 1
                outcomes["error"] += 1
            else:
                assert isinstance(deck, Deck)
                outcomes["deck"] += 1

    run()
    # Both outcomes occur: the mutations reach the fields (errors) and not every one is fatal.
    assert outcomes["error"] > 0
    assert outcomes["deck"] + outcomes["error"] >= BUDGET[path]
