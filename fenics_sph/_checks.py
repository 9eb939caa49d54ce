"""Argument checks of the public API: a ``TypeError`` or ``ValueError`` that names the argument.

A wrong argument must fail where the user passed it, with the function and the argument named
(``Simulation: tssfac must be a number, got '0.9' (str)``), not as an ``AttributeError`` deep
inside a kernel or, worse, be accepted: a string ``dx`` that ``float()`` happens to parse, a
``max_steps`` of 2.5, the same part given twice.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

from mpi4py import MPI

__all__ = ["communicator", "integer", "real"]


def _got(value: Any) -> str:
    return f"{value!r} ({type(value).__name__})"


def real(
    where: str,
    name: str,
    value: Any,
    *,
    gt: float | None = None,
    ge: float | None = None,
    le: float | None = None,
    finite: bool = True,
) -> float:
    """``value`` as a float, checked: a real number (not a bool or a string) in the range given.

    Args:
        where: the function or class, for the message.
        name: the argument's name.
        value: what the user passed.
        gt: exclusive lower bound.
        ge: inclusive lower bound.
        le: inclusive upper bound.
        finite: refuse infinities (NaN is always refused).

    Raises:
        TypeError: not a real number.
        ValueError: NaN, infinite (with ``finite``) or out of the range.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{where}: {name} must be a number, got {_got(value)}")
    v = float(value)
    if math.isnan(v) or (finite and math.isinf(v)):
        raise ValueError(f"{where}: {name} must be a finite number, got {value!r}")
    if gt is not None and not v > gt:
        raise ValueError(f"{where}: {name} must be > {gt:g}, got {value!r}")
    if ge is not None and not v >= ge:
        raise ValueError(f"{where}: {name} must be >= {ge:g}, got {value!r}")
    if le is not None and not v <= le:
        raise ValueError(f"{where}: {name} must be <= {le:g}, got {value!r}")
    return v


def integer(where: str, name: str, value: Any, *, ge: int | None = None) -> int:
    """``value`` as an int, checked: an integer (not a bool, a float or a string), ``>= ge``.

    Raises:
        TypeError: not an integer.
        ValueError: below ``ge``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{where}: {name} must be an integer, got {_got(value)}")
    v = int(value)
    if ge is not None and v < ge:
        raise ValueError(f"{where}: {name} must be >= {ge}, got {v}")
    return v


def communicator(where: str, name: str, comm: Any) -> MPI.Comm:
    """``comm`` checked to be an mpi4py communicator (``MPI.COMM_WORLD``, ``MPI.COMM_SELF``, ...).

    Raises:
        TypeError: anything else (``None`` included: the library never guesses a communicator).
    """
    if not isinstance(comm, MPI.Comm):
        raise TypeError(
            f"{where}: {name} must be an mpi4py communicator (e.g. MPI.COMM_WORLD), got "
            f"{_got(comm)}"
        )
    return comm
