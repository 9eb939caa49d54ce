"""Read an LS-DYNA keyword deck into the typed model of :mod:`.model`.

Reading happens in two passes. The first walks the keyword blocks in deck order (``*INCLUDE``
files expanded in place, ``*PARAMETER`` values substituted for ``&name`` references) and turns
each block into entities or array rows with a handler chosen from a table: the generic card reader
for the layouts of :data:`.cards.KEYWORDS`, dedicated handlers for nodes, elements, sets, curves
and parameters. The second pass resolves what needs the whole deck: element and set references,
``*SET_..._GENERATE`` ranges, and SPH masses given as volumes (MASS < 0: mass = volume x density
of the part's material).
"""

from __future__ import annotations

import ast
import dataclasses
import math
import operator
import re
import warnings
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, get_type_hints

import numpy as np

from fenics_sph.keyword import model as m
from fenics_sph.keyword.cards import (
    ALIASES,
    ARRAY_LAYOUTS,
    KEYWORDS,
    NOT_SIMULATED,
    ON_DEMAND,
    CardLayout,
    KeywordSpec,
    long_widths,
)
from fenics_sph.keyword.errors import (
    KeywordError,
    TruncatedDeckWarning,
    UnresolvedReferenceWarning,
    UnsupportedKeywordWarning,
)
from fenics_sph.keyword.lexer import (
    Block,
    Line,
    cut_field,
    iter_blocks,
    parse_float,
    parse_int,
    split_card,
)

__all__ = ["parse_deck", "read_deck", "read_raw_block", "resolve_keyword"]

#: Options accepted by the keywords with dedicated handlers.
_HANDLER_OPTIONS: dict[str, frozenset[str]] = {
    "KEYWORD": frozenset(),
    "TITLE": frozenset(),
    "END": frozenset(),
    "PARAMETER": frozenset(),
    "PARAMETER_EXPRESSION": frozenset(),
    "PARAMETER_DUPLICATION": frozenset(),
    "NODE": frozenset(),
    "ELEMENT_SPH": frozenset(),
    "ELEMENT_SOLID": frozenset(),
    "ELEMENT_SHELL": frozenset({"THICKNESS", "BETA", "MCID", "OFFSET", "COMPOSITE"}),
    "SET_NODE_LIST": frozenset({"TITLE", "GENERATE"}),
    "SET_PART_LIST": frozenset({"TITLE", "GENERATE"}),
    "SET_SEGMENT": frozenset({"TITLE"}),
    "DEFINE_CURVE": frozenset({"TITLE"}),
}

#: Unsupported keyword families whose ids are still recorded, so that parts referring to them
#: resolve: prefix -> (deck attribute, whether the second field is a density).
_RECORDED_FAMILIES: dict[str, tuple[str, bool]] = {
    "MAT_": ("materials", True),
    "SECTION_": ("sections", False),
    "EOS_": ("eos", False),
}

_Check = tuple[str, Callable[[Any, Any], bool], str]


def _rule(names: str, ok: Callable[[Any, Any], bool], what: str) -> tuple[_Check, ...]:
    """The same domain for the fields ``names`` (space-separated)."""
    return tuple((n, ok, what) for n in names.split())


def _ge0(names: str) -> tuple[_Check, ...]:
    return _rule(names, lambda v, e: v >= 0, "must be >= 0")


def _gt0(names: str) -> tuple[_Check, ...]:
    return _rule(names, lambda v, e: v > 0, "must be > 0")


def _le0(names: str) -> tuple[_Check, ...]:
    return _rule(names, lambda v, e: v <= 0, "must be <= 0 (a tension cutoff)")


def _one_of(names: str, *allowed: int) -> tuple[_Check, ...]:
    listing = ", ".join(str(a) for a in allowed)
    return _rule(names, lambda v, e: v in allowed, f"must be one of {listing}")


def _box_axis(lo: str, hi: str) -> _Check:
    return (hi, lambda v, e: v >= getattr(e, lo), f"must be >= {lo.upper()}")


_N16 = " ".join(f"eps{i} es{i}" for i in range(1, 17))
_N8 = " ".join(f"eps{i} es{i}" for i in range(1, 9))
_DEATH = ("death", lambda v, e: v >= e.birth, "must be >= BIRTH")
_RO = ("ro", lambda v, e: v > 0, "density must be > 0")
_POISSON = ("pr", lambda v, e: -1.0 < v < 0.5, "Poisson's ratio must be in (-1, 0.5)")
_PLY = (
    *_gt0("ea eb gab"),
    *_ge0("ec gbc gca"),
    (
        "prba",
        lambda v, e: v >= 0 and v * v * e.ea / e.eb < 1.0,
        "must be >= 0 with PRBA^2 EA / EB < 1 (a positive-definite ply stiffness)",
    ),
)

