"""Lines, keyword blocks, fields and numbers of LS-DYNA keyword decks.

The lexer knows nothing about the meaning of keywords: it turns files into :class:`Block` objects
(a keyword line and its data cards, comments removed, ``*INCLUDE`` expanded in place, reading of a
file stopped at its ``*END``) and converts field text into numbers the way LS-DYNA does:

- fixed-width cards are sliced by column, never split on white space (``4000.0002.0000e+11`` is
  two fields of ten);
- a comma anywhere in a data line makes that line free format (fields separated by commas);
- Fortran numbers are accepted: exponents without ``E`` (``8.90000-3``), ``D`` exponents, leading
  dots (``.44736E-02``), upper or lower case.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from fenics_sph.keyword.errors import KeywordError

__all__ = [
    "Block",
    "Line",
    "check_text",
    "cut_field",
    "format_float",
    "iter_blocks",
    "parse_float",
    "parse_int",
    "split_card",
    "split_lines",
]

_NUMBER = re.compile(r"([+-]?)(\d+\.?\d*|\.\d+)(?:[eEdD]([+-]?\d+)|([+-]\d+))?")
_MAX_INT = 2**62
_MAX_INCLUDE_DEPTH = 20


@dataclass(frozen=True, slots=True)
class Line:
    """One data line (card) of a deck.

    Attributes:
        text: The line without its end-of-line characters.
        file: The file it was read from.
        number: Its 1-based line number in ``file``.
        cut: The line is the last of a file that ends there without an end of line and without
            ``*END``: a field it ends inside may have been cut (``1.092735e-0``).
    """

    text: str
    file: str
    number: int
    cut: bool = False


@dataclass(slots=True)
class Block:
    """A keyword line and the data lines that follow it, up to the next keyword.

    Attributes:
        keyword: The keyword, upper case, without ``*`` and without a ``+``/``-`` format suffix.
        trailing: Text after the keyword on its line (``*CONTROL_SPH   carte de control``).
        file: The file of the keyword line.
        line: The 1-based line number of the keyword line.
        long: ``True`` for a ``+`` suffix (20-character fields), ``False`` for ``-``, else
            ``None`` (the deck's ``*KEYWORD LONG=`` setting applies).
        cards: The data lines, comments removed, blank lines kept (a blank card is a card).
    """

    keyword: str
    trailing: str
    file: str
    line: int
    long: bool | None = None
    cards: list[Line] = field(default_factory=list)


def parse_float(text: str) -> float | None:
    """Convert the text of a real field; ``None`` when it is blank.

    Raises:
        ValueError: For text that is not a number, or a number that overflows.
    """
    s = text.strip()
    if not s:
        return None
    try:  # fast path: Python's own syntax, minus what LS-DYNA would not accept
        value = float(s)
    except ValueError:
        pass
    else:
        if math.isfinite(value) and "_" not in s and s.isascii():
            return value
    m = _NUMBER.fullmatch(s)
    if m is None:
        raise ValueError(f"{s!r} is not a number")
    sign, mantissa, exp_e, exp_f = m.groups()
    exponent = exp_e if exp_e is not None else exp_f
    value = float(f"{sign}{mantissa}e{exponent}") if exponent is not None else float(s)
    if not math.isfinite(value):
        raise ValueError(f"{s!r} is out of the range of a double")
    return value


def parse_int(text: str) -> int | None:
    """Convert the text of an integer field; ``None`` when it is blank.

    A real with an integral value (``1.``, ``0.0``, ``1e3``) is accepted, as LS-DYNA does.

    Raises:
        ValueError: For text that is not an integer.
    """
    s = text.strip()
    if not s:
        return None
    if s.isdigit() or (s[0] in "+-" and s[1:].isdigit()):
        value = int(s)
    else:
        try:
            real = parse_float(s)
        except ValueError:
            raise ValueError(f"{s!r} is not an integer") from None
        if real is None or real != int(real):
            raise ValueError(f"{s!r} is not an integer")
        value = int(real)
    if abs(value) >= _MAX_INT:
        raise ValueError(f"{s!r} is out of the integer range")
    return value


def format_float(value: float, width: int) -> str | None:
    """The shortest text of at most ``width`` characters that reads back as exactly ``value``.

    Tries the plain decimal, the ``1.5e-3`` form and LS-DYNA's Fortran forms (``1.5-3``,
    ``.15-2``); returns ``None`` when no form fits.
    """
    if value == 0.0:
        return "0.0" if width >= 3 else "0"
    r = repr(float(value))
    sign = "-" if value < 0 else ""
    digits, e10 = _shortest_sci(abs(value))
    m1 = f"{digits[0]}.{digits[1:]}"
    candidates = [
        r,
        f"{sign}{m1}e{e10}",
        f"{sign}{m1}{e10:+d}",
        f"{sign}.{digits}{e10 + 1:+d}",
        f"{sign}{digits}e{e10 - len(digits) + 1}",
    ]
    if r.lstrip("-").startswith("0."):
        candidates.append(r.replace("0.", ".", 1))
    if len(r) <= width:
        return r  # the plain form reads best
    best = None
    for c in candidates[1:]:
        if len(c) <= width and (best is None or len(c) < len(best)):
            try:
                ok = parse_float(c) == value
            except ValueError:
                ok = False
            if ok:
                best = c
    return best


def _shortest_sci(value: float) -> tuple[str, int]:
    """The shortest significant digits and decimal exponent of a positive finite ``value``."""
    m = re.fullmatch(r"(\d+)(?:\.(\d*))?(?:e([+-]?\d+))?", repr(value))
    if m is None:  # repr of a positive finite float always matches
        raise ValueError(f"cannot format {value!r}")
    ipart, fpart, exp = m.group(1), m.group(2) or "", int(m.group(3) or 0)
    digits = (ipart + fpart).lstrip("0")
    lead_zeros = len(ipart + fpart) - len((ipart + fpart).lstrip("0"))
    e10 = len(ipart) - 1 - lead_zeros + exp
    digits = digits.rstrip("0") or "0"
    return digits, e10


def cut_field(line: Line, widths: tuple[int, ...]) -> int | None:
    """The field a cut last line ends inside (:attr:`Line.cut`), or ``None``.

    Only fixed-format cards can tell: a line that ends strictly inside a field's columns, with
    text in them, may have lost the rest of that field's number.
    """
    if not line.cut or "," in line.text:
        return None
    end = len(line.text)
    start = 0
    for k, w in enumerate(widths):
        if start < end < start + w and line.text[start:end].strip():
            return k
        start += w
    return None


def split_card(text: str, widths: tuple[int, ...]) -> list[str]:
    """Cut a data line into field texts: by commas if it has one, else by column widths.

    Returns one text per width (``""`` for fields beyond the end of the line).
    """
    if "," in text:
        parts = text.split(",")
        parts += [""] * (len(widths) - len(parts))
        return parts[: len(widths)]
    out = []
    start = 0
    for w in widths:
        out.append(text[start : start + w])
        start += w
    return out


def split_lines(text: str) -> list[str]:
    r"""The lines of a deck: split at ``\n`` only, a ``\r`` before it dropped.

    Not :meth:`str.splitlines`, which also breaks at form feeds, vertical tabs, 0x1C-0x1E and
    0x85 (a cp1252 ellipsis read as latin-1): LS-DYNA's line numbers, and its cards, are those
    of the ``\n``. A final ``\n`` ends the last line; it does not start an empty one.
    """
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return [ln[:-1] if ln.endswith("\r") else ln for ln in lines]


def check_text(text: str, file: str) -> None:
    """Refuse a file that is not a keyword deck: empty, UTF-16, binary, or without a keyword.

    Args:
        text: The file's content, decoded as latin-1 (every byte one character).
        file: Its name, for the message.

    Raises:
        KeywordError: Saying what the file is instead.
    """
    if not text.strip():
        raise KeywordError("the file is empty (an LS-DYNA deck starts with *KEYWORD)", file=file)
    head = text[:4096]
    if head.startswith(("\xff\xfe", "\xfe\xff")) or head.count("\x00") > len(head) // 4:
        raise KeywordError(
            "the file is UTF-16 encoded: save it as ASCII (or UTF-8) text, as LS-DYNA reads",
            file=file,
        )
    nul = text.find("\x00")
    if nul >= 0:
        raise KeywordError(
            "the file holds NUL bytes: a binary file (a d3plot, a zip?), not a keyword deck",
            file=file,
            line=text.count("\n", 0, nul) + 1,
        )
    if not any(ln.startswith("*") for ln in split_lines(text)):
        raise KeywordError(
            "no keyword line (a line starting with *) in the file: not an LS-DYNA keyword deck",
            file=file,
        )


def iter_blocks(
    path: Path, *, text: str | None = None, missing_end: list[tuple[str, int]] | None = None
) -> Iterator[Block]:
    """The keyword blocks of a deck file, with ``*INCLUDE`` files expanded in place.

    Args:
        path: The deck file; includes are found relative to the including file's folder.
        text: The deck's content, when it is already in memory (``path`` then only names it).
        missing_end: If given, receives ``(file, last line)`` of each file (the deck or an
            include) that ends without ``*END``.

    Raises:
        KeywordError: A file that is not a keyword deck (:func:`check_text`), an include file
            that cannot be read, or includes nested too deeply.
    """
    yield from _blocks(path, text, 0, missing_end if missing_end is not None else [])


def _blocks(
    path: Path, text: str | None, depth: int, missing_end: list[tuple[str, int]]
) -> Iterator[Block]:
    name = str(path)
    if text is None:
        text = path.read_text(encoding="latin-1")
    text = text.removeprefix("\xef\xbb\xbf")  # a UTF-8 byte-order mark
    check_text(text, name)
    lines = split_lines(text)
    # A file that stops without *END and without a final end of line may be cut in its last card.
    last_cut = not text.endswith("\n")
    block: Block | None = None
    for number, raw in enumerate(lines, start=1):
        if raw.startswith("$"):
            continue
        if raw.startswith("*"):
            if block is not None:
                if block.keyword == "INCLUDE":
                    yield from _include(block, path, depth, missing_end)
                else:
                    yield block
            block = _keyword_block(raw, name, number)
            if block.keyword == "END":
                yield block
                return
            continue
        if block is not None:
            block.cards.append(Line(raw, name, number, last_cut and number == len(lines)))
    missing_end.append((name, len(lines)))
    if block is not None:
        if block.keyword == "INCLUDE":
            yield from _include(block, path, depth, missing_end)
        else:
            yield block


def _keyword_block(raw: str, file: str, number: int) -> Block:
    token, _, trailing = raw[1:].partition(" ")
    token = token.strip().upper()
    long: bool | None = None
    first, _, rest = trailing.strip().partition(" ")
    if first in ("+", "-"):  # "*NODE +": the format suffix may stand apart
        token, trailing = token + first, rest
    if token.endswith("+"):
        token, long = token[:-1], True
    elif token.endswith("-"):
        token, long = token[:-1], False
    return Block(token, trailing.strip(), file, number, long)


def _include(
    block: Block, path: Path, depth: int, missing_end: list[tuple[str, int]]
) -> Iterator[Block]:
    names: list[tuple[str, Line]] = []
    pending = ""
    for card in block.cards:
        piece = card.text.rstrip()
        if not piece and not pending:
            continue
        if piece.endswith(" +"):  # a long file name continued on the next line
            pending += piece[:-2]
            continue
        names.append(((pending + piece).strip(), card))
        pending = ""
    for fname, card in names:
        if depth >= _MAX_INCLUDE_DEPTH:
            raise KeywordError(
                f"includes nested deeper than {_MAX_INCLUDE_DEPTH} (a cycle?)",
                file=card.file,
                line=card.number,
                keyword=block.keyword,
                field="FILENAME",
            )
        target = Path(fname)
        if not target.is_absolute():
            target = path.parent / target
        try:
            content = target.read_text(encoding="latin-1")
        except (OSError, ValueError) as err:
            raise KeywordError(
                f"cannot read include file {fname!r}: {getattr(err, 'strerror', None) or err}",
                file=card.file,
                line=card.number,
                keyword=block.keyword,
                field="FILENAME",
            ) from None
        for inner in _blocks(target, content, depth + 1, missing_end):
            if inner.keyword != "END":
                yield inner
