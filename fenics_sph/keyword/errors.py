"""Errors and warnings of the LS-DYNA keyword reader."""

from __future__ import annotations

__all__ = [
    "KeywordError",
    "TruncatedDeckWarning",
    "UnresolvedReferenceWarning",
    "UnsupportedKeywordWarning",
]


class KeywordError(ValueError):
    """A keyword deck that cannot be read, located to the file, line, keyword and field.

    The message reads ``file:line: *KEYWORD: field NAME: what is wrong``; the location parts that
    are unknown are left out (``file: what is wrong`` for what concerns the whole file).

    Args:
        what: What is wrong, for a person to act on (quote the offending text).
        file: The file that holds the line (an included file names itself, not its includer).
        line: 1-based line number in ``file``.
        keyword: The keyword the line belongs to, without the ``*``.
        field: The LS-DYNA field name, e.g. ``"CSLH"``.
    """

    def __init__(
        self,
        what: str,
        *,
        file: str | None = None,
        line: int | None = None,
        keyword: str | None = None,
        field: str | None = None,
    ) -> None:
        self.what = what
        self.file = file
        self.line = line
        self.keyword = keyword
        self.field = field
        super().__init__(self._format())

    def _format(self) -> str:
        parts = []
        if self.line is not None:
            parts.append(f"{self.file or '<deck>'}:{self.line}")
        elif self.file is not None:
            parts.append(self.file)
        if self.keyword:
            parts.append(f"*{self.keyword}")
        if self.field:
            parts.append(f"field {self.field.upper()}")
        parts.append(self.what)
        return ": ".join(parts)


class UnsupportedKeywordWarning(UserWarning):
    """Keywords of a deck that the reader skipped (one warning lists them all, with their lines)."""


class UnresolvedReferenceWarning(UserWarning):
    """References to ids the deck does not define, accepted because ``strict`` is off.

    Raised instead of an error only where the id may legitimately live elsewhere: a mesh-only deck
    (no ``*PART``, meant to be included), or a deck with unsupported keywords that may define it.
    """


class TruncatedDeckWarning(UserWarning):
    """A deck or include file that ends without ``*END`` (it may have been cut).

    LS-DYNA reads such a file to its end; a file cut short by a copy or a disk quota then runs
    with parts or elements missing. The reader warns (an error with ``strict``), and the
    warning is also kept in ``Deck.warnings`` for ``fenics-sph info`` and ``run``.
    """