#: The manual's domain of each numeric field, per entity class: (field, predicate(value,
#: entity), what it must be). Checked by :meth:`_Reader.build` on every entity read from cards;
#: fields not listed take any finite value (coordinates, offsets, angles, curve ids, EOS
#: coefficients, ...). A field whose 0 means its default is checked after the default applied.
_CHECKS: dict[type, tuple[_Check, ...]] = {
    m.Part: (*_gt0("pid"), *_ge0("secid mid eosid hgid")),
    m.MatElastic: (_RO, *_gt0("e"), _POISSON, *_ge0("da db k")),
    m.MatPlasticKinematic: (
        _RO,
        *_gt0("e"),
        _POISSON,
        *_ge0("sigy etan src srp fs"),
        ("etan", lambda v, e: v < e.e, "must be < E"),
        ("beta", lambda v, e: 0 <= v <= 1, "must be in [0, 1]"),
        *_one_of("vp", 0, 1),
    ),
    m.MatJohnsonCook: (
        _RO,
        *_gt0("g"),
        *_ge0("e a b n m tm tr epso cp efmin"),
        _POISSON,
        *_le0("pc"),
        *_one_of("spall", 1, 2, 3),
    ),
    m.MatModifiedJohnsonCook: (
        _RO,
        *_gt0("e"),
        _POISSON,
        *_ge0("xsi cp e0dot tr tm t0 b n c m c1 c2 dc pd tc tauc"),
        ("beta", lambda v, e: 0 <= v <= 1, "must be in [0, 1]"),
        ("dc", lambda v, e: v <= 1, "must be <= 1"),
        *_one_of("flag1", 0, 1),
        *_one_of("flag2", 0, 1),
    ),
    m.MatNull: (_RO, *_le0("pc"), *_ge0("mu ym"), _POISSON),
    m.MatElasticPlasticHydro: (_RO, *_ge0(f"g sigy eh fs charl {_N16}"), *_le0("pc")),
    m.MatRigid: (_RO, *_ge0("e"), _POISSON),
    m.MatPiecewiseLinearPlasticity: (
        _RO,
        *_gt0("e"),
        _POISSON,
        *_ge0(f"sigy etan c p {_N8}"),
    ),
    m.MatEnhancedCompositeDamage: (_RO, *_PLY, *_ge0("prca prcb")),
    m.MatLaminatedCompositeFabric: (_RO, *_PLY, *_ge0("prca prcb")),
    m.OtherProperty: (*_ge0("ro"),),
    m.SectionSPH: (
        *_gt0("secid cslh hmin"),
        ("hmax", lambda v, e: v >= e.hmin, "must be >= HMIN"),
        *_ge0("sphini death start"),
        *_one_of("sphkern", 0, 1),
    ),
    m.SectionSolid: (*_gt0("secid"),),
    m.SectionShell: (
        *_gt0("secid shrf"),
        ("nip", lambda v, e: v >= 1, "must be >= 1"),
        *_ge0("t1 t2 t3 t4"),
        *_one_of("icomp", 0, 1),
    ),
    m.EOSLinearPolynomial: (*_gt0("eosid"), *_ge0("v0")),
    m.EOSGruneisen: (
        *_gt0("eosid"),
        ("c", lambda v, e: v > 0, "sound speed must be > 0"),
        *_ge0("s1 gamao v0"),
    ),
    m.EOSTabulated: (*_gt0("eosid"), *_ge0("v0")),
    m.Hourglass: (
        *_gt0("hgid"),
        *_one_of("ihq", *range(11)),
        *_ge0("qm q1 q2 qb_vdc qw"),
    ),
    m.Box: (*_gt0("boxid"), *(_box_axis(f"{a}mn", f"{a}mx") for a in "xyz")),
    m.Curve: (*_gt0("lcid"),),
    m.NodeSet: (*_gt0("sid"),),
    m.PartSet: (*_gt0("sid"),),
    m.SegmentSet: (*_gt0("sid"),),
    m.InitialVelocityGeneration: (*_one_of("styp", 1, 2, 3),),
    m.RigidWallPlanar: (
        *_ge0("offset birth rwksf fric lenl lenm mass"),
        _DEATH,
    ),
    m.BoundarySPCNode: _one_of("dofx dofy dofz dofrx dofry dofrz", 0, 1),
    m.BoundarySPCSet: _one_of("dofx dofy dofz dofrx dofry dofrz", 0, 1),
    m.PrescribedMotionNode: (*_ge0("birth"), _DEATH),
    m.PrescribedMotionSet: (*_ge0("birth"), _DEATH),
    m.ContactNodesToSurface: (
        ("fs", lambda v, e: v >= 0 or v in (-1, -2), "must be >= 0 (or -1, -2: part tables)"),
        *_ge0("fd dc vc vdc bt sfs sfm sst mst sfst sfmt fsf vsf penmax sldthk sldstf"),
        ("dt", lambda v, e: v >= e.bt, "must be >= BT"),
        *_one_of("soft", 0, 1, 2, 4, 6),
        *_gt0("sofscl"),
    ),
    m.ControlSPH: (
        ("ncbs", lambda v, e: v >= 1, "must be >= 1"),
        ("idim", lambda v, e: v in (3, 2, -2), "must be 3, 2 or -2"),
        ("nmneigh", lambda v, e: v >= 1, "must be >= 1"),
        *_one_of("form", *range(17)),
        *_ge0("dt start"),
        *_gt0("maxv"),
        *_one_of("cont deriv ishow icont iavis ithk istab sphsort ishift", 0, 1),
        *_one_of("ini", 0, 1, 2),
        *_one_of("ierod", 0, 1, 2, 3),
        ("isymp", lambda v, e: 0 <= v <= 100, "must be in [0, 100] (percent)"),
        *_ge0("ql"),
    ),
    m.ControlTimestep: (
        ("tssfac", lambda v, e: v > 0, "must be > 0"),
        *_ge0("dtinit tslimt"),
        *_one_of("isdo", 0, 1, 2, 3),
    ),
    m.ControlTermination: (
        *_ge0("endtim endcyc endeng endmas"),
        ("dtmin", lambda v, e: 0 <= v <= 1, "must be in [0, 1] (a fraction of the first step)"),
    ),
    m.ControlBulkViscosity: (*_ge0("q1 q2"), *_one_of("type", 1, -1, 2, -2)),
    m.ControlHourglass: (*_one_of("ihq", *range(1, 11)), *_ge0("qh")),
    m.DatabaseBinaryD3plot: (*_ge0("dt"),),
    m.DatabaseAscii: (*_ge0("dt"),),
}

_Ref = tuple[str, Callable[[Any], str | None]]


def _always(target: str) -> Callable[[Any], str | None]:
    return lambda e: target


#: References to check after reading, per entity class: (field, entity -> deck attribute).
_REFS: dict[type, tuple[_Ref, ...]] = {
    m.InitialVelocity: (
        ("nsid", _always("node_sets")),
        ("nsidex", _always("node_sets")),
        ("boxid", _always("boxes")),
    ),
    m.InitialVelocityGeneration: (
        ("id", lambda e: {1: "part_sets", 2: "parts", 3: "node_sets"}.get(e.styp)),
    ),
    m.InitialVelocityNode: (("nid", _always("nodes")),),
    m.RigidWallPlanar: (
        ("nsid", _always("node_sets")),
        ("nsidex", _always("node_sets")),
        ("boxid", _always("boxes")),
    ),
    m.BoundarySPCNode: (("nid", _always("nodes")),),
    m.BoundarySPCSet: (("nsid", _always("node_sets")),),
    m.PrescribedMotionNode: (("nid", _always("nodes")), ("lcid", _always("curves"))),
    m.PrescribedMotionSet: (("nsid", _always("node_sets")), ("lcid", _always("curves"))),
    m.LoadBody: (("lcid", _always("curves")),),
    m.ContactNodesToSurface: (
        (
            "ssid",
            lambda e: {0: "segment_sets", 2: "part_sets", 3: "parts", 4: "node_sets"}.get(e.sstyp),
        ),
        ("msid", lambda e: {0: "segment_sets", 2: "part_sets", 3: "parts"}.get(e.mstyp)),
        ("sboxid", _always("boxes")),
        ("mboxid", _always("boxes")),
    ),
    m.ControlSPH: (("boxid", _always("boxes")),),
    m.Part: (("hgid", _always("hourglasses")),),
}

_TYPES: dict[type, dict[str, type]] = {}
_ZERO_DEFAULTS: dict[type, dict[str, Any]] = {}
_REQUIRED: dict[type, tuple[str, ...]] = {}
_KINDS = {"int": int, "float": float, "str": str}


def _class_info(cls: type) -> tuple[dict[str, type], dict[str, Any], tuple[str, ...]]:
    """Field types, zero-means-default fields and required fields of a model class (cached)."""
    if cls not in _TYPES:
        hints = get_type_hints(cls)
        types: dict[str, type] = {}
        zero: dict[str, Any] = {}
        required = []
        for f in dataclasses.fields(cls):
            hint = hints[f.name]
            types[f.name] = hint if hint in (int, float, str) else object
            if f.metadata.get("zero_default"):
                zero[f.name] = f.default
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                required.append(f.name)
        _TYPES[cls], _ZERO_DEFAULTS[cls], _REQUIRED[cls] = types, zero, tuple(required)
    return _TYPES[cls], _ZERO_DEFAULTS[cls], _REQUIRED[cls]


def resolve_keyword(name: str) -> tuple[str, tuple[str, ...]] | None:
    """Split a keyword into the base the reader knows and its options.

    ``CONTACT_AUTOMATIC_NODES_TO_SURFACE_ID`` gives ``("CONTACT_AUTOMATIC_NODES_TO_SURFACE",
    ("ID",))``; numbered material aliases give their names (``MAT_003`` ->
    ``MAT_PLASTIC_KINEMATIC``). ``None`` for a keyword (or an option) the reader does not know.
    """
    parts = name.upper().split("_")
    for k in range(len(parts), 0, -1):
        base = "_".join(parts[:k])
        base = ALIASES.get(base, base)
        if base in KEYWORDS:
            allowed = KEYWORDS[base].options
        elif base in _HANDLER_OPTIONS:
            allowed = _HANDLER_OPTIONS[base]
        else:
            continue
        options = tuple(parts[k:])
        if set(options) <= allowed and len(set(options)) == len(options):
            return base, options
    return None


