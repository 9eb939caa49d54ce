"""What the deck builders share: the issue log, located errors, node sets, initial velocities.

:class:`DeckIssue` is one thing a deck asks that the run does not do as asked; ``_Log``
collects them (or raises in strict mode); :func:`from_card` turns a physics constructor's
refusal into a :class:`~fenics_sph.keyword.KeywordError` naming the card's file, line, keyword
and field. Used by :mod:`fenics_sph.deck.build` (SPH parts, walls) and
:mod:`fenics_sph.deck.fem` (FE parts, contacts).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from fenics_sph.keyword import model as km
from fenics_sph.keyword.errors import KeywordError

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class DeckIssue:
    """Something the deck asks that the run does not do as asked, located in the deck.

    Attributes:
        file: The deck file (or the included file).
        line: The keyword line (0 if unknown).
        keyword: The keyword, without ``*``.
        what: What is not simulated, and what is done instead.
    """

    file: str
    line: int
    keyword: str
    what: str

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}: " if self.line else f"{self.file}: " if self.file else ""
        return f"{where}*{self.keyword}: {self.what}"


class _Log:
    """Collects the issues of one build; raises in strict mode."""

    def __init__(self, deck: km.Deck, strict: bool) -> None:
        self.deck = deck
        self.strict = strict
        self.issues: list[DeckIssue] = []
        self.notes: list[str] = []

    def issue(self, entity: Any, keyword: str, what: str, field_name: str = "") -> None:
        file, line = _where(entity, self.deck, field_name)
        item = DeckIssue(file, line, keyword, what)
        if item in self.issues:
            return
        if self.strict:
            raise KeywordError(f"{what} (strict mode)", file=file, line=line or None,
                               keyword=keyword)  # fmt: skip
        self.issues.append(item)

    def note(self, entity: Any, keyword: str, what: str, field_name: str = "") -> None:
        text = str(DeckIssue(*_where(entity, self.deck, field_name), keyword, what))
        if text not in self.notes:
            self.notes.append(text)


def _where(entity: Any, deck: km.Deck, field_name: str = "") -> tuple[str, int]:
    """The file and line of an entity: its card holding ``field_name``, else its keyword line."""
    origin = getattr(entity, "origin", None)
    if origin is not None:
        return origin.file, origin.line_of(field_name) if field_name else origin.line
    if isinstance(entity, km.RawBlock):
        return entity.file, entity.line
    return deck.source, 0


def _field_in(what: str, entity: Any) -> str | None:
    """The first word of a message that names a field of ``entity``, or None.

    ``"Gruneisen: V0 must be > 0"`` names ``v0`` of an ``*EOS_GRUNEISEN`` card. Only words in
    capitals count, as the manual writes field names: "a" or "n" in a sentence is not the
    field A or N of ``*MAT_JOHNSON_COOK``.
    """
    names = set(getattr(type(entity), "__dataclass_fields__", ())) - {"keyword", "origin"}
    for word in re.findall(r"[A-Za-z][A-Za-z0-9_]*", what):
        if word.isupper() and word.lower() in names:
            return word.lower()
    return None


#: What the physics constructors raise on a value they refuse.
_BUILD_ERRORS = (ValueError, TypeError, ArithmeticError)


@contextmanager
def from_card(entity: Any, deck: km.Deck, field_name: str | None = None) -> Iterator[None]:
    """Build from one card: an error of the physics constructors becomes a located KeywordError.

    A :class:`ValueError`, :class:`TypeError` or :class:`ArithmeticError` raised inside (a
    constructor refusing a value, a division by a zero modulus) is re-raised as a
    :class:`KeywordError` naming the card's file, line and keyword, and the field: ``field_name``
    or the first field of the card the message names. A :class:`KeywordError` passes unchanged.
    """
    try:
        yield
    except KeywordError:
        raise
    except _BUILD_ERRORS as err:
        what = str(err) or type(err).__name__
        name = field_name or _field_in(what, entity)
        raise _fail(entity, deck, what, name) from None


def _fail(entity: Any, deck: km.Deck, what: str, field_name: str | None = None) -> KeywordError:
    file, line = _where(entity, deck)
    origin = getattr(entity, "origin", None)
    if origin is not None and field_name:
        line = origin.line_of(field_name)
    keyword = getattr(entity, "keyword", "") or None
    return KeywordError(what, file=file, line=line or None, keyword=keyword, field=field_name)


def _element_error(deck: km.Deck, kind: str, row: int, field_name: str, what: str) -> KeywordError:
    """An error at the card of row ``row`` of ``deck.sph``, ``deck.solids`` or ``deck.shells``."""
    tables: dict[str, km.SPHElements | km.SolidElements | km.ShellElements] = {
        "sph": deck.sph, "solid": deck.solids, "shell": deck.shells
    }  # fmt: skip
    elements = tables[kind]
    keyword = {"sph": "ELEMENT_SPH", "solid": "ELEMENT_SOLID", "shell": "ELEMENT_SHELL"}[kind]
    file, line = elements.where[row] if row < len(elements.where) else (deck.source, None)
    return KeywordError(what, file=file, line=line, keyword=keyword, field=field_name)


def _node_rows(deck: km.Deck, ids: npt.ArrayLike, entity: Any, what: str) -> np.ndarray:
    rows = deck.nodes.index(ids)
    if (rows < 0).any():
        missing = np.asarray(ids)[rows < 0][:5].tolist()
        raise _fail(entity, deck, f"{what}: node(s) {missing} are not defined by *NODE")
    return rows


def _node_set(deck: km.Deck, sid: int, entity: Any, name: str) -> np.ndarray:
    """Node ids of set ``sid`` (0: every node), (k,) int64."""
    if sid == 0:
        return deck.nodes.ids
    if sid not in deck.node_sets:
        raise _fail(entity, deck, f"node set {sid} is not defined", name)
    return np.asarray(deck.node_sets[sid].ids, dtype=np.int64)


def _in_box(deck: km.Deck, boxid: int, x: FloatArray, entity: Any, name: str) -> np.ndarray:
    """(n,) bool: points x (n, 3) inside box ``boxid`` (all True for 0)."""
    if boxid == 0:
        return np.ones(x.shape[0], dtype=bool)
    if boxid not in deck.boxes:
        raise _fail(entity, deck, f"box {boxid} is not defined by *DEFINE_BOX", name)
    b = deck.boxes[boxid]
    lo = np.array([b.xmn, b.ymn, b.zmn])
    hi = np.array([b.xmx, b.ymx, b.zmx])
    return np.all((x >= lo) & (x <= hi), axis=1)


def _initial_velocity(
    deck: km.Deck, x3: FloatArray, nid: np.ndarray, log: _Log, *, pid: np.ndarray
) -> FloatArray:
    """(n, 3) initial velocities of the particles or FE nodes at x3 (n, 3).

    ``nid`` (n,) are their node ids and ``pid`` (n,) their part ids (for STYP 1 and 2).
    """
    v = np.zeros_like(x3)
    cards = deck.initial_velocities
    order = (km.InitialVelocity, km.InitialVelocityNode, km.InitialVelocityGeneration)
    for kind in order:
        for iv in (c for c in cards if isinstance(c, kind)):
            _VELOCITY[kind](deck, iv, x3, nid, v, log, pid)
    return v


def _iv_set(deck: km.Deck, iv: km.InitialVelocity, x3: FloatArray, nid: np.ndarray,
            v: FloatArray, log: _Log, pid: np.ndarray) -> None:  # fmt: skip
    if iv.icid:
        log.issue(iv, iv.keyword, f"ICID {iv.icid} (local axes) is not supported: the velocity "
                  "is taken in global axes")  # fmt: skip
    if any((iv.vxr, iv.vyr, iv.vzr, iv.vxre, iv.vyre, iv.vzre)):
        log.note(iv, iv.keyword, "rotational velocities ignored (particles have no rotations)")
    inbox = _in_box(deck, iv.boxid, x3, iv, "boxid")
    sel = np.isin(nid, _node_set(deck, iv.nsid, iv, "nsid")) & inbox
    if iv.nsidex:
        ex = np.isin(nid, _node_set(deck, iv.nsidex, iv, "nsidex")) & inbox
        sel &= ~ex
        v[ex] = (iv.vxe, iv.vye, iv.vze)
    v[sel] = (iv.vx, iv.vy, iv.vz)


def _iv_node(deck: km.Deck, iv: km.InitialVelocityNode, x3: FloatArray, nid: np.ndarray,
             v: FloatArray, log: _Log, pid: np.ndarray) -> None:  # fmt: skip
    if iv.icid:
        log.issue(iv, iv.keyword, f"ICID {iv.icid} (local axes) is not supported")
    v[nid == iv.nid] = (iv.vx, iv.vy, iv.vz)


def _iv_generation(deck: km.Deck, iv: km.InitialVelocityGeneration, x3: FloatArray,
                   nid: np.ndarray, v: FloatArray, log: _Log, pid: np.ndarray) -> None:  # fmt: skip
    if iv.icid:
        log.issue(iv, iv.keyword, f"ICID {iv.icid} (local axes) is not supported: the velocity "
                  "is taken in global axes")  # fmt: skip
    if iv.styp == 1:
        if iv.id not in deck.part_sets:
            raise _fail(iv, deck, f"part set {iv.id} is not defined", "id")
        sel = np.isin(pid, np.asarray(deck.part_sets[iv.id].ids))
    elif iv.styp == 2:
        sel = pid == iv.id
    elif iv.styp == 3:
        sel = np.isin(nid, _node_set(deck, iv.id, iv, "id"))
    else:
        raise _fail(iv, deck, f"STYP must be 1, 2 or 3, got {iv.styp}", "styp")
    vel = np.broadcast_to(np.array([iv.vx, iv.vy, iv.vz]), x3.shape).copy()
    if iv.omega:
        axis = np.array([iv.nx, iv.ny, iv.nz])
        if not np.linalg.norm(axis) > 0.0:
            raise _fail(iv, deck, "OMEGA is given but the axis (NX, NY, NZ) is zero", "nx")
        axis /= np.linalg.norm(axis)
        vel += iv.omega * np.cross(axis, x3 - np.array([iv.xc, iv.yc, iv.zc]))
    v[sel] = vel[sel]


_VELOCITY: dict[type, Callable[..., None]] = {
    km.InitialVelocity: _iv_set,
    km.InitialVelocityNode: _iv_node,
    km.InitialVelocityGeneration: _iv_generation,
}
