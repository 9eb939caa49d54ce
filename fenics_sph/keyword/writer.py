"""Write a :class:`~.model.Deck` back as an LS-DYNA keyword deck in fixed format.

Every field is written in its column range with the shortest text that reads back as exactly the
same value (LS-DYNA's Fortran forms such as ``1.092736-4`` included); a card with a value that fits
no such text is written in free (comma) format instead, so ``read_deck(write_deck(deck))`` equals
``deck`` field by field (:func:`deck_differences` is empty). Include files are flattened, comments
are not kept, unsupported keywords are copied verbatim.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from fenics_sph.keyword import model as m
from fenics_sph.keyword.cards import ARRAY_LAYOUTS, KEYWORDS, CardLayout, long_widths
from fenics_sph.keyword.lexer import format_float
from fenics_sph.keyword.reader import resolve_keyword

__all__ = ["deck_differences", "format_deck", "write_deck"]


def _text(value: Any, width: int) -> str | None:
    """The text of one value in a field of ``width`` columns (``None`` if it cannot fit)."""
    if isinstance(value, str):
        return value.ljust(width) if len(value) <= width and "," not in value else None
    if isinstance(value, bool | int | np.integer):
        s = str(int(value))
        return s.rjust(width) if len(s) <= width else None
    real = format_float(float(value), width)
    return None if real is None else real.rjust(width)


def _free(value: Any) -> str:
    """The text of one value in a free-format (comma) card."""
    if isinstance(value, str):
        return value
    if isinstance(value, bool | int | np.integer):
        return str(int(value))
    return repr(float(value))


def _line(values: Iterable[Any], widths: Iterable[int]) -> str:
    """One card: fixed columns when every value fits, else comma-separated."""
    vals, ws = list(values), list(widths)
    texts = [" " * w if v is None else _text(v, w) for v, w in zip(vals, ws, strict=True)]
    if any(t is None for t in texts):
        return ",".join("" if v is None else _free(v) for v in vals)
    return "".join(t for t in texts if t is not None).rstrip()


class _Writer:
    def __init__(self, deck: m.Deck) -> None:
        self.deck = deck
        self.long = deck.long_format

    def widths(self, layout: CardLayout) -> tuple[int, ...]:
        return long_widths(layout.widths) if self.long else layout.widths

    def card(self, layout: CardLayout, values: Mapping[str, Any]) -> str:
        return _line((values.get(n) if n else None for n in layout.fields), self.widths(layout))

    def entity(self, e: m.Entity) -> Iterator[str]:
        resolved = resolve_keyword(e.keyword)
        if resolved is None:
            raise ValueError(f"cannot write an entity with keyword {e.keyword!r}")
        base, options = resolved
        spec = KEYWORDS[base]
        values = {f.name: getattr(e, f.name) for f in dataclasses.fields(e)}
        yield f"*{e.keyword}"
        for layout in spec.cards:
            if layout.option is not None and layout.option not in options:
                continue
            if layout.when is not None and not layout.when(values):
                continue
            if len(layout.fields) == 1 and isinstance(values.get(layout.fields[0]), str):
                yield str(values[layout.fields[0]])[: layout.widths[0]]  # a title card
            else:
                yield self.card(layout, values)

    def head(self, e: m.Entity, layout: CardLayout) -> Iterator[str]:
        """The keyword line, the title card (``_TITLE``) and the first card of sets/curves."""
        yield f"*{e.keyword}"
        if "TITLE" in e.keyword.split("_"):
            yield e.title
        yield self.card(layout, {f.name: getattr(e, f.name) for f in dataclasses.fields(e)})

    def rows(self, layout: CardLayout, rows: Iterable[Iterable[Any]]) -> Iterator[str]:
        widths = self.widths(layout)
        for r in rows:
            yield _line(r, widths)

    def lines(self) -> Iterator[str]:
        d = self.deck
        yield "*KEYWORD LONG=Y" if self.long else "*KEYWORD"
        if d.title:
            yield "*TITLE"
            yield d.title
        if d.parameter_duplication is not None:
            yield "*PARAMETER_DUPLICATION"
            yield _line((d.parameter_duplication,), (20 if self.long else 10,))
        yield from self.parameters()
        singles: list[m.Entity | None] = [
            d.control_sph,
            d.control_termination,
            d.control_timestep,
            d.control_bulk_viscosity,
            d.control_hourglass,
            d.d3plot,
            d.d3dump,
            *d.databases.values(),
        ]
        for e in singles:
            if e is not None and e.keyword:
                yield from self.entity(e)
        tables: tuple[Mapping[int, m.Entity], ...] = (
            d.parts,
            d.sections,
            d.materials,
            d.add_erosion,
            d.eos,
            d.hourglasses,
            d.boxes,
        )
        for table in tables:
            for entity in table.values():
                if not isinstance(entity, m.OtherProperty):
                    yield from self.entity(entity)
        yield from self.curves()
        yield from self.sets()
        yield from self.arrays()
        sequences: tuple[Iterable[m.Entity], ...] = (
            d.initial_velocities,
            d.rigid_walls,
            d.sph_symmetry_planes,
            d.spcs,
            d.prescribed_motions,
            d.body_loads,
            d.contacts,
            d.adaptive_sph,
        )
        for seq in sequences:
            for entity in seq:
                yield from self.entity(entity)
        for raw in d.unsupported:
            yield f"*{raw.keyword}"
            yield from raw.lines
        yield "*END"

    def parameters(self) -> Iterator[str]:
        if not self.deck.parameters:
            return
        yield "*PARAMETER"
        for name, value in self.deck.parameters.items():
            kind = "C" if isinstance(value, str) else "I" if isinstance(value, int) else "R"
            yield _line((f"{kind}{name.rjust(9)}", value), (10, 10) if not self.long else (20, 20))

    def curves(self) -> Iterator[str]:
        for c in self.deck.curves.values():
            yield from self.head(c, ARRAY_LAYOUTS["CURVE_HEAD"])
            yield from self.rows(ARRAY_LAYOUTS["CURVE_POINT"], c.points)

    def sets(self) -> Iterator[str]:
        d = self.deck
        id_sets: list[m.NodeSet | m.PartSet] = [*d.node_sets.values(), *d.part_sets.values()]
        for s in id_sets:
            yield from self.head(s, ARRAY_LAYOUTS["SET_HEAD"])
            flat = [v for r in s.ranges for v in r] if s.ranges else list(s.ids)
            yield from self.rows(
                ARRAY_LAYOUTS["SET_IDS"],
                (
                    flat[k : k + 8] + [None] * (8 - len(flat[k : k + 8]))
                    for k in range(0, len(flat), 8)
                ),
            )
        for g in d.segment_sets.values():
            yield from self.head(g, ARRAY_LAYOUTS["SET_HEAD"])
            yield from self.rows(
                ARRAY_LAYOUTS["SET_SEGMENT_ROW"],
                ((*seg, None, None, None, None) for seg in g.segments),
            )

    def arrays(self) -> Iterator[str]:
        d = self.deck
        if len(d.nodes):
            yield "*NODE"
            n = d.nodes
            yield from self.rows(
                ARRAY_LAYOUTS["NODE"],
                zip(
                    n.ids.tolist(), *n.coords.T.tolist(), n.tc.tolist(), n.rc.tolist(), strict=True
                ),
            )
        if len(d.sph):
            yield "*ELEMENT_SPH"
            s = d.sph
            yield from self.rows(
                ARRAY_LAYOUTS["ELEMENT_SPH"],
                zip(
                    s.nid.tolist(),
                    s.pid.tolist(),
                    s.mass_input.tolist(),
                    s.nend.tolist(),
                    strict=True,
                ),
            )
        yield from self.solids()
        yield from self.shells()

    def solids(self) -> Iterator[str]:
        s = self.deck.solids
        if not len(s):
            return
        two_line = s.ten_node_format or bool(np.any(s.nodes[:, 8:]))
        yield "*ELEMENT_SOLID"
        if two_line:
            head = self.widths(ARRAY_LAYOUTS["ELEMENT_SOLID_HEAD"])
            nodes = self.widths(ARRAY_LAYOUTS["ELEMENT_SOLID_NODES"])
            for eid, pid, row in zip(s.eid.tolist(), s.pid.tolist(), s.nodes.tolist(), strict=True):
                yield _line((eid, pid), head)
                yield _line(row, nodes)
        else:
            yield from self.rows(
                ARRAY_LAYOUTS["ELEMENT_SOLID"],
                (
                    (e, p, *r[:8])
                    for e, p, r in zip(
                        s.eid.tolist(), s.pid.tolist(), s.nodes.tolist(), strict=True
                    )
                ),
            )

    def shells(self) -> Iterator[str]:
        s = self.deck.shells
        card = self.widths(ARRAY_LAYOUTS["ELEMENT_SHELL"])[:6]
        thick = self.widths(ARRAY_LAYOUTS["ELEMENT_SHELL_THICKNESS"])
        offset = self.widths(ARRAY_LAYOUTS["ELEMENT_SHELL_OFFSET"])
        ply = self.widths(ARRAY_LAYOUTS["ELEMENT_SHELL_COMPOSITE"])
        previous = None
        for k in range(len(s)):
            opts = s.options[k]
            options = set(opts.split("_")) if opts else set()
            if opts != previous or "COMPOSITE" in options:
                yield "*ELEMENT_SHELL" + (f"_{opts}" if opts else "")
                previous = opts
            yield _line((int(s.eid[k]), int(s.pid[k]), *s.nodes[k].tolist()), card)
            if options & {"THICKNESS", "BETA", "MCID"}:
                yield _line((*s.thickness[k].tolist(), float(s.beta[k])), thick)
            if "OFFSET" in options:
                yield _line((float(s.offset[k]),), offset)
            layers = s.layers[k]
            for j in range(0, len(layers), 2):
                pair = list(layers[j : j + 2])
                first = (*pair[0], None)
                second = (*pair[1], None) if len(pair) > 1 else (None,) * 4
                yield _line((*first, *second), ply)


def format_deck(deck: m.Deck) -> str:
    """The text of :func:`write_deck`."""
    return "\n".join(_Writer(deck).lines()) + "\n"


def write_deck(deck: m.Deck, path: str | Path) -> None:
    """Write ``deck`` as a fixed-format keyword file that reads back field by field.

    Args:
        deck: The deck (from :func:`~.reader.read_deck` or built in code).
        path: The file to write.
    """
    Path(path).write_text(format_deck(deck), encoding="latin-1")


_ARRAY_FIELDS = ("nodes", "sph", "solids", "shells")
_IGNORED = frozenset({"source", "warnings"})


def deck_differences(a: m.Deck, b: m.Deck) -> list[str]:
    """The fields in which two decks differ (empty when they are equal field by field).

    Entities compare by value (not by where they were read), arrays exactly, unsupported blocks
    by keyword and text.
    """
    out: list[str] = []
    for f in dataclasses.fields(m.Deck):
        name = f.name
        if name in _IGNORED:
            continue
        x, y = getattr(a, name), getattr(b, name)
        if name in _ARRAY_FIELDS:
            for g in dataclasses.fields(x):
                if g.name == "where":  # where the cards were read, not what they say
                    continue
                u, v = getattr(x, g.name), getattr(y, g.name)
                if isinstance(u, np.ndarray):
                    same = u.shape == v.shape and bool(np.array_equal(u, v))
                else:
                    same = u == v
                if not same:
                    out.append(f"{name}.{g.name}")
        elif name == "unsupported":
            if [(r.keyword, r.lines) for r in x] != [(r.keyword, r.lines) for r in y]:
                out.append(name)
        elif isinstance(x, dict):
            for key in sorted(set(x) | set(y), key=str):
                if x.get(key) != y.get(key):
                    out.append(f"{name}[{key!r}]: {x.get(key)!r} != {y.get(key)!r}")
        elif isinstance(x, list):
            if len(x) != len(y):
                out.append(f"{name}: {len(x)} != {len(y)} entries")
            out.extend(
                f"{name}[{i}]: {u!r} != {v!r}"
                for i, (u, v) in enumerate(zip(x, y, strict=False))
                if u != v
            )
        elif x != y:
            out.append(f"{name}: {x!r} != {y!r}")
    return out