# --------------------------------------------------------------------------- expressions

_BINARY: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
    ast.Mod: operator.mod,
}
_FUNCTIONS: dict[str, Callable[..., float]] = {
    "sin": math.sin,
    "cos": math.cos,
    "tan": math.tan,
    "asin": math.asin,
    "acos": math.acos,
    "atan": math.atan,
    "atan2": math.atan2,
    "sqrt": math.sqrt,
    "exp": math.exp,
    "log": math.log,
    "log10": math.log10,
    "abs": abs,
    "min": min,
    "max": max,
    "int": lambda x: float(int(x)),
    "aint": lambda x: float(int(x)),
    "nint": lambda x: float(round(x)),
    "sign": math.copysign,
}


def _evaluate(text: str, params: Mapping[str, Any]) -> float:
    """Evaluate a ``*PARAMETER_EXPRESSION`` (arithmetic, Fortran ``**``, math functions)."""
    tree = ast.parse(text.strip().replace("&", ""), mode="eval")

    def ev(node: ast.AST) -> float:
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
            return float(node.value)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            v = ev(node.operand)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            return float(_BINARY[type(node.op)](ev(node.left), ev(node.right)))
        if isinstance(node, ast.Name):
            key = node.id.upper()
            if key in params and isinstance(params[key], int | float):
                return float(params[key])
            if node.id.lower() == "pi":
                return math.pi
            raise ValueError(f"undefined parameter {node.id!r}")
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id.lower() in _FUNCTIONS
            and not node.keywords
        ):
            return float(_FUNCTIONS[node.func.id.lower()](*(ev(a) for a in node.args)))
        raise ValueError(f"unsupported expression {ast.unparse(node)!r}")

    value = ev(tree)
    if not math.isfinite(value):
        raise ValueError(f"{text.strip()!r} is not finite")
    return value


# --------------------------------------------------------------------------- reader


class _Reader:
    """State of one read: the deck being built, parameters, row buffers for the arrays."""

    def __init__(self, source: str, *, strict: bool) -> None:
        self.deck = m.Deck(source=source)
        self.strict = strict
        self.long = False
        self.params: dict[str, float | int | str] = {}
        self.unsupported: list[tuple[str, str, int]] = []
        self.not_simulated: dict[str, None] = {}
        self.rows: dict[str, list[Any]] = {
            "node": [],
            "sph": [],
            "solid": [],
            "shell": [],
        }
        self.where: dict[str, list[tuple[str, int]]] = {k: [] for k in self.rows}
        self.ten_node = False
        self.handlers: dict[str, Callable[[Block, tuple[str, ...]], None]] = {
            "KEYWORD": self._keyword,
            "TITLE": self._title,
            "END": lambda b, o: None,
            "PARAMETER": self._parameter,
            "PARAMETER_EXPRESSION": self._parameter_expression,
            "PARAMETER_DUPLICATION": self._parameter_duplication,
            "NODE": self._node,
            "ELEMENT_SPH": self._element_sph,
            "ELEMENT_SOLID": self._element_solid,
            "ELEMENT_SHELL": self._element_shell,
            "SET_NODE_LIST": self._set_list,
            "SET_PART_LIST": self._set_list,
            "SET_SEGMENT": self._set_segment,
            "DEFINE_CURVE": self._curve,
        }

    # ---------------------------------------------------------------- fields

    def convert(self, text: str, kind: type, line: Line, keyword: str, name: str) -> Any:
        """The value of one field's text (``None`` when blank), parameters substituted."""
        s = text.strip()
        if kind is str:
            if s.startswith("&") and s[1:].upper() in self.params:
                return str(self.params[s[1:].upper()])
            return s
        if s.startswith(("&", "-&")):
            negative = s.startswith("-")
            key = s.lstrip("-&").strip().upper()
            if key not in self.params:
                raise KeywordError(
                    f"undefined parameter {s!r}",
                    file=line.file,
                    line=line.number,
                    keyword=keyword,
                    field=name,
                )
            value = self.params[key]
            if isinstance(value, str):
                s = value
            else:
                value = -value if negative else value
                if kind is int:
                    if value != int(value):
                        raise self.error(
                            f"parameter {s!r} = {value!r} is not an integer", line, keyword, name
                        )
                    return int(value)
                return float(value)
        try:
            return parse_int(s) if kind is int else parse_float(s)
        except ValueError as err:
            raise self.error(str(err), line, keyword, name) from None

    @staticmethod
    def error(what: str, line: Line, keyword: str, name: str | None = None) -> KeywordError:
        return KeywordError(what, file=line.file, line=line.number, keyword=keyword, field=name)

    def fields(
        self,
        line: Line,
        layout: CardLayout,
        types: Mapping[str, type],
        keyword: str,
        long: bool,
    ) -> dict[str, Any]:
        """The non-blank fields of one card."""
        widths = long_widths(layout.widths) if long else layout.widths
        if len(layout.fields) == 1 and types.get(layout.fields[0]) is str:
            texts = [line.text[: widths[0]]]  # a title: commas are text, not separators
        else:
            texts = split_card(line.text, widths)
            self.check_cut(line, widths, layout.fields, keyword, types)
        out = {}
        for name, text in zip(layout.fields, texts, strict=True):
            if name:
                value = self.convert(text, types.get(name, float), line, keyword, name)
                if value is not None and value != "":
                    out[name] = value
        return out

    def row(
        self, line: Line, layout: CardLayout, kinds: tuple[type, ...], keyword: str, long: bool
    ) -> list[Any]:
        """All fields of one array card as a list (``None`` where blank)."""
        widths = long_widths(layout.widths) if long else layout.widths
        text = line.text
        if not line.cut and "," not in text and "&" not in text:
            return self._fixed_row(line, widths, kinds, layout.fields, keyword)
        texts = split_card(text, widths)
        self.check_cut(
            line, widths, layout.fields, keyword, dict(zip(layout.fields, kinds, strict=True))
        )
        return [
            self.convert(t, k, line, keyword, n)
            for t, k, n in zip(texts, kinds, layout.fields, strict=True)
        ]

    def _fixed_row(
        self,
        line: Line,
        widths: tuple[int, ...],
        kinds: tuple[type, ...],
        names: tuple[str, ...],
        keyword: str,
    ) -> list[Any]:
        """:meth:`row` of a fixed-format card without parameters that was not cut.

        The mesh tables (``*NODE``, ``*ELEMENT_...``) are most of a large deck and most of the
        time it takes to read: the plain fields (unsigned integers of up to 17 digits, reals
        that Python reads and LS-DYNA would too, blanks) convert here; any other field goes
        through :meth:`convert`, which gives the same value or the same located error.
        """
        text = line.text
        out: list[Any] = []
        start = 0
        for w, kind, name in zip(widths, kinds, names, strict=True):
            s = text[start : start + w].strip()
            start += w
            if not s:
                out.append(None if kind is not str else "")
                continue
            if kind is int:
                if s.isdigit() and s.isascii() and len(s) < 18:
                    out.append(int(s))
                    continue
            elif kind is float and s.isascii() and "_" not in s:
                try:
                    value = float(s)
                except ValueError:
                    pass
                else:
                    if math.isfinite(value):
                        out.append(value)
                        continue
            out.append(self.convert(s, kind, line, keyword, name))
        return out

    def check_cut(
        self,
        line: Line,
        widths: tuple[int, ...],
        names: tuple[str, ...],
        keyword: str,
        types: Mapping[str, type],
    ) -> None:
        """Refuse a number cut by the end of a file that has no ``*END`` (:func:`cut_field`)."""
        k = cut_field(line, widths)
        if k is None or not names[k] or types.get(names[k], float) is str:
            return
        start = sum(widths[:k])
        raise self.error(
            f"the file ends inside this field ({line.text[start:].strip()!r}, "
            f"{len(line.text) - start} of its {widths[k]} columns) with no *END after it: "
            "the deck looks cut short, and the number may have lost digits; complete the "
            "card (and end the deck with *END)",
            line,
            keyword,
            names[k],
        )

    def is_long(self, block: Block) -> bool:
        return self.long if block.long is None else block.long

    # ---------------------------------------------------------------- blocks

    def read(self, blocks: Iterable[Block]) -> m.Deck:
        for block in blocks:
            self.block(block)
        if self.unsupported and self.strict:
            kw, file, line = self.unsupported[0]
            listing = ", ".join(f"*{k} ({f}:{n})" for k, f, n in self.unsupported)
            raise KeywordError(
                f"unsupported keyword (strict mode); the deck has {len(self.unsupported)}: "
                f"{listing}",
                file=file,
                line=line,
                keyword=kw,
            )
        self.finish()
        return self.deck

    def block(self, block: Block) -> None:
        resolved = resolve_keyword(block.keyword)
        if resolved is None:
            self.skip(block)
            return
        base, options = resolved
        if base in NOT_SIMULATED:
            self.not_simulated[block.keyword] = None
        handler = self.handlers.get(base)
        if handler is not None:
            handler(block, options)
        else:
            self.entities(block, base, options)

    def skip(self, block: Block) -> None:
        """Keep an unsupported block verbatim, and the id of an unknown material or section."""
        self.unsupported.append((block.keyword, block.file, block.line))
        head = block.keyword + (f" {block.trailing}" if block.trailing else "")
        self.deck.unsupported.append(
            m.RawBlock(
                head,
                block.file,
                block.line,
                tuple(c.text for c in block.cards),
                tuple(c.number for c in block.cards),
            )
        )
        for prefix, (attr, has_density) in _RECORDED_FAMILIES.items():
            if not block.keyword.startswith(prefix):
                continue
            cards = [c for c in block.cards if c.text.strip()]
            if "TITLE" in block.keyword.split("_") and cards:
                cards = cards[1:]
            if not cards:
                return
            w = 20 if self.is_long(block) else 10
            texts = split_card(cards[0].text, (w, w))
            try:
                pid = parse_int(texts[0])
                ro = parse_float(texts[1]) if has_density else None
            except ValueError:
                return  # unknown layout: its id stays unknown
            if pid is None:
                return
            entity = m.OtherProperty(
                keyword=block.keyword,
                id=pid,
                ro=ro or 0.0,
                origin=m.Source(block.file, block.line, (("id", cards[0].number),)),
            )
            self.store_dict(attr, "id", entity, block)

    def entities(
        self, block: Block, base: str, options: tuple[str, ...], spec: KeywordSpec | None = None
    ) -> None:
        """The generic card reader: entities of ``spec.cls`` from the layouts of a keyword."""
        spec = KEYWORDS[base] if spec is None else spec
        keyword = "_".join((base, *options))
        types, _, required = _class_info(spec.cls)
        layouts = [c for c in spec.cards if c.option is None or c.option in options]
        lines = block.cards
        long = self.is_long(block)
        # Blank lines at the end of a block are not one more (empty) entity.
        end = 1 + max((k for k, ln in enumerate(lines) if ln.text.strip()), default=-1)
        i = 0
        # A keyword with one entity (a control) is given even with no card: all defaults.
        while i < end or (not spec.repeat and i == 0):
            values: dict[str, Any] = dict(spec.fixed)
            where: list[tuple[str, int]] = []
            for layout in layouts:
                if layout.when is not None and not layout.when(values):
                    continue
                if i >= len(lines):
                    break
                got = self.fields(lines[i], layout, types, keyword, long)
                values.update(got)
                where.extend((name, lines[i].number) for name in layout.fields if name)
                i += 1
            src = m.Source(block.file, block.line, tuple(where))
            self.store(spec, self.build(spec.cls, values, keyword, src, required), block)
            if not spec.repeat:
                break

    def build(
        self,
        cls: type,
        values: dict[str, Any],
        keyword: str,
        src: m.Source,
        required: tuple[str, ...] | None = None,
    ) -> Any:
        """An entity from its field values (zero defaults applied, bad values reported)."""
        _, zero, req = _class_info(cls)
        for name in required if required is not None else req:
            if values.get(name) is None:
                raise KeywordError(
                    "required value is blank or missing",
                    file=src.file,
                    line=src.line_of(name),
                    keyword=keyword,
                    field=name,
                )
        for name, default in zero.items():
            if values.get(name) == 0:
                values[name] = default
        entity = cls(keyword=keyword, origin=src, **values)
        for name, ok, what in _CHECKS.get(cls, ()):
            if hasattr(entity, name) and not ok(getattr(entity, name), entity):
                raise KeywordError(
                    f"{what}, got {getattr(entity, name)!r}",
                    file=src.file,
                    line=src.line_of(name),
                    keyword=keyword,
                    field=name,
                )
        return entity

    def store(self, spec: KeywordSpec, entity: Any, block: Block) -> None:
        kind, attr, *key = spec.store.split(":")
        if kind == "dict":
            self.store_dict(attr, key[0], entity, block)
        elif kind == "list":
            getattr(self.deck, attr).append(entity)
        else:
            setattr(self.deck, attr, entity)

    def store_dict(self, attr: str, key: str, entity: Any, block: Block) -> None:
        table = getattr(self.deck, attr)
        ident = getattr(entity, key)
        if ident in table:
            first = _src(table[ident])
            raise KeywordError(
                f"duplicate id {ident} (first defined at {first.file}:{first.line})",
                file=_src(entity).file,
                line=_src(entity).line_of(key),
                keyword=block.keyword,
                field=key,
            )
        table[ident] = entity

    # ---------------------------------------------------------------- control keywords

    def _keyword(self, block: Block, options: tuple[str, ...]) -> None:
        for token in block.trailing.upper().replace(",", " ").split():
            if token.startswith("LONG="):
                self.long = token[5:].startswith("Y")
        self.deck.long_format = self.long

    def _title(self, block: Block, options: tuple[str, ...]) -> None:
        if block.cards:
            self.deck.title = block.cards[0].text[:80].strip()

    def _parameter(self, block: Block, options: tuple[str, ...]) -> None:
        layout = ARRAY_LAYOUTS["PARAMETER"]
        kinds = (str,) * 8
        for line in block.cards:
            texts = self.row(line, layout, kinds, block.keyword, self.is_long(block))
            for j in range(0, 8, 2):
                head, value = texts[j], texts[j + 1]
                if not head:
                    continue
                kind, key = head[0].upper(), head[1:].strip().upper()
                name = layout.fields[j + 1]
                if kind not in "RIC" or not key:
                    raise self.error(
                        f"parameter {head!r} must start with its type R, I or C and a name",
                        line,
                        block.keyword,
                        layout.fields[j],
                    )
                if kind == "C":
                    self.params[key] = value
                    continue
                try:
                    if value.startswith(("&", "-&")):
                        number = self.convert(value, float, line, block.keyword, name)
                    else:
                        number = parse_float(value)
                except ValueError as err:
                    raise self.error(str(err), line, block.keyword, name) from None
                if number is None:
                    raise self.error(f"parameter {key} has no value", line, block.keyword, name)
                if kind == "I":
                    if number != int(number):
                        raise self.error(f"{value!r} is not an integer", line, block.keyword, name)
                    self.params[key] = int(number)
                else:
                    self.params[key] = number
        self.deck.parameters = dict(self.params)

    def _parameter_duplication(self, block: Block, options: tuple[str, ...]) -> None:
        if block.cards:
            kind = (int,)
            self.deck.parameter_duplication = self.row(
                block.cards[0],
                ARRAY_LAYOUTS["PARAMETER_DUPLICATION"],
                kind,
                block.keyword,
                self.is_long(block),
            )[0]

    def _parameter_expression(self, block: Block, options: tuple[str, ...]) -> None:
        layout = ARRAY_LAYOUTS["PARAMETER_EXPRESSION"]
        for line in block.cards:
            head, expr = self.row(line, layout, (str, str), block.keyword, False)
            if not head:
                continue
            kind, key = head[0].upper(), head[1:].strip().upper()
            if kind not in "RI" or not key:
                raise self.error(
                    f"parameter {head!r} must start with R or I and a name",
                    line,
                    block.keyword,
                    "PRMR",
                )
            try:
                value = _evaluate(expr, self.params)
            except (ValueError, SyntaxError, ZeroDivisionError, OverflowError, TypeError) as err:
                raise self.error(
                    f"cannot evaluate {expr!r}: {err}", line, block.keyword, "EXPRESSION"
                ) from None
            self.params[key] = int(value) if kind == "I" else value
        self.deck.parameters = dict(self.params)

    # ---------------------------------------------------------------- arrays

    def _node(self, block: Block, options: tuple[str, ...]) -> None:
        layout = ARRAY_LAYOUTS["NODE"]
        kinds = (int, float, float, float, int, int)
        long = self.is_long(block)
        rows, where = self.rows["node"], self.where["node"]
        for line in block.cards:
            if not line.text.strip():
                continue
            r = self.row(line, layout, kinds, block.keyword, long)
            if r[0] is None:
                raise self.error("required value is blank", line, block.keyword, "NID")
            if r[0] <= 0:
                raise self.error(f"must be an id > 0, got {r[0]}", line, block.keyword, "NID")
            rows.append([0 if v is None else v for v in r])
            where.append((line.file, line.number))

    def _element_sph(self, block: Block, options: tuple[str, ...]) -> None:
        layout = ARRAY_LAYOUTS["ELEMENT_SPH"]
        kinds = (int, int, float, int)
        long = self.is_long(block)
        for line in block.cards:
            if not line.text.strip():
                continue
            nid, pid, mass, nend = self.row(line, layout, kinds, block.keyword, long)
            for value, name in ((nid, "NID"), (pid, "PID"), (mass, "MASS")):
                if value is None:
                    raise self.error("required value is blank", line, block.keyword, name)
            if nid <= 0:
                raise self.error(f"must be a node id > 0, got {nid}", line, block.keyword, "NID")
            if mass == 0:
                raise self.error(
                    "MASS must not be 0 (> 0: a mass, < 0: a volume)", line, block.keyword, "MASS"
                )
            self.rows["sph"].append((nid, pid, mass, nend or 0))
            self.where["sph"].append((line.file, line.number))

    def _element_solid(self, block: Block, options: tuple[str, ...]) -> None:
        one = ARRAY_LAYOUTS["ELEMENT_SOLID"]
        head = ARRAY_LAYOUTS["ELEMENT_SOLID_HEAD"]
        ten = ARRAY_LAYOUTS["ELEMENT_SOLID_NODES"]
        long = self.is_long(block)
        width = 20 if long else 8
        ten_format = "TEN NODE" in block.trailing.upper()
        lines = [c for c in block.cards if c.text.strip()]
        i = 0
        while i < len(lines):
            line = lines[i]
            two_line = ten_format or ("," not in line.text and not line.text[2 * width :].strip())
            if two_line:
                eid, pid = self.row(line, head, (int, int), block.keyword, long)
                if i + 1 >= len(lines):
                    raise self.error(
                        "the card of nodes N1..N10 is missing", line, block.keyword, "N1"
                    )
                nodes = self.row(lines[i + 1], ten, (int,) * 10, block.keyword, long)
                i += 2
                self.ten_node = True
            else:
                eid, pid, *nodes = self.row(line, one, (int,) * 10, block.keyword, long)
                nodes += [0, 0]
                i += 1
            for value, name in ((eid, "EID"), (pid, "PID"), (nodes[0], "N1")):
                if value is None:
                    raise self.error("required value is blank", line, block.keyword, name)
            if eid <= 0:
                raise self.error(f"must be an id > 0, got {eid}", line, block.keyword, "EID")
            self.rows["solid"].append((eid, pid, *(n or 0 for n in nodes)))
            self.where["solid"].append((line.file, line.number))

    def _element_shell(self, block: Block, options: tuple[str, ...]) -> None:
        layout = ARRAY_LAYOUTS["ELEMENT_SHELL"]
        thick_layout = ARRAY_LAYOUTS["ELEMENT_SHELL_THICKNESS"]
        offset_layout = ARRAY_LAYOUTS["ELEMENT_SHELL_OFFSET"]
        comp_layout = ARRAY_LAYOUTS["ELEMENT_SHELL_COMPOSITE"]
        long = self.is_long(block)
        kw = block.keyword
        has_thick = bool({"THICKNESS", "BETA", "MCID"} & set(options))
        lines = block.cards
        opts = "_".join(options)
        i = 0
        while i < len(lines):
            line = lines[i]
            if not line.text.strip():
                i += 1
                continue
            eid, pid, *nodes = self.row(line, layout, (int,) * 10, kw, long)
            i += 1
            for value, name in (
                (eid, "EID"),
                (pid, "PID"),
                (nodes[0], "N1"),
                (nodes[1], "N2"),
                (nodes[2], "N3"),
            ):
                if value is None:
                    raise self.error("required value is blank", line, kw, name)
            if eid <= 0:
                raise self.error(f"must be an id > 0, got {eid}", line, kw, "EID")
            if any(nodes[4:]):
                raise self.error("8-node shells are not supported", line, kw, "N5")
            n4 = nodes[3] or nodes[2]
            thick, beta, offset = [0.0] * 4, 0.0, 0.0
            if has_thick:
                if i >= len(lines):
                    raise self.error("the thickness card is missing", line, kw, "THIC1")
                *thick, beta = (
                    v or 0.0 for v in self.row(lines[i], thick_layout, (float,) * 5, kw, long)
                )
                for j, t in enumerate(thick):
                    if t < 0:
                        raise self.error(f"must be >= 0, got {t!r}", lines[i], kw, f"THIC{j + 1}")
                i += 1
            if "OFFSET" in options:
                if i >= len(lines):
                    raise self.error("the offset card is missing", line, kw, "OFFSET")
                offset = self.row(lines[i], offset_layout, (float,), kw, long)[0] or 0.0
                i += 1
            layers: list[tuple[int, float, float]] = []
            if "COMPOSITE" in options:
                kinds = (int, float, float, int, int, float, float, int)
                while i < len(lines) and _is_composite_card(lines[i].text):
                    r = self.row(lines[i], comp_layout, kinds, kw, long)
                    for j in (0, 4):
                        if r[j]:
                            if not (r[j + 1] or 0.0) > 0:
                                raise self.error(
                                    f"a ply's thickness must be > 0, got {r[j + 1]!r}",
                                    lines[i], kw, f"THICK{j // 4 + 1}",
                                )  # fmt: skip
                            layers.append((r[j], r[j + 1] or 0.0, r[j + 2] or 0.0))
                    i += 1
            self.rows["shell"].append(
                (eid, pid, *nodes[:3], n4, *thick, beta, offset, tuple(layers), opts)
            )
            self.where["shell"].append((line.file, line.number))

    # ---------------------------------------------------------------- sets, curves

    def _set_head(
        self, block: Block, options: tuple[str, ...], cls: type
    ) -> tuple[dict[str, Any], list[tuple[str, int]], int]:
        lines = block.cards
        i = 0
        values: dict[str, Any] = {}
        where: list[tuple[str, int]] = []
        long = self.is_long(block)
        types = _class_info(cls)[0]
        if "TITLE" in options and lines:
            values["title"] = lines[0].text[:80].strip()
            i = 1
        if i < len(lines):
            values.update(
                self.fields(lines[i], ARRAY_LAYOUTS["SET_HEAD"], types, block.keyword, long)
            )
            where.append(("sid", lines[i].number))
            i += 1
        return values, where, i

    def _set_list(self, block: Block, options: tuple[str, ...]) -> None:
        base = "SET_NODE_LIST" if block.keyword.startswith("SET_NODE") else "SET_PART_LIST"
        cls, attr = (
            (m.NodeSet, "node_sets") if base == "SET_NODE_LIST" else (m.PartSet, "part_sets")
        )
        keyword = "_".join((base, *options))
        values, where, i = self._set_head(block, options, cls)
        ids: list[int] = []
        long = self.is_long(block)
        layout = ARRAY_LAYOUTS["SET_IDS"]
        for line in block.cards[i:]:
            r = self.row(line, layout, (int,) * 8, keyword, long)
            ids.extend(v for v in r if v)
        if "GENERATE" in options:
            pairs = []
            for j in range(0, len(ids) - len(ids) % 2, 2):
                beg, end = ids[j], ids[j + 1]
                if end < beg:
                    raise KeywordError(
                        f"range {beg}..{end} ends before it begins",
                        file=block.file,
                        line=block.line,
                        keyword=keyword,
                        field="B1END",
                    )
                pairs.append((beg, end))
            if len(ids) % 2:
                raise KeywordError(
                    f"range starting at {ids[-1]} has no end",
                    file=block.file,
                    line=block.line,
                    keyword=keyword,
                    field="BNEND",
                )
            values["ranges"] = tuple(pairs)
        else:
            values["ids"] = tuple(ids)
        src = m.Source(block.file, block.line, tuple(where))
        entity = self.build(cls, values, keyword, src)
        self.store_dict(attr, "sid", entity, block)

    def _set_segment(self, block: Block, options: tuple[str, ...]) -> None:
        keyword = "_".join(("SET_SEGMENT", *options))
        values, where, i = self._set_head(block, options, m.SegmentSet)
        segs = []
        layout = ARRAY_LAYOUTS["SET_SEGMENT_ROW"]
        long = self.is_long(block)
        for line in block.cards[i:]:
            if not line.text.strip():
                continue
            r = self.row(line, layout, (int,) * 4 + (float,) * 4, keyword, long)
            n = [v or 0 for v in r[:4]]
            if not all(n[:3]):
                raise self.error("a segment needs at least 3 nodes", line, keyword, "N3")
            segs.append((n[0], n[1], n[2], n[3] or n[2]))
        values["segments"] = tuple(segs)
        src = m.Source(block.file, block.line, tuple(where))
        self.store_dict(
            "segment_sets", "sid", self.build(m.SegmentSet, values, keyword, src), block
        )

    def _curve(self, block: Block, options: tuple[str, ...]) -> None:
        keyword = "_".join(("DEFINE_CURVE", *options))
        types = _class_info(m.Curve)[0]
        lines = block.cards
        long = self.is_long(block)
        i = 0
        values: dict[str, Any] = {}
        if "TITLE" in options and lines:
            values["title"] = lines[0].text[:80].strip()
            i = 1
        if i >= len(lines):
            raise KeywordError(
                "the card LCID SIDR SFA ... is missing",
                file=block.file,
                line=block.line,
                keyword=keyword,
                field="LCID",
            )
        values.update(self.fields(lines[i], ARRAY_LAYOUTS["CURVE_HEAD"], types, keyword, long))
        where = (("lcid", lines[i].number),)
        points: list[tuple[float, float]] = []
        for line in lines[i + 1 :]:
            if not line.text.strip():
                continue
            a, o = self.row(line, ARRAY_LAYOUTS["CURVE_POINT"], (float, float), keyword, long)
            a, o = a or 0.0, o or 0.0
            if points and a < points[-1][0]:
                raise self.error(
                    f"abscissa {a!r} is smaller than the previous {points[-1][0]!r}",
                    line,
                    keyword,
                    "A1",
                )
            points.append((a, o))
        if not points:
            raise KeywordError(
                "the curve has no points",
                file=block.file,
                line=block.line,
                keyword=keyword,
                field="A1",
            )
        values["points"] = tuple(points)
        src = m.Source(block.file, block.line, where)
        self.store_dict("curves", "lcid", self.build(m.Curve, values, keyword, src), block)

    # ---------------------------------------------------------------- second pass

    def finish(self) -> None:
        deck = self.deck
        deck.parameters = dict(self.params)
        deck.nodes = self._nodes()
        self._sets()
        self._parts()
        deck.solids = self._solids()
        deck.shells = self._shells()
        deck.sph = self._sph()
        self._refs()
        deck.not_simulated = sorted(self.not_simulated)
        if self.unsupported:
            listing = "; ".join(f"*{k} ({f}:{n})" for k, f, n in self.unsupported)
            warnings.warn(
                f"{deck.source}: {len(self.unsupported)} unsupported keywords were skipped: "
                f"{listing}",
                UnsupportedKeywordWarning,
                stacklevel=4,
            )
        if deck.warnings:
            warnings.warn(
                f"{deck.source}: references not resolved (strict=False): "
                + "; ".join(deck.warnings),
                UnresolvedReferenceWarning,
                stacklevel=4,
            )

    def missing(self, what: str, file: str, line: int, keyword: str, name: str) -> None:
        """A reference to an id the deck does not define.

        An error, except with ``strict`` off where the id may live elsewhere: unsupported keywords
        were skipped (they may define it), or the deck has no ``*PART`` at all (a mesh file meant
        to be included); then it is recorded in ``Deck.warnings``.
        """
        if not self.strict and (self.unsupported or not self.deck.parts):
            self.deck.warnings.append(f"{file}:{line}: *{keyword}: field {name.upper()}: {what}")
            return
        raise KeywordError(what, file=file, line=line, keyword=keyword, field=name)

    def _nodes(self) -> m.Nodes:
        rows = self.rows["node"]
        if not rows:
            return m.Nodes(
                np.zeros(0, np.int64),
                np.zeros((0, 3)),
                np.zeros(0, np.int64),
                np.zeros(0, np.int64),
            )
        ids = np.array([r[0] for r in rows], dtype=np.int64)
        coords = np.array([r[1:4] for r in rows], dtype=np.float64)
        tc = np.array([r[4] for r in rows], dtype=np.int64)
        rc = np.array([r[5] for r in rows], dtype=np.int64)
        self._unique(ids, "node", "NODE", "NID")
        return m.Nodes(ids, coords, tc, rc)

    def _unique(self, ids: np.ndarray, kind: str, keyword: str, name: str) -> None:
        order = np.argsort(ids, kind="stable")
        dup = np.nonzero(ids[order][1:] == ids[order][:-1])[0]
        if len(dup):
            first, second = order[dup[0]], order[dup[0] + 1]
            f0, l0 = self.where[kind][first]
            f1, l1 = self.where[kind][second]
            raise KeywordError(
                f"duplicate id {ids[second]} (first defined at {f0}:{l0})",
                file=f1,
                line=l1,
                keyword=keyword,
                field=name,
            )

    def _check_nodes(
        self, refs: np.ndarray, kind: str, keyword: str, names: tuple[str, ...]
    ) -> None:
        """Every nonzero entry of ``refs`` (n, k) is a node id."""
        nodes = self.deck.nodes
        flat = refs.reshape(len(refs), -1)
        index = nodes.index(flat.ravel()).reshape(flat.shape)
        bad = np.argwhere((index < 0) & (flat != 0))
        if len(bad):
            row, col = bad[0]
            file, line = self.where[kind][row]
            raise KeywordError(
                f"node {flat[row, col]} is not defined",
                file=file,
                line=line,
                keyword=keyword,
                field=names[col],
            )

    def _check_parts(
        self, pids: np.ndarray, kind: str, keyword: str, section: tuple[type, ...]
    ) -> None:
        for pid in np.unique(pids):
            row = int(np.argmax(pids == pid))
            file, line = self.where[kind][row]
            part = self.deck.parts.get(int(pid))
            if part is None:
                self.missing(f"part {pid} is not defined", file, line, keyword, "PID")
                continue
            sec = self.deck.sections[part.secid]
            if not isinstance(sec, (*section, m.OtherProperty)):
                raise KeywordError(
                    f"part {pid} has a *{sec.keyword} section, not a "
                    + " or ".join(
                        "*" + re.sub(r"(?<=[a-z])(?=[A-Z])", "_", c.__name__).upper()
                        for c in section
                    ),
                    file=file,
                    line=line,
                    keyword=keyword,
                    field="PID",
                )

    def _solids(self) -> m.SolidElements:
        rows = self.rows["solid"]
        if not rows:
            return m.SolidElements(
                np.zeros(0, np.int64),
                np.zeros(0, np.int64),
                np.zeros((0, 10), np.int64),
                np.zeros(0, np.int64),
            )
        a = np.array(rows, dtype=np.int64)
        eid, pid, nodes = a[:, 0], a[:, 1], a[:, 2:]
        self._unique(eid, "solid", "ELEMENT_SOLID", "EID")
        self._check_nodes(nodes, "solid", "ELEMENT_SOLID", tuple(f"N{k}" for k in range(1, 11)))
        self._check_parts(pid, "solid", "ELEMENT_SOLID", (m.SectionSolid,))
        corner = np.sort(nodes[:, :8], axis=1)
        distinct = 1 + np.count_nonzero(np.diff(corner, axis=1), axis=1)
        distinct -= np.any(corner == 0, axis=1)  # blank corners are not nodes
        shape = distinct.copy()
        tet10 = np.all(nodes != 0, axis=1)
        shape[tet10] = m.SolidShape.TET10
        bad = np.nonzero(~np.isin(shape, [int(s) for s in m.SolidShape]))[0]
        if len(bad):
            file, line = self.where["solid"][bad[0]]
            raise KeywordError(
                f"element {eid[bad[0]]} has {distinct[bad[0]]} distinct nodes "
                "(not a hexahedron, pentahedron, pyramid or tetrahedron)",
                file=file,
                line=line,
                keyword="ELEMENT_SOLID",
                field="N1",
            )
        return m.SolidElements(
            eid, pid, nodes, shape.astype(np.int64), self.ten_node, tuple(self.where["solid"])
        )

    def _shells(self) -> m.ShellElements:
        rows = self.rows["shell"]
        if not rows:
            return m.ShellElements(
                np.zeros(0, np.int64),
                np.zeros(0, np.int64),
                np.zeros((0, 4), np.int64),
                np.zeros((0, 4)),
                np.zeros(0),
                np.zeros(0),
                (),
                (),
            )
        ints = np.array([r[:6] for r in rows], dtype=np.int64)
        reals = np.array([r[6:12] for r in rows], dtype=np.float64)
        eid, pid, nodes = ints[:, 0], ints[:, 1], ints[:, 2:6]
        self._unique(eid, "shell", "ELEMENT_SHELL", "EID")
        self._check_nodes(nodes, "shell", "ELEMENT_SHELL", ("N1", "N2", "N3", "N4"))
        self._check_parts(pid, "shell", "ELEMENT_SHELL", (m.SectionShell,))
        for row, r in enumerate(rows):
            for mid, _, _ in r[12]:
                if mid not in self.deck.materials:
                    file, line = self.where["shell"][row]
                    raise KeywordError(
                        f"material {mid} of a ply is not defined",
                        file=file,
                        line=line,
                        keyword="ELEMENT_SHELL_COMPOSITE",
                        field="MID1",
                    )
        return m.ShellElements(
            eid,
            pid,
            nodes,
            reals[:, :4],
            reals[:, 4],
            reals[:, 5],
            tuple(r[12] for r in rows),
            tuple(r[13] for r in rows),
            tuple(self.where["shell"]),
        )

    def _generate_sph(self) -> None:
        """Expand NEND: one particle, with the card's PID and MASS, per node NID..NEND defined."""
        rows, where = self.rows["sph"], self.where["sph"]
        if not any(r[3] > r[0] for r in rows):
            return
        ids = np.sort(self.deck.nodes.ids)
        out_rows, out_where = [], []
        for r, w in zip(rows, where, strict=True):
            nid, pid, mass, nend = r
            if nend <= nid:
                out_rows.append(r)
                out_where.append(w)
                continue
            lo, hi = np.searchsorted(ids, nid, "left"), np.searchsorted(ids, nend, "right")
            if hi <= lo:
                raise KeywordError(
                    f"no node is defined in NID..NEND = {nid}..{nend}",
                    file=w[0],
                    line=w[1],
                    keyword="ELEMENT_SPH",
                    field="NEND",
                )
            out_rows.extend((k, pid, mass, 0) for k in ids[lo:hi].tolist())
            out_where.extend([w] * (hi - lo))
        self.rows["sph"], self.where["sph"] = out_rows, out_where

    def _sph(self) -> m.SPHElements:
        self._generate_sph()
        rows = self.rows["sph"]
        if not rows:
            i = np.zeros(0, np.int64)
            return m.SPHElements(i, i.copy(), np.zeros(0), np.zeros(0), i.copy())
        nid = np.array([r[0] for r in rows], dtype=np.int64)
        pid = np.array([r[1] for r in rows], dtype=np.int64)
        mass_in = np.array([r[2] for r in rows], dtype=np.float64)
        nend = np.array([r[3] for r in rows], dtype=np.int64)
        self._unique(nid, "sph", "ELEMENT_SPH", "NID")
        self._check_nodes(nid[:, None], "sph", "ELEMENT_SPH", ("NID",))
        self._check_parts(pid, "sph", "ELEMENT_SPH", (m.SectionSPH,))
        density = np.zeros(len(rows))
        for p in np.unique(pid[mass_in < 0]):
            part = self.deck.parts.get(int(p))
            ro = self.deck.materials[part.mid].ro if part is not None else 0.0
            row = int(np.argmax((pid == p) & (mass_in < 0)))
            if ro <= 0:
                file, line = self.where["sph"][row]
                raise KeywordError(
                    f"MASS < 0 is a volume, but part {p} has no material density to turn it "
                    "into a mass",
                    file=file,
                    line=line,
                    keyword="ELEMENT_SPH",
                    field="MASS",
                )
            density[pid == p] = ro
        mass = np.where(mass_in < 0, -mass_in * density, mass_in)
        if not np.all(np.isfinite(mass)):
            row = int(np.argmax(~np.isfinite(mass)))
            file, line = self.where["sph"][row]
            raise KeywordError(
                f"volume {-mass_in[row]!r} x density overflows",
                file=file,
                line=line,
                keyword="ELEMENT_SPH",
                field="MASS",
            )
        return m.SPHElements(nid, pid, mass_in, mass, nend, tuple(self.where["sph"]))

    def _parts(self) -> None:
        deck = self.deck
        for part in deck.parts.values():
            src = _src(part)
            for name, table, what in (
                ("secid", deck.sections, "section"),
                ("mid", deck.materials, "material"),
                ("eosid", deck.eos, "EOS"),
            ):
                ident = getattr(part, name)
                if (ident or name != "eosid") and ident not in table:
                    raise KeywordError(
                        f"{what} {ident} of part {part.pid} is not defined",
                        file=src.file,
                        line=src.line_of(name),
                        keyword=part.keyword,
                        field=name,
                    )

    def _sets(self) -> None:
        deck = self.deck
        for sid, ns in list(deck.node_sets.items()):
            if ns.ranges:
                ids = deck.nodes.ids
                keep = np.zeros(len(ids), bool)
                for beg, end in ns.ranges:
                    keep |= (ids >= beg) & (ids <= end)
                deck.node_sets[sid] = dataclasses.replace(
                    ns, ids=tuple(np.unique(ids[keep]).tolist())
                )
            elif ns.ids:
                index = deck.nodes.index(np.array(ns.ids))
                if np.any(index < 0):
                    bad = ns.ids[int(np.argmax(index < 0))]
                    raise KeywordError(
                        f"node {bad} of set {sid} is not defined",
                        file=_src(ns).file,
                        line=_src(ns).line,
                        keyword=ns.keyword,
                        field="NID",
                    )
        for sid, ps in list(deck.part_sets.items()):
            if ps.ranges:
                pids = np.array(sorted(deck.parts), dtype=np.int64)
                keep = np.zeros(len(pids), bool)
                for beg, end in ps.ranges:
                    keep |= (pids >= beg) & (pids <= end)
                deck.part_sets[sid] = dataclasses.replace(ps, ids=tuple(pids[keep].tolist()))
            for pid in ps.ids:
                if pid not in deck.parts:
                    self.missing(
                        f"part {pid} of set {sid} is not defined",
                        _src(ps).file,
                        _src(ps).line,
                        ps.keyword,
                        "PID",
                    )
        for sid, gs in deck.segment_sets.items():
            flat = np.array(gs.segments, dtype=np.int64).ravel()
            index = deck.nodes.index(flat)
            if np.any(index < 0):
                bad = flat[int(np.argmax(index < 0))]
                raise KeywordError(
                    f"node {bad} of segment set {sid} is not defined",
                    file=_src(gs).file,
                    line=_src(gs).line,
                    keyword=gs.keyword,
                    field="N1",
                )

    def _refs(self) -> None:
        deck = self.deck
        node_ids = set(deck.nodes.ids.tolist())
        entities: list[Any] = [
            *deck.initial_velocities,
            *deck.rigid_walls,
            *deck.spcs,
            *deck.prescribed_motions,
            *deck.body_loads,
            *deck.contacts,
            *deck.parts.values(),
        ]
        if deck.control_sph.keyword:
            entities.append(deck.control_sph)
        for e in entities:
            for name, target_of in _REFS.get(type(e), ()):
                ident = getattr(e, name)
                target = target_of(e)
                if not ident or target is None:
                    continue
                exists = ident in node_ids if target == "nodes" else ident in getattr(deck, target)
                if not exists:
                    what = target.removesuffix("s").replace("_", " ")
                    self.missing(
                        f"{what} {ident} is not defined",
                        _src(e).file,
                        _src(e).line_of(name),
                        e.keyword,
                        name,
                    )


def _src(entity: Any) -> m.Source:
    """Where an entity was read (``<model>``, line 0, for entities built in code)."""
    return entity.origin if entity.origin is not None else m.Source("<model>", 0)


def _is_composite_card(text: str) -> bool:
    """Whether a line after a composite shell's cards is one more ply card (not the next element).

    A ply card has THICK1, a real, in columns 11-20; an element card has integer node ids there.
    """
    piece = text[10:20].strip().lower()
    return (bool(piece) and ("." in piece or "e" in piece)) or "," in text


def read_raw_block(raw: m.RawBlock, deck: m.Deck) -> list[Any]:
    """The entities of a kept block whose keyword is in :data:`~.cards.ON_DEMAND`.

    The deck reader keeps such blocks verbatim (``Deck.unsupported``, with an ``OtherProperty``
    stand-in); the FE builders read them with this when they need their fields.

    Args:
        raw: The kept block.
        deck: The deck it belongs to (its parameters and long format apply).

    Returns:
        The entities of the block, in order.

    Raises:
        KeywordError: The keyword is not one read on demand, or a field is bad (located at
            the card's line when the block kept its line numbers, else at its keyword line).
    """
    keyword = raw.keyword.split()[0].upper() if raw.keyword.strip() else ""
    parts = keyword.split("_")
    for k in range(len(parts), 0, -1):
        base = "_".join(parts[:k])
        spec = ON_DEMAND.get(base)
        options = tuple(parts[k:])
        if spec is not None and set(options) <= spec.options:
            break
    else:
        raise KeywordError(f"*{keyword} is not read on demand", file=raw.file, line=raw.line,
                           keyword=keyword)  # fmt: skip
    reader = _Reader(raw.file, strict=False)
    reader.long = deck.long_format
    reader.params = dict(deck.parameters)
    block = Block(keyword, "", raw.file, raw.line, None,
                  [Line(text, raw.file, n) for text, n in zip(raw.lines, raw.numbers
                   or [raw.line] * len(raw.lines), strict=True)])  # fmt: skip
    reader.entities(block, base, options, spec)
    _, attr, *_ = spec.store.split(":")
    return list(getattr(reader.deck, attr).values())


def read_deck(path: str | Path, *, strict: bool = False) -> m.Deck:
    """Read an LS-DYNA keyword deck.

    Args:
        path: The deck file (``.k``, ``.key``, ``.dyn``); ``*INCLUDE`` files are found relative
            to the file that includes them.
        strict: Raise on unsupported keywords (and on references an unsupported keyword might
            have satisfied) instead of warning.

    Returns:
        The deck, with every reference checked and SPH masses resolved.

    Raises:
        KeywordError: ``file:line: *KEYWORD: field NAME: what is wrong``.

    Warns:
        UnsupportedKeywordWarning: Once, listing every skipped keyword with its line.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="latin-1")
    except OSError as err:
        raise KeywordError(f"cannot read the deck: {err.strerror or err}", file=str(p)) from None
    return parse_deck(text, source=str(p), strict=strict)


def parse_deck(text: str, *, source: str = "<deck>", strict: bool = False) -> m.Deck:
    """Read a keyword deck held in memory; ``source`` names it in messages and locates includes.

    See :func:`read_deck` for the arguments and errors.
    """
    reader = _Reader(source, strict=strict)
    missing_end: list[tuple[str, int]] = []
    deck = reader.read(iter_blocks(Path(source), text=text, missing_end=missing_end))
    for file, line in missing_end:
        what = (
            "the file ends without *END: LS-DYNA reads it to its end, but a file cut short (a "
            "copy, a quota) runs with what is left; end it with *END"
        )
        if strict:
            raise KeywordError(f"{what} (strict mode)", file=file, line=line, keyword="END")
        text_ = f"{file}:{line}: *END: {what}"
        deck.warnings.append(text_)
        warnings.warn(text_, TruncatedDeckWarning, stacklevel=3)
    return deck
